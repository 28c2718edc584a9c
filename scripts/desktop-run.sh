#!/usr/bin/env bash
# The onboard program on a desktop, end to end: a start-up recording made from the bundled one (the
# Pixhawk's power LED coming on at a known time, and an attitude log in Pixhawk time), `balltrack run`
# on it with a fake PWM tree for the servos, the UT390B simulator on a pseudo-terminal for the laser
# and the LED sync on; then `sync` (the same sync offline), `locate` and a plot of the run.
#
# Usage: scripts/desktop-run.sh [WORK_DIR]     (default: desktop-run/ in the checkout)
#   GATE_ON_TARGET=true scripts/desktop-run.sh  keeps the shipped default: a shot only while the
#   gimbal is on target, which a replay (the recording does not follow the gimbal) may never be, so
#   laser.csv may stay empty. The default here is false, so the laser fires.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-desktop-run}
gate=${GATE_ON_TARGET:-false}
bt=${BALLTRACK:-./target/release/balltrack}   # BALLTRACK=path: another build of it
[ -x "$bt" ] || cargo build --release
mkdir -p "$work"
work=$(cd "$work" && pwd)

# The start-up recording: LED on at 200 ms (bottom left), so Pixhawk time zero is at 543.67 ms.
rm -rf "$work/startup"
"$bt" led-startup --input tests/data/sunny_sample --out "$work/startup"

"$bt" gimbal --pwm-root "$work/fakesys" --make-fake-tree center >/dev/null
# The simulator prints its pty path on its first line; a shot takes 200 ms.
"$bt" laser-sim --single-ms 200 --distances-mm 4321,4400 > "$work/laser-sim.txt" &
sim=$!
trap 'kill "$sim" 2>/dev/null || true' EXIT
for _ in $(seq 50); do
    pty=$(head -n 1 "$work/laser-sim.txt" | grep -o '/dev/pts/[0-9]*' || true)
    [ -n "$pty" ] && break
    sleep 0.1
done
[ -n "$pty" ] || { echo "desktop-run: the laser simulator printed no pty path" >&2; exit 1; }

# Relative paths written in a config are relative to the config file (here: $work).
cat > "$work/desktop.toml" <<CFG
[camera]
input = "startup"              # made above by \`balltrack led-startup\`
realtime = true                # at the recording's own pace (30 fps), so the laser has time to shoot

[pwm]
root = "fakesys"               # made above by \`balltrack gimbal --make-fake-tree\`

[laser]
port = "$pty"
mode = "single"
gate_on_target = $gate

[log]
dir = "logs"

[sync]
enabled = true                 # the LED is searched for in the first frames (or give led_roi)
frames = 30
CFG

"$bt" config check "$work/desktop.toml"
"$bt" run --config "$work/desktop.toml"
run=$(ls -d "$work"/logs/run-* | sort | tail -n 1)
cat "$run/sync.json"
"$bt" sync --input "$work/startup" --frames 30
"$bt" locate --track "$run/frames.csv" --attitude "$work/startup/attitude.csv" --size 720x480 \
    --config "$work/desktop.toml" --out "$run/located.csv"
"$bt" plot --track "$run/frames.csv" --located "$run/located.csv" --size 720x480 --out "$run/flight.svg"
echo "desktop-run: logs in $run (frames.csv, laser.csv, sync.json, located.csv, flight.svg)"
