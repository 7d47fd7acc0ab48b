#!/usr/bin/env bash
# A long run's logs and report as a user gets them (docs/running.md "Long runs: logs and
# report"): FRAMES frames (default 1000; copies of the real scenes' images under new names, from
# ../shared/data beside the checkout or else data/examples), the tiny test model, stderr
# redirected to a file at the default verbosity; what follows `--` goes to gth-sfm. Prints the
# run's seconds, stderr's lines, report.html's and report.json's sizes, and the seconds headless
# Chromium takes to screenshot report.html and an empty page (its own start). Keeps everything in
# WORK_DIR (default: a new folder under /tmp). --bin: another gth-sfm (an older build, to compare).
set -euo pipefail
frames=1000
work=""
bin="build/bin/gth-sfm"
while (($#)); do
  case "$1" in
    -h|--help) sed -n 2,8p "$0" | sed 's/^# \{0,1\}//'
      echo "usage: $0 [FRAMES] [WORK_DIR] [--bin=PATH] [-- GTH_SFM_ARGS...]"; exit 0 ;;
    --bin=*) bin="${1#--bin=}" ;;
    --) shift; break ;;
    *[!0-9]*) work="$1" ;;
    *) frames="$1" ;;
  esac
  shift
done
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
[[ -x "$bin" ]] || { echo "bench-logs: $bin not found; build first (tools/setup.sh)" >&2; exit 1; }
work="${work:-$(mktemp -d /tmp/gth-bench-logs.XXXXXX)}"
mkdir -p "$work/images"
sources=()
for scene in templeSparseRing dinoSparseRing; do  # 640x480 both: one camera size, as one scene
  [[ -d ../shared/data/$scene/images ]] && sources+=(../shared/data/$scene/images/*.png)
done
((${#sources[@]})) || sources=(data/examples/templeSparseRing/images/*.png)
# Copies, not links: a user's folder holds files.
for ((i = 0; i < frames; ++i)); do
  name=$(printf "%s/images/frame_%05d.png" "$work" "$i")
  [[ -f "$name" ]] || cp "${sources[i % ${#sources[@]}]}" "$name"
done
rm -rf "$work/out"
start=$(date +%s%N)
"$bin" "$work/images" -o "$work/out" --weights tests/data/fixtures/vggt_tiny.safetensors \
  --config tests/data/fixtures/vggt_tiny.json "$@" 2> "$work/stderr.txt"
end=$(date +%s%N)
chromium=$(command -v chromium || command -v chromium-browser || true)
echo '<!DOCTYPE html><html><body></body></html>' > "$work/empty.html"
screenshot() {  # seconds to screenshot $1 (best of three)
  local best=""
  for _ in 1 2 3; do
    local t0 t1
    t0=$(date +%s%N)
    "$chromium" --headless --no-sandbox --disable-gpu --hide-scrollbars --window-size=1200,900 \
      --user-data-dir="$work/chromium-profile" --screenshot="$work/$(basename "$1" .html).png" "file://$1" \
      > /dev/null 2>&1
    t1=$(date +%s%N)
    if [[ -z "$best" ]] || ((t1 - t0 < best)); then best=$((t1 - t0)); fi
  done
  rm -rf "$work/chromium-profile"
  awk -v ns="$best" 'BEGIN { printf "%.1f s", ns / 1e9 }'
}
render="(no chromium)"
[[ -n "$chromium" ]] && render="$(screenshot "$work/out/report.html") (an empty page $(screenshot "$work/empty.html"))"
mb() { awk -v b="$(stat -c %s "$1")" 'BEGIN { printf "%.2f MB", b / 1e6 }'; }
echo "frames $frames: run $(((end - start) / 1000000000)) s; stderr $(wc -l < "$work/stderr.txt") lines" \
  "($(grep -c '^warning: ' "$work/stderr.txt" || true) warnings); report.html $(mb "$work/out/report.html");" \
  "report.json $(mb "$work/out/report.json"); render $render"
echo "in $work (stderr.txt, out/, report.png)"
