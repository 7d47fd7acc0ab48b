#!/usr/bin/env bash
# Reproduces the "Performance" tables of docs/performance.md: every gth-bench subcommand with 2 threads at
# 518x392 (OPENBLAS_CORETYPE=Haswell as in the tests; the products are oneDNN's, which ignores
# it), the whole model in float32 and bf16 on 1, 2, 4, ... threads up to every core of the
# machine (the thread sweep), with --with-s100 the full-width N=100 streamed runs in float32 and
# bf16 (seconds per frame and memory), and with --avx2 the AVX2 flavour: a build for x86-64-v3
# (build-avx2/, made or brought up to date first) run with oneDNN held to AVX2, against VGGT-1B in
# PyTorch held to AVX2 (ATEN_CPU_CAPABILITY=avx2, python3-torch): the official model when
# GTH_PYTORCH_VGGT names a checkout of the official repository, else our PyTorch port
# (tools/pytorch_vggt.py), checked against the official outputs of the parity fixtures first:
# the same figure taken the same way on any CPU.
# Writes one log per bench to OUT_DIR (default bench-results/). About 12 minutes on the 2-core
# reference machine, another 40 with --with-s100.
set -euo pipefail
out=bench-results
with_s100=0
avx2=0
for arg in "$@"; do
  case "$arg" in
    --with-s100) with_s100=1 ;;
    --avx2) avx2=1 ;;
    -h|--help) sed -n 2,13p "$0" | sed 's/^# \{0,1\}//'; echo "usage: $0 [OUT_DIR] [--with-s100] [--avx2]"; exit 0 ;;
    -*) echo "run-benchmarks: unknown option $arg (see --help)" >&2; exit 2 ;;
    *) out="$arg" ;;
  esac
done
root="$(cd "$(dirname "$0")/.." && pwd)"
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
# The thread sweep: 1, 2, 4, ... and every core.
cores="$(nproc)"
sweep=()
for ((t = 1; t < cores; t *= 2)); do sweep+=("$t"); done
sweep+=("$cores")
for t in "${sweep[@]}"; do
  run "vggt_f32_${t}threads" Haswell --threads "$t" vggt --frames 1
  run "vggt_bf16_${t}threads" Haswell --threads "$t" vggt --frames 1 --bf16
  run "dpt_${t}threads" Haswell --threads "$t" dpt --frames 1
done
if [[ "$with_s100" == 1 ]]; then
  run vggt_s100_hunt_f32 Haswell vggt --frames 100 --hunt
  run vggt_s100_hunt_bf16 Haswell vggt --frames 100 --hunt --bf16
fi
if [[ "$avx2" == 1 ]]; then
  avx2_bench="$root/build-avx2/bin/gth-bench"
  echo "== building the AVX2 flavour in build-avx2/ (-DGTH_ARCH=x86-64-v3; incremental)" >&2
  [[ -f "$root/build-avx2/CMakeCache.txt" ]] ||
    cmake -S "$root" -B "$root/build-avx2" -DCMAKE_BUILD_TYPE=Release -DGTH_ARCH=x86-64-v3 > "$out/avx2_build.txt"
  cmake --build "$root/build-avx2" -j "$(nproc)" --target gth-bench >> "$out/avx2_build.txt"
  bench="$avx2_bench" ONEDNN_MAX_CPU_ISA=AVX2 run vggt_f32_avx2_build Haswell vggt --frames 1
  ours="$(awk '$2 == "total" {print $3}' "$out/vggt_f32_avx2_build.txt")"
  # The official model where GTH_PYTORCH_VGGT names a checkout of it, else our port checked
  # against the official outputs of the parity fixtures first.
  py=""
  for p in python3 /usr/bin/python3; do
    if "$p" -c 'import torch' > /dev/null 2>&1; then py="$p"; break; fi
  done
  model_args=(--check "$root/tests/data/fixtures")
  model=port
  [[ -n "${GTH_PYTORCH_VGGT:-}" ]] && model_args=(--official "$GTH_PYTORCH_VGGT") && model=official
  if [[ -z "$py" ]]; then
    echo "AVX2: ours ${ours} s; PyTorch not run (no python3 with torch: apt install python3-torch)" \
      | tee "$out/avx2_summary.txt" >&2
  else
    # Held to AVX2 as ours is: ATen's kernels, its BLAS (OpenBLAS where libblas.so.3 is
    # OpenBLAS) and its oneDNN convolutions. Twice: as it runs by default, and with glibc told to
    # keep freed memory (PyTorch's CPU allocator returns every large tensor to the system, and on
    # a VM the pages of each new one cost their first touch again).
    : > "$out/avx2_summary.txt"
    for variant in default kept-memory; do
      env_args=(ATEN_CPU_CAPABILITY=avx2 OPENBLAS_CORETYPE=Haswell ONEDNN_MAX_CPU_ISA=AVX2)
      [[ "$variant" == kept-memory ]] &&
        env_args+=(MALLOC_MMAP_THRESHOLD_=4294967296 MALLOC_TRIM_THRESHOLD_=68719476736 MALLOC_TOP_PAD_=1073741824)
      echo "== pytorch (held to AVX2, 2 threads, $model, $variant)" >&2
      log="$out/pytorch_avx2_$variant.txt"
      if env "${env_args[@]}" "$py" "$root/tools/bench-pytorch-vggt.py" "${model_args[@]}" --frames 1 --threads 2 \
          > "$log" 2>&1; then
        theirs="$(sed -n 's/.*seconds=\([0-9.]*\).*/\1/p' "$log")"
        what="$(sed -n 's/.*model=\([a-z]*\) blas=\(.*\)/\1, \2/p' "$log")"
        echo "AVX2: ours ${ours} s, PyTorch (${what}, ${variant}) ${theirs} s: $(awk -v a="$theirs" -v b="$ours" 'BEGIN {printf "%.1fx", a / b}')" \
          | tee -a "$out/avx2_summary.txt" >&2
      else
        echo "AVX2: ours ${ours} s; PyTorch not run: $(tail -n 1 "$log")" | tee -a "$out/avx2_summary.txt" >&2
        break
      fi
      [[ "$model" == port ]] && model_args=()  # the fixtures are checked once
    done
  fi
fi
echo "run-benchmarks: logs in $out/" >&2
