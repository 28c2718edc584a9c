#!/usr/bin/env bash
# Counts Cortex-A8 guest instructions per frame: cross-builds balltrack for armv7, runs `bench` under
# qemu-arm -cpu cortex-a8 with the instruction-counting plugin (../shared/tools/arm-icount), and prints
# the median, 95th percentile and worst instructions per frame per tracker state, and per stage.
#
#   scripts/arm-icount.sh [INPUT] [--size WxH] [--format yuyv|mjpeg] [--frames N] [--compare ARMBIN]
#                         [--restart-rows N] [--bench-args "ARGS"]
#
# --compare runs another armv7 balltrack binary (e.g. an older commit's board build) on the same
# recording in the same run and prints its figures first, labelled "old"; --bin counts this armv7
# binary instead of building the tree's. Each binary is run tracking, with --stills (every frame
# searched whole) and, when its bench has it, with --acquire-sweep (every frame in ACQUIRE, the
# budget in force: the sweep's bands in turn).
# INPUT defaults to the bundled sample; it is first converted (on the host) to a recording of the given
# format and size (default: 640x480 YUYV, as the C920 streams it); --restart-rows N gives MJPEG frames a
# restart marker every N rows of MCUs (convert's option: a camera stream that has them). --bench-args
# gives every bench run more options (e.g. "--min-radius 3.5"; both binaries must know them). Counts are
# exact and repeatable: qemu counts what the guest executes, whatever else the machine is doing.
set -euo pipefail
cd "$(dirname "$0")/.."
input=tests/data/sunny_sample; size=640x480; format=yuyv; frames=41; old=; new=; restart=0; extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size=$2; shift 2;; --format) format=$2; shift 2;; --frames) frames=$2; shift 2;;
    --compare) old=$(realpath "$2"); shift 2;;
    --bin) new=$(realpath "$2"); shift 2;;
    --restart-rows) restart=$2; shift 2;;
    --bench-args) read -r -a extra <<< "$2"; shift 2;;
    -h|--help) sed -n '2,18p' "$0"; exit 0;;
    *) input=$1; shift;;
  esac
done
target=armv7-unknown-linux-gnueabihf
plugin_dir=${ICOUNT_DIR:-target/icount}
tools=../shared/tools/arm-icount
[ -f "$plugin_dir/libicount.so" ] || bash "$tools/build.sh" "$(realpath -m "$plugin_dir")" >/dev/null
plugin=$(realpath "$plugin_dir/libicount.so")
cargo build --release --quiet --features board
[ -n "$new" ] || cargo build --release --quiet --features board --target $target
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
./target/release/balltrack convert --input "$input" --out "$work/rec" --format "$format" --size "$size" --max-frames "$frames" \
  --restart-rows "$restart" 2>/dev/null
run() { # binary, label, mode, extra bench args...
  local bin=$1 label=$2 mode=$3; shift 3
  qemu-arm -L /usr/arm-linux-gnueabihf -cpu cortex-a8 \
    -plugin "$plugin,roi=on,verbose=on" -d plugin -D "$work/$label/icount-$mode.log" \
    "$bin" bench --input "$work/rec" --repeat 1 --roi "${mode%-*}" --roi-map "$work/$label/map-$mode.csv" --json "$@" ${extra[@]+"${extra[@]}"} \
    > "$work/$label/bench-$mode.json"
}
# The board's ACQUIRE budget, as its configuration file sets it, for the runs that track (a binary
# older than --acquire-budget had it built in).
board_budget=$(sed -n 's/^acquire_budget_mi *= *\([0-9.]*\).*/\1/p' firmware/balltrack.toml)
report() { # binary, label
  mkdir -p "$work/$2"
  local budget=()
  if qemu-arm -L /usr/arm-linux-gnueabihf -cpu cortex-a8 "$1" bench --help 2>/dev/null | grep -- --acquire-budget >/dev/null; then
    budget=(--acquire-budget "$board_budget")
  fi
  run "$1" "$2" frame ${budget[@]+"${budget[@]}"}
  run "$1" "$2" stages ${budget[@]+"${budget[@]}"}
  # Every frame searched whole (--stills), for ACQUIRE figures over all frames rather than the first.
  run "$1" "$2" frame-stills --stills
  run "$1" "$2" stages-stills --stills
  # Every frame in ACQUIRE with the budget in force (--acquire-sweep): the bands of the sweep in turn.
  if qemu-arm -L /usr/arm-linux-gnueabihf -cpu cortex-a8 "$1" bench --help 2>/dev/null | grep -- --acquire-sweep >/dev/null; then
    run "$1" "$2" frame-sweep --acquire-sweep ${budget[@]+"${budget[@]}"}
    run "$1" "$2" stages-sweep --acquire-sweep ${budget[@]+"${budget[@]}"}
  fi
  echo "[$2: $1]"
  summarise "$work/$2"
}
summarise() {
python3 - "$1" <<'PY'
import sys, re, statistics as st
w = sys.argv[1]
def p95(v):
    s = sorted(v)
    return s[min(len(s) - 1, int(0.95 * len(s)))]
def load(mode):
    counts = [int(m.group(1)) for m in re.finditer(r"icount: roi \d+ insns (\d+)", open(f"{w}/icount-{mode}.log").read())]
    rows = [l.strip().split(",") for l in open(f"{w}/map-{mode}.csv").read().splitlines()[1:]]
    assert len(counts) == len(rows), (mode, len(counts), len(rows))
    return rows, counts
import os
def both(mode, still_label, sweep_label):
    """The tracked run, the --stills run and the --acquire-sweep run (when the binary has it) of a
    mode, regions that are not frames left out."""
    rows, counts = load(mode)
    r2, c2 = load(mode + "-stills")
    rows += [[p, f, still_label if s == "still" else s, g] for p, f, s, g in r2]
    counts += c2
    if os.path.exists(f"{w}/icount-{mode}-sweep.log"):
        r3, c3 = load(mode + "-sweep")
        rows += [[p, f, sweep_label, g] for p, f, s, g in r3 if s not in ("end", "skipped")]
        counts += [c for (p, f, s, g), c in zip(r3, c3) if s not in ("end", "skipped")]
    return [(r, c) for r, c in zip(rows, counts) if r[2] not in ("end", "skipped")]
by = {}
for (p, f, state, _), c in both("frame", "acquire(all frames, --stills)", "acquire(bands, --acquire-sweep)"):
    by.setdefault(state, []).append(c)
for state, v in sorted(by.items()):
    print(f"  {state:30} frames {len(v):3}  median {st.median(v)/1e6:7.3f} M  p95 {p95(v)/1e6:7.3f} M  max {max(v)/1e6:7.3f} M")
per = {}
for (p, f, state, stage), c in both("stages", "acquire(--stills)", "acquire(sweep)"):
    per.setdefault(state, {}).setdefault(f, {}).setdefault(stage, 0)
    per[state][f][stage] += c
import json
bench = json.loads([l for l in open(f"{w}/bench-frame.json").read().splitlines() if l.startswith("{")][-1])
heap = bench["peak_heap_bytes"]
print(f"  decoder: {bench.get('decoder', '(not reported)')}")
if os.path.exists(f"{w}/bench-frame-sweep.json"):
    sw = json.loads([l for l in open(f"{w}/bench-frame-sweep.json").read().splitlines() if l.startswith("{")][-1])
    print(f"  ACQUIRE sweep: {sw.get('acquire_sweep_frames')} frames per whole frame; ball first reported at frame"
          f" {bench.get('first_found_frame')} of the tracked run, {sw.get('first_found_frame')} of the sweep run (0-based)")
print(f"  peak heap in the ARM bench: {heap/1e6:.2f} MB (Rust allocations; libjpeg-turbo's own malloc is not counted)")
print("  per stage (median over frames, M instructions):")
for state, frames in sorted(per.items()):
    stages = sorted({s for fr in frames.values() for s in fr})
    print(f"    {state:18} " + "  ".join(f"{s} {st.median([fr.get(s, 0) for fr in frames.values()])/1e6:.3f}" for s in stages))
PY
}
echo "Cortex-A8 guest instructions per frame, $format $size (restart rows: $restart), $frames frames of $input (qemu-arm -cpu cortex-a8, exact counts):"
[ -z "$old" ] || report "$old" old
report "${new:-target/$target/release/balltrack}" new
