#!/usr/bin/env python3
"""A stand-in for an ArduPilot of MAVLink 1 days, for balltrack's MAVLink 1 end-to-end test, written
on pymavlink's MAVLink 1 dialect (PyPI) so the other side of the link is independent of balltrack.

It speaks MAVLink 1 only on a pseudo-terminal (--pty) or UDP localhost (--udp) and never answers
TIMESYNC: a HEARTBEAT, a SYSTEM_TIME and a HOME_POSITION every second, and at --hz an ATTITUDE and a
GLOBAL_POSITION_INT, each stamped with its boot clock when built and sent after a random delay of up
to --jitter-ms (seeded: the known jitter). It prints first, as one JSON line:

    {"path": "/dev/pts/N"} or {"udp_port": N}, plus "k0_us", "boot_age_us", "drift_ppm", "home"

Its boot clock reads, at CLOCK_MONOTONIC time k (us): boot_age_us + (k - k0_us) * (1 + drift_ppm/1e6).
The vehicle holds --roll/--pitch/--yaw-deg and flies north at 5 m/s from a point 400 m north,
300 m east and 60 m above home (at 47.3977 N, 8.5456 E, 488 m). The ball-carrying aircraft of the
formation, system --target-system-id, as a telemetry mesh forwards it onto the link, flies with it
TARGET_OFFSET north, east, down of it: its HEARTBEAT every second, its GLOBAL_POSITION_INT with the
vehicle's, built at the same boot time. After --seconds it prints a second
line: what it decoded from balltrack (by pymavlink's MAVLink 1 parser), the ATTITUDE it sent (as
float32, exactly), and every GLOBAL_POSITION_INT sent as [time_boot_ms, lat, lon, alt, n, e, d] with
n, e, d its own conversion (WGS-84 through earth-centred coordinates, written here) about home.
"""

import argparse
import heapq
import json
import math
import os
import random
import select
import signal
import socket
import struct
import sys
import time
import tty

os.environ["MAVLINK10"] = "1"
os.environ.pop("MAVLINK20", None)
from pymavlink.dialects.v10 import common as mav1  # noqa: E402
from peer_common import PtyLine, UdpLine, geodetic, kernel_us, ned  # noqa: E402

HOME = (47.3977, 8.5456, 488.0)
START_NED = (400.0, 300.0, -60.0)
SPEED_N = 5.0
TARGET_OFFSET = (20.0, -10.0, -5.0)


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    side = ap.add_mutually_exclusive_group(required=True)
    side.add_argument("--pty", action="store_true")
    side.add_argument("--udp", action="store_true")
    ap.add_argument("--system-id", type=int, default=1)
    ap.add_argument("--target-system-id", type=int, default=2)
    ap.add_argument("--boot-age-us", type=int, default=123_456_789)
    ap.add_argument("--drift-ppm", type=float, default=0.0)
    ap.add_argument("--hz", type=float, default=25.0)
    ap.add_argument("--jitter-ms", type=float, default=8.0)
    ap.add_argument("--roll-deg", type=float, default=0.0)
    ap.add_argument("--pitch-deg", type=float, default=0.0)
    ap.add_argument("--yaw-deg", type=float, default=0.0)
    ap.add_argument("--seconds", type=float, default=6.0)
    a = ap.parse_args()

    line = PtyLine() if a.pty else UdpLine()
    k0 = kernel_us()
    rate = 1.0 + a.drift_ppm * 1e-6

    def boot_us():
        return a.boot_age_us + (kernel_us() - k0) * rate

    link = mav1.MAVLink(line, srcSystem=a.system_id, srcComponent=1)
    link.robust_parsing = True
    target = mav1.MAVLink(line, srcSystem=a.target_system_id, srcComponent=1)
    where = {"path": line.path} if a.pty else {"udp_port": line.port}
    where.update(k0_us=k0, boot_age_us=a.boot_age_us, drift_ppm=a.drift_ppm, home=HOME)
    print(json.dumps(where), flush=True)

    rng = random.Random(35)
    roll, pitch, yaw = (math.radians(x) for x in (a.roll_deg, a.pitch_deg, a.yaw_deg))
    attitude = [f32(roll), f32(pitch), f32(yaw)]
    home_e7 = (round(HOME[0] * 1e7), round(HOME[1] * 1e7), round(HOME[2] * 1e3))
    home = (home_e7[0] * 1e-7, home_e7[1] * 1e-7, home_e7[2] * 1e-3)
    queue, seq = [], 0  # (send time, n, encoded frame)
    globals_sent = []

    def later(msg, sender=link):
        nonlocal seq
        seq += 1
        frame = msg.pack(sender)
        heapq.heappush(queue, (time.monotonic() + rng.uniform(0, a.jitter_ms) / 1000, seq, frame))

    def stamped():
        ms = int(boot_us() // 1000)
        later(mav1.MAVLink_attitude_message(ms, roll, pitch, yaw, 0.0, 0.0, 0.0))
        t = (ms * 1000 - a.boot_age_us) / 1e6
        n = START_NED[0] + SPEED_N * t
        lat, lon, h = geodetic(n, START_NED[1], START_NED[2], home)
        g = (round(lat * 1e7), round(lon * 1e7), round(h * 1e3))
        truth = ned(g[0] * 1e-7, g[1] * 1e-7, g[2] * 1e-3, home)
        later(mav1.MAVLink_global_position_int_message(ms, g[0], g[1], g[2], 60_000,
                                                       int(SPEED_N * 100), 0, 0, 0))
        globals_sent.append([ms, g[0], g[1], g[2], *truth])
        tn, te, td = (n + TARGET_OFFSET[0], START_NED[1] + TARGET_OFFSET[1],
                      START_NED[2] + TARGET_OFFSET[2])
        lat, lon, h = geodetic(tn, te, td, home)
        later(mav1.MAVLink_global_position_int_message(
            ms, round(lat * 1e7), round(lon * 1e7), round(h * 1e3), 60_000,
            int(SPEED_N * 100), 0, 0, 0), target)

    seen, versions = {}, {}
    onboard_heartbeats = 0
    stopped = []
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(True))
    end = time.monotonic() + a.seconds
    next_second = next_stamp = time.monotonic()
    while time.monotonic() < end and not stopped:
        now = time.monotonic()
        if now >= next_second:
            next_second += 1.0
            for sender in (link, target):
                line.write(sender.heartbeat_encode(mav1.MAV_TYPE_QUADROTOR,
                                                   mav1.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                                   mav1.MAV_STATE_ACTIVE).pack(sender))
            later(mav1.MAVLink_system_time_message(int(time.time() * 1e6), int(boot_us() // 1000)))
            line.write(mav1.MAVLink_home_position_message(
                home_e7[0], home_e7[1], home_e7[2], 0, 0, 0, [1, 0, 0, 0], 0, 0, 0).pack(link))
        if now >= next_stamp:
            next_stamp += 1.0 / a.hz
            stamped()
        while queue and queue[0][0] <= time.monotonic():
            line.write(heapq.heappop(queue)[2])
        nxt = min(next_second, next_stamp, end, queue[0][0] if queue else end)
        ready, _, _ = select.select([line], [], [], max(0.0, nxt - time.monotonic()))
        if not ready:
            continue
        try:
            data = line.read()
        except BlockingIOError:
            continue
        if data:
            versions[hex(data[0])] = versions.get(hex(data[0]), 0) + 1
        for msg in link.parse_buffer(data) or []:
            kind = msg.get_type()
            seen[kind] = seen.get(kind, 0) + 1
            if kind == "HEARTBEAT" and msg.get_srcComponent() == mav1.MAV_COMP_ID_ONBOARD_COMPUTER:
                onboard_heartbeats += 1
    print(json.dumps({"decoded": seen, "first_bytes": versions,
                      "onboard_heartbeats": onboard_heartbeats, "attitude": attitude,
                      "globals": globals_sent, "target_offset": TARGET_OFFSET}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
