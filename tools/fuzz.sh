#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan) into build-fuzz/ and runs each from the
# committed seed corpora (tests/data/fuzz/) for SECONDS (default 60: the smoke run):
#   tools/fuzz.sh [SECONDS] [FUZZER...]
# Fuzzers: safetensors colmap_binary colmap_text image npz (default: all). New inputs the fuzzers
# find go to build-fuzz/corpus/<fuzzer>/ (the committed seeds are never written); a crash leaves
# its input in build-fuzz/findings/ and makes this script exit non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
fuzzers=("$@")
[ ${#fuzzers[@]} -gt 0 ] || fuzzers=(safetensors colmap_binary colmap_text image npz)
if [ ! -x build-fuzz/fuzz/safetensors_fuzzer ] || [ -n "${GTH_FUZZ_REBUILD:-}" ]; then
  CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Release -DGTH_FUZZ=ON -DGTH_ASAN=ON \
    -DGTH_TEST_MODULES=fuzz > /dev/null
fi
cmake --build build-fuzz -j"$(nproc)" --target safetensors_fuzzer colmap_model_fuzzer image_decode_fuzzer npz_fuzzer > /dev/null
mkdir -p build-fuzz/findings
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
status=0
for f in "${fuzzers[@]}"; do
  env=()
  case "$f" in
    safetensors) bin=safetensors_fuzzer; seeds=tests/data/fuzz/safetensors; args=(-max_len=65536) ;;
    colmap_binary) bin=colmap_model_fuzzer; seeds=tests/data/fuzz/colmap; env=(GTH_FUZZ_COLMAP_FAMILY=binary); args=() ;;
    colmap_text) bin=colmap_model_fuzzer; seeds=tests/data/fuzz/colmap; env=(GTH_FUZZ_COLMAP_FAMILY=text); args=() ;;
    # OpenCV's own pixel limit lowered so that a forged header cannot ask for gigabytes.
    image) bin=image_decode_fuzzer; seeds=tests/data/fuzz/images; env=(OPENCV_IO_MAX_IMAGE_PIXELS=4194304); args=(-max_len=65536) ;;
    # A deflated member may claim a large size: the data is read in 1 MB chunks, but a forged
    # 100 MB float array is still allocated, so the RSS limit is raised.
    npz) bin=npz_fuzzer; seeds=tests/data/fuzz/npz; args=(-max_len=65536 -rss_limit_mb=4096) ;;
    *) echo "fuzz: unknown fuzzer '$f' (safetensors colmap_binary colmap_text image npz)" >&2; exit 2 ;;
  esac
  mkdir -p "build-fuzz/corpus/$f"
  log="build-fuzz/$f.log"
  echo "fuzz: $f for ${seconds} s (log $log)"
  if env "${env[@]}" "build-fuzz/fuzz/$bin" "build-fuzz/corpus/$f" "$seeds" -max_total_time="$seconds" \
      -artifact_prefix="build-fuzz/findings/$f-" -print_final_stats=1 "${args[@]}" > "$log" 2>&1; then
    runs=$(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}')
    echo "fuzz: $f: no finding, ${runs:-?} inputs, corpus $(ls "build-fuzz/corpus/$f" | wc -l) files"
  else
    echo "fuzz: $f: FINDING (see $log and build-fuzz/findings/)" >&2
    tail -n 30 "$log" >&2
    status=1
  fi
done
exit "$status"
