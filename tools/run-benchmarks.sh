#!/usr/bin/env bash
# Reproduces the README's "Performance" table: every gth-bench subcommand with 2 threads at
# 518x392, the VGGT-1B runs under both OPENBLAS_CORETYPE settings. Writes one log per bench to
# OUT_DIR (default bench-results/). Takes about 30 minutes on the 2-core reference machine; the
# full-width S=100 memory run (another ~60 minutes) only with --with-s100.
set -euo pipefail
out=bench-results
with_s100=0
for arg in "$@"; do
  case "$arg" in
    --with-s100) with_s100=1 ;;
    -h|--help) sed -n 2,5p "$0" | sed 's/^# \{0,1\}//'; echo "usage: $0 [OUT_DIR] [--with-s100]"; exit 0 ;;
    *) out="$arg" ;;
  esac
done
bench="$(dirname "$0")/../build/bin/gth-bench"
[[ -x "$bench" ]] || { echo "run-benchmarks: $bench not found; build first (tools/setup.sh)" >&2; exit 1; }
mkdir -p "$out"
run() {  # run NAME CORETYPE ARGS...
  local name="$1" core="$2"; shift 2
  echo "== $name (OPENBLAS_CORETYPE=${core:-unset})" >&2
  if [[ -n "$core" ]]; then OPENBLAS_CORETYPE="$core" "$bench" --threads 2 "$@"; else
    env -u OPENBLAS_CORETYPE "$bench" --threads 2 "$@"; fi > "$out/$name.txt" 2>&1
  tail -n 3 "$out/$name.txt" >&2
}
run gemm_haswell Haswell gemm
run gemm_unset "" gemm
run attention Haswell attention
run vggt_f32_haswell Haswell vggt --frames 1,2
run vggt_f32_unset "" vggt --frames 1,2
run vggt_bf16_haswell Haswell vggt --frames 1,2 --bf16
run vggt_bf16_unset "" vggt --frames 1,2 --bf16
run pi3_f32_haswell Haswell pi3 --frames 1,2
run megaloc_haswell Haswell megaloc
run global_block Haswell global-block --frames 25,50,100,200 --dense-max 50
run scaling_w256 Haswell vggt --config "$(dirname "$0")/gth-bench/configs/vggt_w256.json" --frames 25,100 --hunt
if [[ "$with_s100" == 1 ]]; then
  run vggt_s100_hunt Haswell vggt --frames 100 --hunt
fi
echo "run-benchmarks: logs in $out/" >&2
