#!/usr/bin/env bash
# Soak: `balltrack run` replaying the bundled recording in a loop at full speed for SECONDS (default
# 3600) against the fake PWM tree and the UT390B simulator. Prints the resident size every minute,
# then checks the summary against the logs: every frame logged, nothing dropped, counters consistent.
# Usage: scripts/soak.sh [SECONDS] [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-3600}
work=${2:-$(mktemp -d)}
mkdir -p "$work"
cargo build --release --quiet
bt=$PWD/target/release/balltrack
"$bt" gimbal --pwm-root "$work/sys" --make-fake-tree center >/dev/null
"$bt" laser-sim --single-ms 30 > "$work/laser.txt" 2>/dev/null &
sim=$!
for _ in $(seq 50); do [ -s "$work/laser.txt" ] && break; sleep 0.1; done
port=$(head -n 1 "$work/laser.txt" | grep -o '/dev/pts/[0-9]*')
cat > "$work/soak.toml" <<CFG
[camera]
input = "$PWD/tests/data/sunny_sample"
realtime = false
loops = 0
[pwm]
root = "$work/sys"
[laser]
port = "$port"
mode = "single"
gate_on_target = false
[log]
dir = "$work/logs"
flush_ms = 1000
CFG
"$bt" run --config "$work/soak.toml" 2> "$work/stderr.txt" &
pid=$!
start=$(date +%s)
echo "soak: pid $pid, $secs s, logs in $work/logs"
while [ $(( $(date +%s) - start )) -lt "$secs" ]; do
    rss=$(awk '/VmRSS/ {print $2}' /proc/$pid/status)
    echo "t=$(( $(date +%s) - start ))s rss=${rss}kB $(grep '"health"' "$work/stderr.txt" | tail -n 1)"
    sleep 60
done
kill -TERM $pid
wait $pid || true
kill $sim 2>/dev/null || true
summary=$(grep '"summary"' "$work/stderr.txt" | tail -n 1)
echo "$summary"
python3 - "$work" "$summary" <<'PY'
import csv, glob, json, sys
work, summary = sys.argv[1], json.loads(sys.argv[2])["summary"]
def rows(pattern):
    n = 0
    for f in sorted(glob.glob(pattern)):
        with open(f) as fh:
            n += sum(1 for _ in csv.reader(fh)) - 1
    return n
frames = rows(work + "/logs/run-0001/frames*.csv")
laser = rows(work + "/logs/run-0001/laser*.csv")
print("frames logged", frames, "of", summary["frames"], "| laser records", laser, "of", summary["distances"], "distances")
ok = frames == summary["frames"] and summary["log_dropped"] == 0 and summary["log_errors"] == 0 and summary["parked"]
print("OK" if ok else "FAILED")
sys.exit(0 if ok else 1)
PY
