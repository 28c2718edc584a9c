#!/usr/bin/env bash
# What the web view costs the flight loop: Cortex-A8 guest instructions per frame (qemu-arm -cpu
# cortex-a8 with the instruction-counting plugin, ../shared/tools/arm-icount), view off / on with nobody
# watching / one viewer / four viewers, for 640x480 YUYV and 1280x720 MJPEG recordings made from the
# bundled sample.
# Each count is one Flight::step (capture, decode, track, point, log, publish), all threads (the table
# thread is idle: the 2015 model alone, no light correction; the logger's work lands where it runs);
# with viewers, every 7th frame also carries the server's work for them: one JPEG (forwarded for MJPEG,
# encoded for YUYV) and per page a status and a copy of the JPEG's bytes.
#
#   scripts/view-cost.sh [--frames N]
set -euo pipefail
cd "$(dirname "$0")/.."
frames=41
[ "${1:-}" = "--frames" ] && frames=$2
target=armv7-unknown-linux-gnueabihf
plugin_dir=${ICOUNT_DIR:-target/icount}
[ -f "$plugin_dir/libicount.so" ] || bash ../shared/tools/arm-icount/build.sh "$(realpath -m "$plugin_dir")" >/dev/null
plugin=$(realpath "$plugin_dir/libicount.so")
cargo build --release --quiet
cargo build --release --quiet --features board --target $target --example view_cost
bin=target/$target/release/examples/view_cost
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for fmt in yuyv:640x480 mjpeg:1280x720; do
  ./target/release/balltrack convert --input tests/data/sunny_sample --out "$work/${fmt%%:*}" \
    --format "${fmt%%:*}" --size "${fmt#*:}" --max-frames "$frames" 2>/dev/null
  for mode in off idle viewer viewers4; do
    echo "== $fmt $mode" >&2
    qemu-arm -L /usr/arm-linux-gnueabihf -cpu cortex-a8 -plugin "$plugin,roi=on,verbose=on" -d plugin \
      -D "$work/${fmt%%:*}-$mode.log" "$bin" "$work/${fmt%%:*}" "$mode" "$frames" > "$work/${fmt%%:*}-$mode.kinds" 2>/dev/null
  done
done
python3 - "$work" <<'PY'
import re, sys, statistics as st
w = sys.argv[1]
def counts(name):
    c = [int(m.group(1)) for m in re.finditer(r"icount: roi \d+ insns (\d+)", open(f"{w}/{name}.log").read())]
    kinds = open(f"{w}/{name}.kinds").read().strip()
    assert len(c) == len(kinds), (name, len(c), len(kinds))
    return [n for n, k in zip(c, kinds) if k == "F"]
print("Cortex-A8 guest instructions per frame (Flight::step, all threads; qemu-arm -cpu cortex-a8, exact):")
for fmt, label in [("yuyv", "640x480 YUYV"), ("mjpeg", "1280x720 MJPEG")]:
    off = counts(f"{fmt}-off")
    print(f"  {label}, {len(off)} frames")
    for mode in ["off", "idle", "viewer", "viewers4"]:
        v = counts(f"{fmt}-{mode}")
        print(f"    {mode:8} median {st.median(v)/1e6:8.4f} M  mean {st.mean(v)/1e6:8.4f} M"
              f"  median/off {st.median(v)/st.median(off):.4f}  mean/off {st.mean(v)/st.mean(off):.4f}"
              f"  median difference {(st.median(v)-st.median(off))/1e3:+.1f} k")
PY
