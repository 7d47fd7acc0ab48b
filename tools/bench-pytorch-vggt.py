#!/usr/bin/env python3
"""Times the official PyTorch VGGT-1B forward pass on S frames of 518x392 (random weights: the
cost does not depend on the values), the baseline of tools/run-benchmarks.sh --avx2.

usage: bench-pytorch-vggt.py OFFICIAL_REPO [--frames 1] [--threads 2] [--reps 2]
Prints one line: "pytorch vggt S=<s> threads=<t> seconds=<best> isa=<ATen capability>".
Exits 3 (and says why) when torch or the official repository cannot be imported."""
import argparse
import sys
import time


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("repo", help="a checkout of the official VGGT repository (github.com/facebookresearch/vggt)")
    p.add_argument("--frames", type=int, default=1)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reps", type=int, default=2)
    a = p.parse_args()
    try:
        import torch
    except ImportError as e:
        print(f"bench-pytorch-vggt: no PyTorch here ({e}): apt install python3-torch", file=sys.stderr)
        return 3
    sys.path.insert(0, a.repo)
    try:
        from vggt.models.vggt import VGGT
    except ImportError as e:
        print(f"bench-pytorch-vggt: {a.repo}: cannot import vggt.models.vggt ({e})", file=sys.stderr)
        return 3
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    model = VGGT().eval()
    images = torch.rand(a.frames, 3, 392, 518)
    best = float("inf")
    with torch.no_grad():
        for _ in range(a.reps):
            t = time.perf_counter()
            model(images)
            best = min(best, time.perf_counter() - t)
    isa = torch.backends.cpu.get_cpu_capability() if hasattr(torch.backends, "cpu") else "unknown"
    print(f"pytorch vggt S={a.frames} threads={a.threads} seconds={best:.2f} isa={isa}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
