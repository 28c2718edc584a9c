#!/usr/bin/env bash
# What the MAVLink link costs the flight loop on the Cortex-A8: guest instructions per Flight::step
# (qemu-arm -cpu cortex-a8 with the instruction-counting plugin, ../shared/tools/arm-icount, exact
# counts, all threads) on the bundled sample, without a link and with the real MAVLink device on an
# in-memory link played by the example as the autopilot (ATTITUDE at 50 Hz, TIMESYNC answered, a
# heartbeat a second; LANDING_TARGET and DEBUG_VECT going out at the default send_hz): see
# examples/link_cost.rs for what each bracket holds.
#
#   scripts/link-cost.sh [--frames N]
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/icount.sh
icount_setup 41 2,9 "$@"
cargo build --release --quiet --features board --target $target --example link_cost
bin=target/$target/release/examples/link_cost
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for mode in off link; do
  echo "== $mode" >&2
  icount_run "$work/$mode.log" "$bin" "$mode" "$frames" > "$work/$mode.out" 2> "$work/$mode.err"
  grep -E '^(loop|link):' "$work/$mode.err" >&2 || true
done
python3 - "$work" <<'PY'
import re, sys, statistics as st
w = sys.argv[1]
def counts(mode):
    """The counts of the brackets that held a frame (the example prints one letter per bracket)."""
    c = [int(m.group(1)) for m in re.finditer(r"icount: roi \d+ insns (\d+)", open(f"{w}/{mode}.log").read())]
    kinds = open(f"{w}/{mode}.out").read().split()[-1]
    assert len(c) == len(kinds), (mode, len(c), len(kinds))
    return [n for n, k in zip(c, kinds) if k == "F"]
off, link = counts("off"), counts("link")
assert len(off) == len(link), (len(off), len(link))
print(f"Cortex-A8 guest instructions per Flight::step, bundled sample, {len(off)} frames "
      "(qemu-arm -cpu cortex-a8, exact, all threads):")
for name, v in [("no link", off), ("link", link)]:
    print(f"  {name:8} median {st.median(v)/1e6:9.4f} M  mean {st.mean(v)/1e6:9.4f} M")
d = [b - a for a, b in zip(off, link)]
print(f"  link - no link: medians {(st.median(link)-st.median(off))/1e3:+.1f} k, "
      f"means {(st.mean(link)-st.mean(off))/1e3:+.1f} k "
      f"({100*(st.mean(link)-st.mean(off))/st.mean(off):+.2f} % of the mean); "
      f"frame by frame: median {st.median(d)/1e3:+.1f} k, mean {st.mean(d)/1e3:+.1f} k")
PY
