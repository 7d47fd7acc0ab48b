#!/usr/bin/env bash
# gth-sfm set-up on Debian 12: installs the build dependencies (apt; skipped when they are already
# there), builds everything into build/, and fetches the default VGGT-1B weights (about 5 GB) into
# the weights cache. Safe to run again: it installs only what is missing, rebuilds what changed,
# and resumes a cut-off download. Without a network (or in CI, or with GTH_SKIP_WEIGHTS=1) it
# builds and says how to fetch the weights later.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config ca-certificates curl
  libdnnl-dev                 # GEMM (oneDNN sgemm): see README "Dependencies"
  libeigen3-dev               # small linear algebra, geometry
  libopencv-dev               # image decoding, SIFT and resection for refinement
  libjpeg-dev                 # JPEG stream check (corrupt data OpenCV decodes as grey blocks)
  libceres-dev                # bundle adjustment
  libflann-dev                # k-d trees (evaluation, matching)
  nlohmann-json3-dev libcli11-dev libsqlite3-dev
  libzip-dev                  # .npz archives (gth-sfm import)
  libgtest-dev libgmock-dev   # tests
  python3-numpy               # tests: .npz files written by NumPy itself (gth-sfm import)
  chromium                    # tests: report.html's 3D view rendered headless
  colmap                      # interop tests and the COLMAP baseline
  openmpi-bin libopenmpi-dev  # multi-machine runs (optional at build time)
)
# shellcheck source=tools/install-missing.sh
. tools/install-missing.sh
install_missing setup "${packages[@]}"

# GTH_CMAKE_ARGS: extra configure flags (CI passes -DGTH_WERROR=ON).
# shellcheck disable=SC2086
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release ${GTH_CMAKE_ARGS:-}
cmake --build build -j"$(nproc)"
echo "setup: built build/bin/{gth-sfm,gth-run,gth-bench,gth-eval,gth-compare}"

if [ -n "${CI:-}" ] || [ "${GTH_SKIP_WEIGHTS:-0}" = 1 ]; then
  echo "setup: not fetching weights (CI or GTH_SKIP_WEIGHTS=1); later: tools/download-weights.sh vggt"
  exit 0
fi
rc=0
tools/download-weights.sh vggt || rc=$?
if [ "$rc" -eq 3 ]; then
  echo "setup: no network: the build is ready; fetch the weights later with tools/download-weights.sh vggt" >&2
elif [ "$rc" -ne 0 ]; then
  exit "$rc"
fi
