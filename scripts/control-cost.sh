#!/usr/bin/env bash
# What the pointing law costs per frame on the Cortex-A8: guest instructions (qemu-arm -cpu cortex-a8
# with the instruction-counting plugin, ../shared/tools/arm-icount, exact counts) of one
# PointingController::update, over a ball swinging at up to 30 deg/s with gaps (examples/control_cost.rs).
#
#   scripts/control-cost.sh [--frames N]
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/icount.sh
icount_setup 300 2,6 "$@"
cargo build --release --quiet --features board --target $target --example control_cost
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
icount_run "$work/log" "target/$target/release/examples/control_cost" "$frames" >/dev/null
python3 - "$work/log" <<'PY'
import re, sys, statistics as st
c = [int(m.group(1)) for m in re.finditer(r"icount: roi \d+ insns (\d+)", open(sys.argv[1]).read())]
assert c, "no counted regions"
print(f"Cortex-A8 guest instructions per PointingController::update, {len(c)} frames "
      f"(qemu-arm -cpu cortex-a8, exact): median {st.median(c)/1e3:.1f} k, "
      f"p95 {sorted(c)[int(0.95*(len(c)-1))]/1e3:.1f} k, worst {max(c)/1e3:.1f} k")
PY
