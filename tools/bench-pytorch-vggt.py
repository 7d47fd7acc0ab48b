#!/usr/bin/env python3
"""Times VGGT-1B's forward pass in PyTorch on S frames of 518x392 (random weights: the cost does
not depend on the values), the baseline of tools/run-benchmarks.sh --avx2.

The model is the official repository's where --official names a checkout of it, else our PyTorch
port of the architecture (tools/pytorch_vggt.py), which --check compares with the official code's
outputs on the tiny parity fixtures first.

usage: bench-pytorch-vggt.py [--official REPO] [--check FIXTURES [--check-only]] [--frames 1] [--threads 2] [--reps 2]
Prints "pytorch vggt S=<s> threads=<t> seconds=<best> isa=<ATen capability> model=<official|port>
blas=<the BLAS library torch loaded>".
Exits 3 (and says why) when torch or the official repository cannot be imported, 2 when a fixture
cannot be read, 1 when the port does not match the fixtures."""
import argparse
import os
import sys
import time


def isa_name(torch):
    # ATen's dispatch level: get_cpu_capability() from torch 2.0 on; before it, what was asked for.
    if hasattr(torch.backends, "cpu"):
        return torch.backends.cpu.get_cpu_capability()
    return os.environ.get("ATEN_CPU_CAPABILITY", "default").lower()


def blas_name():
    # The BLAS library torch's products run on (libblas.so.3 is whichever Debian's alternatives or
    # LD_LIBRARY_PATH chose: ATLAS, OpenBLAS, the reference BLAS).
    with open("/proc/self/maps") as f:
        for line in f:
            if "libblas" in line or "openblas" in line or "atlas" in line:
                return os.path.realpath(line.split()[-1])
    return "unknown"


def main():
    p = argparse.ArgumentParser(description="Times VGGT-1B's forward pass in PyTorch (the baseline of tools/run-benchmarks.sh --avx2).")
    p.add_argument("--official", help="a checkout of the official VGGT repository (github.com/facebookresearch/vggt)")
    p.add_argument("--check", metavar="FIXTURES",
                   help="compare the port with the official outputs in this fixture folder before timing")
    p.add_argument("--check-only", action="store_true", help="stop after --check")
    p.add_argument("--frames", type=int, default=1)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--reps", type=int, default=2)
    a = p.parse_args()
    try:
        import torch
    except ImportError as e:
        print(f"bench-pytorch-vggt: no PyTorch here ({e}): apt install python3-torch", file=sys.stderr)
        return 3
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    images = torch.rand(a.frames, 3, 392, 518)
    if a.official:
        sys.path.insert(0, a.official)
        try:
            from vggt.models.vggt import VGGT
        except ImportError as e:
            print(f"bench-pytorch-vggt: {a.official}: cannot import vggt.models.vggt ({e})", file=sys.stderr)
            return 3
        model = VGGT().eval()
        run = lambda: model(images)
    else:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import pytorch_vggt
        if a.check:
            for name in ("vggt_tiny", "vggt_mh"):
                try:
                    rows = pytorch_vggt.check(a.check, name)
                except (OSError, ValueError, KeyError) as e:
                    print(f"bench-pytorch-vggt: {a.check}: cannot read the {name} fixture ({e})", file=sys.stderr)
                    return 2
                worst = max(rows, key=lambda r: r[1])
                print(f"port against the official outputs ({name}): worst {worst[0]} {worst[1]:.2e} of max|ref| "
                      f"(bound 1e-4)", file=sys.stderr)
                if worst[1] > 1e-4:
                    print(f"bench-pytorch-vggt: the port differs from the official outputs on {name}", file=sys.stderr)
                    return 1
        if a.check_only:
            return 0
        cfg = pytorch_vggt.vggt_1b_config()
        weights = pytorch_vggt.random_weights(cfg)
        run = lambda: pytorch_vggt.forward(weights, cfg, images)
    best = float("inf")
    with torch.no_grad():
        for _ in range(a.reps):
            t = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - t)
    print(f"pytorch vggt S={a.frames} threads={a.threads} seconds={best:.2f} isa={isa_name(torch)} "
          f"model={'official' if a.official else 'port'} blas={blas_name()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
