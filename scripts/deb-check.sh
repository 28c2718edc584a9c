#!/usr/bin/env bash
# Builds the Debian package of the board build (cargo deb, metadata in Cargo.toml) and checks it:
# control fields, file list, maintainer scripts (user created, units enabled, nothing started), then
# unpacks it with dpkg into a scratch root and checks every path the systemd units and the udev rule
# name is there, runs the packaged binary under qemu-arm, and runs lintian when it is installed.
#   scripts/deb-check.sh            # build, then check
#   scripts/deb-check.sh FILE.deb   # check a package built before
# Needs: cargo-deb (installed with `cargo install cargo-deb` when missing), the armv7 cross toolchain,
# dpkg; qemu-arm, systemd-analyze and lintian are used when present (lintian is installed under CI).
# Exit status 1 on the first failed check; lintian's findings are printed, not enforced.
set -euo pipefail
cd "$(dirname "$0")/.."

target=armv7-unknown-linux-gnueabihf
fail() { echo "deb-check: FAILED: $*" >&2; exit 1; }
note() { echo "deb-check: $*"; }

if [ $# -ge 1 ]; then
  deb=$1
else
  if ! cargo deb --version >/dev/null 2>&1; then
    note "cargo-deb is missing: cargo install cargo-deb --locked"
    cargo install cargo-deb --locked
  fi
  # The features (board) and every file come from [package.metadata.deb]; the build is the one the
  # armv7 test run made, so this mostly packages.
  deb=$(cargo deb --target "$target" --strip | tail -n 1)
fi
[ -f "$deb" ] || fail "no package at $deb"
note "package $deb ($(du -h "$deb" | cut -f1))"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "== control (dpkg-deb -I)"
dpkg-deb -I "$deb" | tee "$work/info"
field() { dpkg-deb -f "$deb" "$1"; }
[ "$(field Package)" = balltrack ] || fail "Package is $(field Package)"
[ "$(field Architecture)" = armhf ] || fail "Architecture is $(field Architecture), not armhf"
field Depends | grep -qw adduser || fail "Depends lacks adduser (the postinst creates the user with it)"

echo "== files (dpkg-deb -c)"
dpkg-deb -c "$deb" | tee "$work/list"
expect_files=(
  ./usr/bin/balltrack
  ./usr/libexec/balltrack/pins.sh
  ./etc/balltrack/balltrack.toml
  ./usr/lib/systemd/system/balltrack.service
  ./usr/lib/systemd/system/balltrack-pins.service
  ./usr/lib/udev/rules.d/81-balltrack-pwm.rules
  ./usr/share/balltrack/models/svm2015.json
  ./usr/share/balltrack/models/patches2015-all.json
  ./usr/share/balltrack/models/verifier.json
  ./usr/share/doc/balltrack/copyright
  ./usr/share/lintian/overrides/balltrack
)
for f in "${expect_files[@]}"; do
  awk '{print $6}' "$work/list" | grep -qx -- "$f" || fail "the package lacks $f"
done
# Everything is root's: the service user owns only what the postinst creates.
not_root=$(awk '$2 != "root/root" && $2 != "0/0"' "$work/list")
[ -z "$not_root" ] || fail "files not owned by root: $not_root"

echo "== maintainer scripts"
dpkg-deb -e "$deb" "$work/control"
grep -qx /etc/balltrack/balltrack.toml "$work/control/conffiles" ||
  fail "/etc/balltrack/balltrack.toml is not a conffile (an upgrade would overwrite the user's config)"
post="$work/control/postinst"
[ -x "$post" ] || fail "no executable postinst"
grep -q 'adduser --system' "$post" || fail "postinst does not create the balltrack system user"
user_line=$(grep -n 'adduser --system' "$post" | head -n 1 | cut -d: -f1)
for unit in balltrack.service balltrack-pins.service; do
  n=$(grep -c "deb-systemd-helper enable $unit" "$post" || true)
  [ "$n" = 1 ] || fail "postinst enables $unit $n times (expected once)"
  enable_line=$(grep -n "deb-systemd-helper enable $unit" "$post" | cut -d: -f1)
  [ "$enable_line" -gt "$user_line" ] || fail "postinst enables $unit before it creates the user"
done
if grep -E '^[[:space:]]*(deb-systemd-invoke|systemctl)[^#]*[[:space:]](start|restart)[[:space:]]' "$post"; then
  fail "postinst starts a service: the package must enable, not start"
fi
sh -n "$post" || fail "postinst is not valid sh"
for s in prerm postrm preinst; do
  [ -f "$work/control/$s" ] && { sh -n "$work/control/$s" || fail "$s is not valid sh"; }
done
# Run it, with every program it may call replaced by a stub that logs the call (PATH holds only the
# stubs, so a program added to the script later fails here rather than touching this machine).
stub=$work/stub
mkdir -p "$stub"
for prog in adduser getent install udevadm deb-systemd-helper deb-systemd-invoke systemctl; do
  printf '#!/bin/sh\necho "%s $*" >> "%s"\n' "$prog" "$work/calls" > "$stub/$prog"
done
# getent: no balltrack user yet; of the groups only dialout and video, as on a desktop.
printf '#!/bin/sh\necho "getent $*" >> "%s"\ncase "$1 $2" in "group dialout"|"group video") exit 0;; esac\nexit 2\n' \
  "$work/calls" > "$stub/getent"
chmod +x "$stub"/*
PATH=$stub /bin/sh "$post" configure "" 2>/dev/null || fail "postinst configure failed (with stubs)"
calls=$(cat "$work/calls")
grep -qx 'adduser --system --group --no-create-home --home /var/lib/balltrack --quiet balltrack' <<<"$calls" ||
  fail "postinst did not create the system user: $calls"
grep -qx 'adduser --quiet balltrack dialout' <<<"$calls" || fail "postinst did not add the user to dialout"
if grep -q 'adduser --quiet balltrack gpio' <<<"$calls"; then fail "postinst added the user to a missing group"; fi
grep -q '^install -d -o balltrack -g balltrack .*/var/log/balltrack' <<<"$calls" ||
  fail "postinst did not create /var/log/balltrack"
for unit in balltrack.service balltrack-pins.service; do
  grep -qx "deb-systemd-helper enable $unit" <<<"$calls" || fail "postinst did not enable $unit: $calls"
done
if grep -E '^(deb-systemd-invoke|systemctl) .*(start|restart)' <<<"$calls"; then
  fail "postinst started a service"
fi
note "postinst creates the user, enables both units, starts nothing; the config is a conffile"

echo "== unpacked into a scratch root (dpkg --root ... --unpack)"
root=$work/root
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates" "$root/var/lib/dpkg/triggers"
touch "$root/var/lib/dpkg/status" "$root/var/lib/dpkg/available"
if [ -f "$work/control/preinst" ]; then
  # A preinst would run chrooted into the scratch root, which has no shell: take the files only.
  dpkg-deb -x "$deb" "$root"
else
  dpkg --root="$root" --force-architecture --force-depends --force-not-root --log=/dev/null \
    --unpack "$deb" >/dev/null
  grep -qx /usr/bin/balltrack "$root/var/lib/dpkg/info/balltrack.list" ||
    fail "dpkg did not record /usr/bin/balltrack"
fi
# Every program and file the units and the udev rule name must be in the package, where they say.
for unit in "$root"/usr/lib/systemd/system/balltrack*.service; do
  while read -r path; do
    # An unpacked conffile waits as FILE.dpkg-new until `dpkg --configure` (which runs the postinst).
    if grep -qx -- "$path" "$work/control/conffiles" && [ -e "$root$path.dpkg-new" ]; then
      note "$(basename "$unit"): $path is there (a conffile, unpacked as $path.dpkg-new)"
      continue
    fi
    [ -e "$root$path" ] || fail "$(basename "$unit") names $path, which the package does not install"
    case $path in */bin/* | */libexec/*) [ -x "$root$path" ] || fail "$path is not executable" ;; esac
    note "$(basename "$unit"): $path is there"
  done < <(grep -E '^(ExecStart|ExecStopPost|ExecStartPre)=' "$unit" | cut -d= -f2- |
    tr ' ' '\n' | sed 's/^[-@+!]*//' | grep -E '^/(usr|etc|lib)/')
  grep -q '^User=balltrack' "$unit" || grep -q '^Type=oneshot' "$unit" ||
    fail "$(basename "$unit") does not run as the balltrack user"
done
[ -f "$root/usr/lib/udev/rules.d/81-balltrack-pwm.rules" ] || fail "udev rule missing"
if command -v systemd-analyze >/dev/null && [ -d /usr/lib/systemd/system ]; then
  # systemd's own check of the units against the scratch root (its targets borrowed from this
  # machine): directives, and that every Exec program exists and is executable there.
  cp -rn /usr/lib/systemd/system/. "$root/usr/lib/systemd/system/"
  systemd-analyze verify --root="$root" balltrack.service balltrack-pins.service ||
    fail "systemd-analyze verify rejects the units"
  note "systemd-analyze verify: both units ok in the scratch root"
else
  echo "!! WARNING: systemd-analyze is missing: the units were NOT verified by systemd"
fi
# The board's dirs the service writes to come from the postinst, not the package.
grep -q 'install -d -o balltrack -g balltrack.*/var/log/balltrack' "$post" ||
  fail "postinst does not create /var/log/balltrack for the service user"
# The packaged binary is the ARM board build.
machine=$(od -An -tx1 -j18 -N2 "$root/usr/bin/balltrack" | tr -d ' ')
[ "$machine" = 2800 ] || fail "/usr/bin/balltrack is not an ARM executable (e_machine $machine)"
if command -v qemu-arm >/dev/null; then
  qemu=(qemu-arm -cpu cortex-a8)
  "${qemu[@]}" "$root/usr/bin/balltrack" --version
  "${qemu[@]}" "$root/usr/bin/balltrack" probe --help >/dev/null ||
    fail "the packaged binary has no probe command: not the board build"
  record_help=$("${qemu[@]}" "$root/usr/bin/balltrack" record --help) ||
    fail "the packaged binary has no record command: not the board build"
  grep -q -- --device <<<"$record_help" || fail "record --help names no --device"
  note "the packaged binary runs under qemu-arm and has the board commands (record, probe)"
else
  echo "!! WARNING: qemu-arm is missing: the packaged binary was NOT run"
fi

echo "== lintian"
if ! command -v lintian >/dev/null && [ "${CI:-}" = true ] && [ "$(id -u)" = 0 ]; then
  apt-get install -y -qq --no-install-recommends lintian >/dev/null ||
    { apt-get update -qq && apt-get install -y -qq --no-install-recommends lintian >/dev/null; } || true
fi
if command -v lintian >/dev/null; then
  # Reported, not enforced: what it still says is listed in the issue notes.
  lintian --tag-display-limit 0 "$deb" || true
else
  echo "!! WARNING: lintian is not installed (apt-get install lintian): the package was NOT linted"
fi
note "ok: $deb"
