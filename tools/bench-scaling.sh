#!/usr/bin/env bash
# Every stage's seconds and peak memory against the number of frames (README "Long runs",
# docs/streaming.md "Scaling"): for each N (default 100 300 1000), gth-synth's walk of N frames
# at 518x392 with its initial model (--initial 5:6:0), then gth-sfm on its images with the tiny
# test models (VGGT, MegaLoc: the network's real cost per frame is measured elsewhere), then
# gth-refine on the initial model (--no-refine leaves it out). Prints a Markdown table of every
# stage at every N (seconds / peak resident memory, as the reports record them: /usr/bin/time's
# maximum resident set is reset with the stages' peaks) and each run's whole.
# Keeps everything in WORK_DIR (default: a new folder under /tmp); a scene already there is reused.
# --table: only print the table of the runs already in WORK_DIR.
set -euo pipefail
sizes=()
work=""
refine=1
table_only=0
while (($#)); do
  case "$1" in
    -h|--help) sed -n 2,8p "$0" | sed 's/^# \{0,1\}//'
      echo "usage: $0 [N ...] [--work DIR] [--no-refine] [--table]"; exit 0 ;;
    --work) work="$2"; shift ;;
    --no-refine) refine=0 ;;
    --table) table_only=1 ;;
    *[!0-9]*) echo "bench-scaling: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    *) sizes+=("$1") ;;
  esac
  shift
done
((${#sizes[@]})) || sizes=(100 300 1000)
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
for program in gth-synth gth-sfm gth-refine; do
  [[ -x build/bin/$program ]] || { echo "bench-scaling: build/bin/$program not found; build first" >&2; exit 1; }
done
((table_only)) && [[ -z $work ]] && { echo "bench-scaling: --table needs --work DIR" >&2; exit 2; }
work="${work:-$(mktemp -d /tmp/gth-bench-scaling.XXXXXX)}"
mkdir -p "$work"
fixtures=tests/data/fixtures
# Seconds and peak resident memory of a command: its stderr to $2, /usr/bin/time's lines to $3.
timed() {
  local err="$1" times="$2"
  shift 2
  /usr/bin/time -f "%e s %M KB" -o "$times" "$@" 2> "$err"
}
for n in "${sizes[@]}"; do
  ((table_only)) && break
  scene="$work/walk$n"
  if [[ ! -f $scene/initial/images.txt ]]; then
    echo "bench-scaling: rendering $n frames" >&2
    timed "$work/synth$n.err" "$work/synth$n.time" build/bin/gth-synth -o "$scene" --overwrite \
      --trajectory walk --frames "$n" --no-depth --initial 5:6:0
  fi
  echo "bench-scaling: gth-sfm on $n frames" >&2
  rm -rf "$work/sfm$n"
  timed "$work/sfm$n.err" "$work/sfm$n.time" build/bin/gth-sfm "$scene/images" -o "$work/sfm$n" \
    --weights $fixtures/vggt_tiny.safetensors --config $fixtures/vggt_tiny.json \
    --descriptors megaloc --descriptor-weights $fixtures/megaloc_tiny.safetensors \
    --descriptor-config $fixtures/megaloc_tiny.json --no-resume
  if ((refine)); then
    echo "bench-scaling: gth-refine on $n frames" >&2
    rm -rf "$work/refine$n"
    timed "$work/refine$n.err" "$work/refine$n.time" build/bin/gth-refine "$scene/initial" \
      --images "$scene/images" -o "$work/refine$n"
  fi
done
python3 - "$work" "${sizes[@]}" <<'EOF'
import json, os, re, sys
work, sizes = sys.argv[1], sys.argv[2:]
def run_time(path):  # "<seconds> s <kb> KB" from /usr/bin/time
    if not os.path.exists(path): return None
    s, kb = re.search(r"([\d.]+) s (\d+) KB", open(path).read()).groups()
    return float(s), int(kb) * 1024
rows, order = {}, []
def put(stage, n, seconds, peak):
    if stage not in rows: rows[stage] = {}; order.append(stage)
    rows[stage][n] = (seconds, peak)
for n in sizes:
    report = json.load(open(f"{work}/sfm{n}/report.json"))
    peaks = report["memory"].get("stage_peak_rss_bytes", {})
    for stage, sec in report["timings"].items():
        if stage != "total": put("gth-sfm " + stage, n, sec, peaks.get(stage))
    for phase, sec in report.get("execution", {}).get("phase_seconds", {}).items():
        put("gth-sfm forward: " + phase, n, sec, None)
    # The report's own stage is only in the log.
    m = re.search(r"^\[report\] ([\d.e+-]+) s, peak memory ([\d.]+) (MB|GB)", open(f"{work}/sfm{n}.err").read(), re.M)
    if m: put("gth-sfm report", n, float(m.group(1)), float(m.group(2)) * (1e6 if m.group(3) == "MB" else 1e9))
    put("gth-sfm whole run", n, run_time(f"{work}/sfm{n}.time")[0], peaks.get("total"))
    if os.path.exists(f"{work}/refine{n}/refine_report.json"):
        rr = json.load(open(f"{work}/refine{n}/refine_report.json"))
        for stage, sec in rr["seconds"].items():
            if stage != "total": put("refine " + stage, n, sec, rr.get("peak_rss_bytes", {}).get(stage))
        put("gth-refine whole run", n, run_time(f"{work}/refine{n}.time")[0], rr.get("peak_rss_bytes", {}).get("total"))
    if run_time(f"{work}/synth{n}.time"): put("gth-synth (rendering the scene)", n, *run_time(f"{work}/synth{n}.time"))
known = ["decode", "load_weights", "descriptors", "forward", "forward: anchor_pass", "forward: broadcast",
         "forward: frame_pass", "forward: camera_head", "build_model", "write_model", "database", "report",
         "refine", "whole run"]
refine_known = ["features", "pairs", "matching", "verification", "tracks", "triangulation", "bundle_adjustment"]
def rank(stage):
    for prefix, names in (("gth-sfm ", known), ("refine ", refine_known)):
        if stage.startswith(prefix) and stage[len(prefix):] in names:
            return (0 if prefix == "gth-sfm " else 1, names.index(stage[len(prefix):]))
    return (2, original.index(stage))
original = list(order)
order.sort(key=rank)
def cell(v):
    if v is None: return ""
    s, p = v
    return f"{s:.2f} s" + (f" / {p / 1e6:.0f} MB" if p else "")
print("| stage | " + " | ".join(f"N = {n}" for n in sizes) + f" | {sizes[-1]} / {sizes[0]} (time) |")
print("| --- |" + " --- |" * (len(sizes) + 1))
for stage in order:
    v = rows[stage]
    first, last = v.get(sizes[0]), v.get(sizes[-1])
    ratio = f"{last[0] / first[0]:.1f}x" if first and last and first[0] > 0.05 else ""
    print(f"| {stage} | " + " | ".join(cell(v.get(n)) for n in sizes) + f" | {ratio} |")
print(f"\n(in {work})")
EOF
