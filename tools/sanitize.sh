#!/usr/bin/env bash
# The test suite under the sanitizers (clang):
#   tools/sanitize.sh asan   every test, AddressSanitizer + UndefinedBehaviorSanitizer (build-asan/)
#   tools/sanitize.sh tsan   the threaded kernels' tests under ThreadSanitizer (build-tsan/)
# ASan/UBSan stop at the first error (-fno-sanitize-recover); leaks are reported too.
# TSan: our OpenMP loops run on LLVM's libomp, whose Archer tool tells TSan about OpenMP's
# barriers and tasks, so races in our parallel code are seen. oneDNN (GEMM, bf16 matmul) is
# not instrumented and runs its own libgomp threads: its internals are not covered, only our
# code around it.
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in
  asan)
    export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
    export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
    export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$PWD/tests/sanitizers/lsan.supp}
    export GTH_TEST_TIME_SCALE=${GTH_TEST_TIME_SCALE:-10}  # the fail-fast checks' 1 s limits
    GTH_CLANG_BUILD_DIR=build-asan exec tools/build-clang.sh -DGTH_ASAN=ON
    ;;
  tsan)
    tests=(core/parallel_test nn/ops_test nn/attention_test nn/conv_test hunt/plan_test models/vggt_parity_test)
    targets=()
    for t in "${tests[@]}"; do targets+=("gth_${t//\//_}"); done
    GTH_CLANG_BUILD_DIR=build-tsan
    CC=clang CXX=clang++ cmake -S . -B build-tsan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGTH_TSAN=ON -DGTH_WERROR=ON
    cmake --build build-tsan -j"$(nproc)" --target "${targets[@]}"
    archer=$(ls /usr/lib/llvm-*/lib/libarcher.so 2>/dev/null | head -n1)
    [ -n "$archer" ] || { echo "sanitize: libarcher.so not found (apt install libomp-14-dev)" >&2; exit 1; }
    regex="^($(IFS='|'; echo "${tests[*]}"))\$"
    OMP_TOOL_LIBRARIES=$archer TSAN_OPTIONS="halt_on_error=1 ignore_noninstrumented_modules=1" \
      ctest --test-dir build-tsan --output-on-failure -R "$regex"
    ;;
  *)
    echo "usage: tools/sanitize.sh asan|tsan" >&2
    exit 2
    ;;
esac
