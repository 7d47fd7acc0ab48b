#!/usr/bin/env bash
# The second compiler: builds everything with Debian's clang into build-clang/ with warnings as
# errors in our code, and runs the whole test suite there. Installs clang and its OpenMP runtime
# when missing (apt, as tools/setup.sh does). Extra CMake arguments may follow, e.g.
#   tools/build-clang.sh -DGTH_ASAN=ON        (what tools/sanitize.sh asan does, in build-asan/)
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${GTH_CLANG_BUILD_DIR:-build-clang}
missing=()
for p in clang libomp-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  echo "build-clang: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
CC=clang CXX=clang++ cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release -DGTH_WERROR=ON "$@"
cmake --build "$dir" -j"$(nproc)"
ctest --test-dir "$dir" --output-on-failure -j"$(nproc)"
