#!/usr/bin/env bash
# The second compiler: builds everything with Debian's clang into build-clang/ with warnings as
# errors in our code, and runs the whole test suite there. Installs clang and its OpenMP runtime
# when missing (apt, as tools/setup.sh does). Extra CMake arguments may follow, e.g.
#   tools/build-clang.sh -DGTH_ASAN=ON        (what tools/sanitize.sh asan does, in build-asan/)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${GTH_CLANG_BUILD_DIR:-build-clang}
# shellcheck source=tools/install-missing.sh
. tools/install-missing.sh
install_missing build-clang clang libomp-14-dev
CC=clang CXX=clang++ cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release -DGTH_WERROR=ON "$@"
cmake --build "$dir" -j"$(nproc)"
ctest --test-dir "$dir" --output-on-failure -j"$(nproc)"
