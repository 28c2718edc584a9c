#!/usr/bin/env python3
"""A stand-in autopilot for balltrack's MAVLink end-to-end test, written on pymavlink (PyPI), so the
other side of the link is an implementation independent of balltrack's.

It speaks MAVLink 2 on a pseudo-terminal (--pty) or on UDP localhost (--udp): a HEARTBEAT and a
SYSTEM_TIME every second, ATTITUDE at --attitude-hz for one fixed rotation, and it answers TIMESYNC
requests from a boot clock whose truth it prints first, as one JSON line on stdout:

    {"path": "/dev/pts/N"} or {"udp_port": N}, plus "k0_us", "boot_age_us", "drift_ppm"

Its boot clock reads, at CLOCK_MONOTONIC time k (us): boot_age_us + (k - k0_us) * (1 + drift_ppm/1e6).
With --yaw-rate-dps the yaw turns at that rate from --yaw-deg at boot_age_us (the roll and pitch
fixed), and the ATTITUDE body rates are those of that turn. With --north-speed-m-s, a
LOCAL_POSITION_NED goes with every ATTITUDE: the vehicle at (--north-m + speed * (t - boot_age_us),
--east-m, --down-m) m, moving north at that speed. --flood-hz adds ATTITUDE at that rate and
a burst of garbage bytes every 10 ms (for the vision loop's frame times under a flooded link).
When --seconds have passed it prints a second JSON line: what it decoded from balltrack, with every
LANDING_TARGET as [time_usec, angle_x, angle_y, distance, size_x] and every DEBUG_VECT as
[time_usec, name, x, y, z].
"""

import argparse
import json
import math
import os
import select
import signal
import socket
import sys
import time
import tty

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as mav2  # noqa: E402
from peer_common import PtyLine, UdpLine, kernel_us  # noqa: E402


class BootClock:
    def __init__(self, boot_age_us, drift_ppm):
        self.k0 = kernel_us()
        self.age = boot_age_us
        self.rate = 1.0 + drift_ppm * 1e-6

    def us(self):
        return self.age + (kernel_us() - self.k0) * self.rate


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    side = ap.add_mutually_exclusive_group(required=True)
    side.add_argument("--pty", action="store_true")
    side.add_argument("--udp", action="store_true")
    ap.add_argument("--system-id", type=int, default=1)
    ap.add_argument("--boot-age-us", type=int, default=123_456_789)
    ap.add_argument("--drift-ppm", type=float, default=0.0)
    ap.add_argument("--attitude-hz", type=float, default=50.0)
    ap.add_argument("--roll-deg", type=float, default=0.0)
    ap.add_argument("--pitch-deg", type=float, default=0.0)
    ap.add_argument("--yaw-deg", type=float, default=0.0)
    ap.add_argument("--yaw-rate-dps", type=float, default=0.0)
    ap.add_argument("--north-speed-m-s", type=float, default=None)
    ap.add_argument("--north-m", type=float, default=0.0)
    ap.add_argument("--east-m", type=float, default=0.0)
    ap.add_argument("--down-m", type=float, default=0.0)
    ap.add_argument("--flood-hz", type=float, default=0.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()

    line = PtyLine() if a.pty else UdpLine()
    clock = BootClock(a.boot_age_us, a.drift_ppm)
    link = mav2.MAVLink(line, srcSystem=a.system_id, srcComponent=1)
    link.robust_parsing = True
    where = {"path": line.path} if a.pty else {"udp_port": line.port}
    where.update(k0_us=clock.k0, boot_age_us=a.boot_age_us, drift_ppm=a.drift_ppm)
    print(json.dumps(where), flush=True)

    roll, pitch = math.radians(a.roll_deg), math.radians(a.pitch_deg)
    yaw_rate = math.radians(a.yaw_rate_dps)
    # A turn about the vertical at fixed roll and pitch, as body rates p, q, r.
    body_rates = (-yaw_rate * math.sin(pitch), yaw_rate * math.sin(roll) * math.cos(pitch),
                  yaw_rate * math.cos(roll) * math.cos(pitch))

    def attitude_now():
        ms = int(clock.us() // 1000)
        yaw = math.radians(a.yaw_deg) + yaw_rate * (ms * 1000 - a.boot_age_us) / 1e6
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        link.attitude_send(ms, roll, pitch, yaw, *body_rates)
        if a.north_speed_m_s is not None:
            v = a.north_speed_m_s
            north = a.north_m + v * (ms * 1000 - a.boot_age_us) / 1e6
            link.local_position_ned_send(ms, north, a.east_m, a.down_m, v, 0.0, 0.0)

    targets, vects = [], []
    next_flood = time.monotonic()
    garbage = bytes((i * 7919) % 251 for i in range(200))
    seen = {}
    onboard_heartbeats = 0
    answered = 0
    end = time.monotonic() + a.seconds
    stopped = []
    # SIGTERM ends the session early, still printing what was decoded.
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(True))
    next_second = next_attitude = time.monotonic()
    while time.monotonic() < end and not stopped:
        now = time.monotonic()
        if now >= next_second:
            next_second += 1.0
            link.heartbeat_send(mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                mav2.MAV_STATE_ACTIVE)
            link.system_time_send(int(time.time() * 1e6), int(clock.us() // 1000))
        if now >= next_attitude:
            next_attitude += 1.0 / a.attitude_hz
            attitude_now()
        if a.flood_hz > 0 and now >= next_flood:
            next_flood += 0.01
            for _ in range(max(1, int(a.flood_hz / 100))):
                attitude_now()
            line.write(garbage)
        nxt = min(next_second, next_attitude, end)
        if a.flood_hz > 0:
            nxt = min(nxt, next_flood)
        wait = max(0.0, nxt - time.monotonic())
        ready, _, _ = select.select([line], [], [], wait)
        if not ready:
            continue
        try:
            data = line.read()
        except BlockingIOError:
            continue
        for msg in link.parse_buffer(data) or []:
            kind = msg.get_type()
            seen[kind] = seen.get(kind, 0) + 1
            if kind == "HEARTBEAT" and msg.get_srcComponent() == mav2.MAV_COMP_ID_ONBOARD_COMPUTER:
                onboard_heartbeats += 1
            if kind == "TIMESYNC" and msg.tc1 == 0:
                link.timesync_send(int(clock.us() * 1000), msg.ts1)
                answered += 1
            if kind == "LANDING_TARGET":
                targets.append([msg.time_usec, msg.angle_x, msg.angle_y, msg.distance, msg.size_x])
            if kind == "DEBUG_VECT":
                name = msg.name if isinstance(msg.name, str) else msg.name.decode("ascii", "replace")
                vects.append([msg.time_usec, name.rstrip("\x00"), msg.x, msg.y, msg.z])
    print(json.dumps({"decoded": seen, "onboard_heartbeats": onboard_heartbeats,
                      "timesync_answered": answered, "landing_targets": targets,
                      "debug_vects": vects}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
