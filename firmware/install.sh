#!/bin/sh
# Installs a cross-built balltrack and its files on the BeagleBone, where the Debian package puts them
# (the systemd units name those paths). The package is the usual way: `sudo apt install ./balltrack_*.deb`
# (README "On the BeagleBone"); this script is for a board without dpkg. Run on the board as root:
#   sudo ./install.sh ./balltrack
# (build it with `cargo build --release --features board --target armv7-unknown-linux-gnueabihf`, copy this folder
# and target/armv7-unknown-linux-gnueabihf/release/balltrack to the board).
set -eu
bin=${1:?usage: install.sh PATH_TO_BALLTRACK_BINARY}
here=$(cd "$(dirname "$0")" && pwd)
id balltrack >/dev/null 2>&1 || useradd --system --no-create-home --groups gpio,dialout,video balltrack
install -m 0755 "$bin" /usr/bin/balltrack
install -d /usr/libexec/balltrack /usr/share/balltrack/models /etc/balltrack /var/log/balltrack /var/lib/balltrack
install -m 0755 "$here/pins.sh" /usr/libexec/balltrack/pins.sh
install -m 0644 "$here"/models/*.json /usr/share/balltrack/models/
[ -f /etc/balltrack/balltrack.toml ] || install -m 0644 "$here/balltrack.toml" /etc/balltrack/balltrack.toml
chown balltrack:balltrack /var/log/balltrack /var/lib/balltrack
install -m 0644 "$here/udev/81-balltrack-pwm.rules" /etc/udev/rules.d/81-balltrack-pwm.rules
install -m 0644 "$here/systemd/balltrack.service" "$here/systemd/balltrack-pins.service" /etc/systemd/system/
udevadm control --reload-rules && udevadm trigger --subsystem-match=pwm || true
systemctl daemon-reload
systemctl enable balltrack-pins.service balltrack.service
/usr/bin/balltrack config check /etc/balltrack/balltrack.toml || echo "fix /etc/balltrack/balltrack.toml, then: systemctl start balltrack"
echo "installed; check with: balltrack gimbal sweep; balltrack laser --port /dev/ttyS1 measure; then systemctl start balltrack"
