#!/usr/bin/env bash
# Desktop speed, side by side in one run: balltrack's vision stages against the OpenCV reference
# pipelines of ../shared/tools/baseline on the same 720x480 frames, one thread each. Prints medians and
# ratios (ratios, not absolute times, mean something on a shared machine).
#
#   scripts/bench-vs-opencv.sh [FRAMES_DIR] [--frames N] [--rounds K]
#
# Needs python3 with numpy, opencv-python-headless and scikit-learn (the script installs them with pip
# when they are missing).
set -euo pipefail
cd "$(dirname "$0")/.."
input=../shared/data/recordings/sunny_720x480; frames=30; rounds=3
while [ $# -gt 0 ]; do
  case "$1" in --frames) frames=$2; shift 2;; --rounds) rounds=$2; shift 2;; -h|--help) sed -n '2,9p' "$0"; exit 0;; *) input=$1; shift;; esac
done
base=../shared/tools/baseline
python3 -c "import cv2, sklearn" 2>/dev/null || python3 -m pip install -q -r "$base/requirements.txt"
cargo build --release --quiet --features board
input=$(realpath "$input")
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for k in $(seq "$rounds"); do
  ./target/release/balltrack bench --input "$input" --max-frames "$frames" --repeat 5 --json > "$work/bt$k.json"
  # Every frame searched whole, as after a loss (OpenCV's pipelines search every frame whole).
  ./target/release/balltrack bench --input "$input" --max-frames "$frames" --repeat 5 --stills --json > "$work/whole$k.json"
  (cd "$base" && python3 opencv_baseline.py --input "$input" --pipeline hsv2015 --max-frames "$frames" --json) > "$work/hsv$k.json" 2>/dev/null
  (cd "$base" && python3 opencv_baseline.py --input "$input" --pipeline opencv_best --max-frames "$frames" --json) > "$work/best$k.json" 2>/dev/null
  (cd "$base" && python3 opencv_baseline.py --input "$input" --pipeline svm2015 --max-frames 5 --runs 1 --json) > "$work/svm$k.json" 2>/dev/null
done
python3 - "$work" "$rounds" <<'PY'
import json, sys, statistics as st
w, n = sys.argv[1], int(sys.argv[2])
def last_json(p):
    return json.loads([l for l in open(p).read().splitlines() if l.startswith("{")][-1])
bt = [last_json(f"{w}/bt{k}.json") for k in range(1, n + 1)]
ref = {name: [last_json(f"{w}/{name}{k}.json")["vision_ms"] * 1000 for k in range(1, n + 1)] for name in ("hsv", "best", "svm")}
track = [b["states"]["track"]["vision_median_us"] for b in bt]
allv = [b["all"]["vision_median_us"] for b in bt]
whole = st.median(last_json(f"{w}/whole{k}.json")["all"]["vision_median_us"] for k in range(1, n + 1))
print(f"{bt[0]['frames']} frames of {bt[0]['size']}, {n} rounds; medians over rounds of per-frame medians (µs):")
print(f"  balltrack vision, TRACK state: {st.median(track):9.1f}   all frames: {st.median(allv):9.1f}   every frame searched whole: {whole:9.1f}")
for name, label in (("hsv", "OpenCV HSV pipeline (hsv2015)"), ("best", "OpenCV best (opencv_best)"), ("svm", "2015 scikit-learn SVM (svm2015)")):
    m = st.median(ref[name])
    print(f"  {label:32} {m:12.1f}   ratio to balltrack TRACK: {m / st.median(track):9.1f}x, to its whole-frame search: {m / whole:6.1f}x")
PY
