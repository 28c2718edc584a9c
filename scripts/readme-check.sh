#!/usr/bin/env bash
# Runs every command block of README.md and docs/*.md that is marked runnable, on the bundled data,
# and fails when one fails. Then checks what the blocks left: `git status` as clean as before, and a
# second `cargo build --release` that compiles nothing (the rebuild trap).
#
# A block is marked by an HTML comment on the line before its ```sh fence:
#   <!-- runnable -->                 run it; it must exit 0
#   <!-- runnable: stop after N s --> run it, and after N seconds send SIGINT (Ctrl-C) to what is
#                                     still running: a program that runs until Ctrl-C; it must stop
#                                     cleanly then (exit 0)
# Each block runs with bash -euo pipefail from the checkout, in the order of the files; out/ is made
# first (the blocks write there or under other directories .gitignore names).
#
# Usage: scripts/readme-check.sh [FILE.md ...]   (default: README.md docs/*.md)
set -euo pipefail
cd "$(dirname "$0")/.."
files=("$@")
[ ${#files[@]} -gt 0 ] || files=(README.md docs/*.md)

before=$(git status --porcelain --untracked-files=all)
mkdir -p out
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# Splits the marked blocks into $work/NNN.sh, each with a first line "# FILE:LINE STOP_SECONDS".
awk -v out="$work" '
    FNR == 1 { mark = ""; inblock = 0 }
    /^[[:space:]]*<!-- runnable(: stop after [0-9]+ s)? -->[[:space:]]*$/ {
        mark = "0"; if (match($0, /[0-9]+/)) mark = substr($0, RSTART, RLENGTH); next
    }
    inblock && /^[[:space:]]*```[[:space:]]*$/ { inblock = 0; close(f); next }
    inblock { sub(indent, ""); print > f; next }
    /^[[:space:]]*```sh/ && mark != "" {
        n++; f = sprintf("%s/%03d.sh", out, n); inblock = 1
        match($0, /^[[:space:]]*/); indent = "^" substr($0, 1, RLENGTH)
        printf "# %s:%d %s\n", FILENAME, FNR, mark > f; mark = ""; next
    }
    /[^[:space:]]/ { mark = "" }
' "${files[@]}"

shopt -s nullglob
blocks=("$work"/*.sh)
[ ${#blocks[@]} -gt 0 ] || { echo "readme-check: no runnable blocks in ${files[*]}" >&2; exit 1; }
failed=0
for b in "${blocks[@]}"; do
    read -r _ where stop < "$b"
    echo "== readme-check: $where"
    start=$SECONDS
    if [ "$stop" = 0 ]; then
        bash -euo pipefail "$b" > "$work/log" 2>&1 && rc=0 || rc=$?
    else
        # In a process group of its own, so that Ctrl-C (SIGINT) reaches the program as from a
        # terminal; a program that runs until Ctrl-C must then stop cleanly (exit 0).
        setsid bash -euo pipefail "$b" > "$work/log" 2>&1 &
        pid=$!
        for _ in $(seq $((stop * 10))); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -INT -- "-$pid" 2>/dev/null || true
        wait "$pid" && rc=0 || rc=$?
    fi
    if [ $rc != 0 ]; then
        echo "!! readme-check: the block at $where failed (exit $rc); its output:" >&2
        tail -n 30 "$work/log" >&2
        failed=1
    else
        echo "   ok ($((SECONDS - start)) s)"
    fi
done

after=$(git status --porcelain --untracked-files=all)
if [ "$before" != "$after" ]; then
    echo "!! readme-check: the blocks changed what git sees (write under out/ or an ignored directory):" >&2
    diff <(echo "$before") <(echo "$after") >&2 || true
    failed=1
fi
# -v names every unit: a second build that is up to date says "Fresh" for each, never "Compiling"
# or "Dirty".
if cargo build --release -v 2>&1 | grep -E '^[[:space:]]*(Compiling|Dirty|Running `.*build-script)' >&2; then
    echo "!! readme-check: a second cargo build --release compiled again (above): a rebuild trap" >&2
    failed=1
fi
[ $failed = 0 ] && echo "== readme-check: ${#blocks[@]} blocks ok, git status unchanged, nothing rebuilt"
exit $failed
