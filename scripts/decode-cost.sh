#!/usr/bin/env bash
# What MJPEG decoding costs per frame on the Cortex-A8, by part: guest instructions (qemu-arm -cpu
# cortex-a8 with the instruction-counting plugin, ../shared/tools/arm-icount, exact counts) of the
# entropy (Huffman) decoding alone, a 1/8 DCT-scaled decode and a full libjpeg-turbo decode of the
# same frames (examples/decode_cost.rs), for MJPEG recordings made from the bundled sample at each
# size. The entropy figure is the floor no crop or scale avoids; it includes libjpeg-turbo's
# allocation of the whole-frame coefficient arrays (tj3Transform with TJXOPT_NOOUTPUT).
#
#   scripts/decode-cost.sh [--frames N] [--sizes "1280x720 1920x1080"]
set -euo pipefail
cd "$(dirname "$0")/.."
frames=21; sizes="1280x720 1920x1080"
while [ $# -gt 0 ]; do
  case "$1" in
    --frames) frames=$2; shift 2;; --sizes) sizes=$2; shift 2;;
    -h|--help) sed -n '2,9p' "$0"; exit 0;;
    *) echo "unknown argument $1" >&2; exit 2;;
  esac
done
target=armv7-unknown-linux-gnueabihf
plugin_dir=${ICOUNT_DIR:-target/icount}
[ -f "$plugin_dir/libicount.so" ] || bash ../shared/tools/arm-icount/build.sh "$(realpath -m "$plugin_dir")" >/dev/null
plugin=$(realpath "$plugin_dir/libicount.so")
cargo build --release --quiet --features board
cargo build --release --quiet --features board,experimental --target $target --example decode_cost
bin=target/$target/release/examples/decode_cost
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
for size in $sizes; do
  ./target/release/balltrack convert --input tests/data/sunny_sample --out "$work/$size" \
    --format mjpeg --size "$size" --max-frames "$frames" 2>/dev/null
  echo "== $size" >&2
  qemu-arm -L /usr/arm-linux-gnueabihf -cpu cortex-a8 -plugin "$plugin,roi=on,verbose=on" -d plugin \
    -D "$work/$size.log" "$bin" "$work/$size" "$frames" > "$work/$size.kinds"
done
python3 - "$work" $sizes <<'PY'
import re, sys, statistics as st
w, sizes = sys.argv[1], sys.argv[2:]
names = {"E": "entropy only", "S": "1/8 scaled", "F": "full decode"}
print("Cortex-A8 guest instructions per MJPEG frame, bundled sample (qemu-arm -cpu cortex-a8, exact):")
for size in sizes:
    c = [int(m.group(1)) for m in re.finditer(r"icount: roi \d+ insns (\d+)", open(f"{w}/{size}.log").read())]
    kinds = open(f"{w}/{size}.kinds").read().strip()
    assert len(c) == len(kinds), (size, len(c), len(kinds))
    by = {}
    for n, k in zip(c, kinds):
        by.setdefault(k, []).append(n)
    ent = st.median(by["E"])
    print(f"  {size} MJPEG, {len(by['E'])} frames")
    for k in "ESF":
        v = by[k]
        print(f"    {names[k]:13} median {st.median(v)/1e6:8.3f} M  worst {max(v)/1e6:8.3f} M"
              f"  entropy share of median {ent/st.median(v):6.1%}")
PY
