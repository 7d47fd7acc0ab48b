#!/usr/bin/env bash
# Reproduces the "Performance" tables of docs/performance.md: every gth-bench subcommand with 2 threads at
# 518x392 (OPENBLAS_CORETYPE=Haswell as in the tests; the products are oneDNN's, which ignores
# it), the 1-thread whole model, and with --with-s100 the full-width N=100 streamed runs in
# float32 and bf16 (seconds per frame and memory). Writes one log per bench to OUT_DIR (default
# bench-results/). About 12 minutes on the 2-core reference machine, another 40 with --with-s100.
set -euo pipefail
out=bench-results
with_s100=0
for arg in "$@"; do
  case "$arg" in
    --with-s100) with_s100=1 ;;
    -h|--help) sed -n 2,6p "$0" | sed 's/^# \{0,1\}//'; echo "usage: $0 [OUT_DIR] [--with-s100]"; exit 0 ;;
    *) out="$arg" ;;
  esac
done
bench="$(dirname "$0")/../build/bin/gth-bench"
[[ -x "$bench" ]] || { echo "run-benchmarks: $bench not found; build first (tools/setup.sh)" >&2; exit 1; }
mkdir -p "$out"
run() {  # run NAME CORETYPE ARGS...
  local name="$1" core="$2" threads=2; shift 2
  if [[ "$1" == --threads ]]; then threads="$2"; shift 2; fi
  echo "== $name (OPENBLAS_CORETYPE=${core:-unset}, $threads threads)" >&2
  if [[ -n "$core" ]]; then OPENBLAS_CORETYPE="$core" "$bench" --threads "$threads" "$@"; else
    env -u OPENBLAS_CORETYPE "$bench" --threads "$threads" "$@"; fi > "$out/$name.txt" 2>&1
  tail -n 3 "$out/$name.txt" >&2
}
run gemm Haswell gemm
run attention Haswell attention
run dpt Haswell dpt --frames 1,2
run vggt_f32 Haswell vggt --frames 1,2
run vggt_bf16 Haswell vggt --frames 1,2 --bf16
run pi3_f32_haswell Haswell pi3 --frames 1,2
run megaloc_haswell Haswell megaloc
run global_block Haswell global-block --frames 25,50,100,200 --dense-max 50
run scaling_w256 Haswell vggt --config "$(dirname "$0")/gth-bench/configs/vggt_w256.json" --frames 25,100 --hunt
run vggt_f32_1thread Haswell --threads 1 vggt --frames 1
# oneDNN held to AVX2 (its kernels only: our own code stays compiled for this CPU), an indication
# for AVX2-only machines, not a measurement of one.
ONEDNN_MAX_CPU_ISA=AVX2 run vggt_f32_onednn_avx2 Haswell vggt --frames 1
ONEDNN_MAX_CPU_ISA=AVX2 run dpt_onednn_avx2 Haswell dpt --frames 1,2
run dpt_1thread Haswell --threads 1 dpt --frames 1
if [[ "$with_s100" == 1 ]]; then
  run vggt_s100_hunt_f32 Haswell vggt --frames 100 --hunt
  run vggt_s100_hunt_bf16 Haswell vggt --frames 100 --hunt --bf16
fi
echo "run-benchmarks: logs in $out/" >&2
