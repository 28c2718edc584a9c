#!/usr/bin/env python3
"""Writes a ground station's telemetry log of a MAVLink 1 ArduCopter flight, for balltrack's
`locate --attitude FLIGHT.tlog` test, on pymavlink (PyPI) so the log is not balltrack's own making;
then reads it back with pymavlink's log reader into the CSV that `locate --attitude` takes by hand.

    locate_tlog_peer.py DIR    ->  DIR/flight.tlog, DIR/attitude.csv; prints one JSON line

The log, 8 s of it: HEARTBEAT every second from the vehicle (system 1) and from the station
(system 255); ATTITUDE and GLOBAL_POSITION_INT at 25 Hz on the same boot stamps (the vehicle rolls,
pitches and turns, and flies a curve from 400 m north, 300 m east and 60 m above home); AHRS (an
ArduPilot message outside the common dialect) at 5 Hz; HOME_POSITION from the second second on.
Each record: the receive time (8 bytes, big-endian, µs since 1970), then the frame.

The CSV: every ATTITUDE as pymavlink read it, in degrees, with the GLOBAL_POSITION_INT of the
same stamp converted about the log's HOME_POSITION (WGS-84 through earth-centred coordinates,
written here).
"""

import csv
import json
import math
import os
import struct
import sys

os.environ["MAVLINK10"] = "1"
os.environ.pop("MAVLINK20", None)
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v10 import ardupilotmega as mav1  # noqa: E402
from peer_common import ned  # noqa: E402

HOME = (47.3977, 8.5456, 488.0)
BOOT_MS = 183_000
UNIX_US = 1_431_000_000_000_000


class Sink:
    """What pymavlink's MAVLink object writes to; the records are built by hand."""

    def write(self, _data):
        pass


def write_log(path):
    vehicle = mav1.MAVLink(Sink(), srcSystem=1, srcComponent=1)
    station = mav1.MAVLink(Sink(), srcSystem=255, srcComponent=190)
    home_e7 = (round(HOME[0] * 1e7), round(HOME[1] * 1e7), round(HOME[2] * 1e3))
    with open(path, "wb") as f:
        def put(link, msg, ms):
            f.write(struct.pack(">Q", UNIX_US + ms * 1000 + 3500) + msg.pack(link))

        for k in range(8 * 25):
            ms = BOOT_MS + k * 40
            t = k / 25.0
            if k % 25 == 0:
                put(vehicle, mav1.MAVLink_heartbeat_message(
                    mav1.MAV_TYPE_QUADROTOR, mav1.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3), ms)
                put(station, mav1.MAVLink_heartbeat_message(
                    mav1.MAV_TYPE_GCS, mav1.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3), ms)
                if k >= 25:
                    put(vehicle, mav1.MAVLink_home_position_message(
                        home_e7[0], home_e7[1], home_e7[2], 0, 0, 0, [1, 0, 0, 0], 0, 0, 0), ms)
            roll, pitch = 0.2 * math.sin(t), -0.1 + 0.05 * math.cos(2 * t)
            yaw = math.atan2(math.sin(2.5 + 0.8 * t), math.cos(2.5 + 0.8 * t))  # crosses +-pi
            put(vehicle, mav1.MAVLink_attitude_message(ms, roll, pitch, yaw, 0, 0, 0), ms)
            north, east = 400 + 30 * math.sin(0.3 * t), 300 + 8 * t
            lat = HOME[0] + north / 111_180.0
            lon = HOME[1] + east / (111_320.0 * math.cos(math.radians(HOME[0])))
            g = (round(lat * 1e7), round(lon * 1e7), round((HOME[2] + 60 + t) * 1e3))
            put(vehicle, mav1.MAVLink_global_position_int_message(
                ms, g[0], g[1], g[2], 60_000, 0, 0, 0, 0), ms)
            if k % 5 == 2:
                put(vehicle, mav1.MAVLink_ahrs_message(0.01, 0, 0, 0, 0, 0.02, 0.03), ms)


def read_back(tlog, out_csv):
    log = mavutil.mavlink_connection(tlog, dialect="ardupilotmega")
    home, attitude, globals_at = None, [], {}
    while True:
        m = log.recv_match(blocking=False)
        if m is None:
            break
        if m.get_srcSystem() != 1:
            continue
        kind = m.get_type()
        if kind == "HOME_POSITION" and home is None:
            home = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)
        elif kind == "ATTITUDE":
            attitude.append((m.time_boot_ms, m.roll, m.pitch, m.yaw))
        elif kind == "GLOBAL_POSITION_INT":
            globals_at[m.time_boot_ms] = (m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)
    with open(out_csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_us", "roll_deg", "pitch_deg", "yaw_deg", "north_m", "east_m", "down_m"])
        for ms, r, p, y in attitude:
            n, e, d = ned(*globals_at[ms], home)
            w.writerow([ms * 1000, *(repr(math.degrees(a)) for a in (r, p, y)),
                        repr(n), repr(e), repr(d)])
    return len(attitude), home


def main():
    out = sys.argv[1]
    tlog, out_csv = os.path.join(out, "flight.tlog"), os.path.join(out, "attitude.csv")
    write_log(tlog)
    n, home = read_back(tlog, out_csv)
    print(json.dumps({"tlog": tlog, "csv": out_csv, "attitude": n, "home": home,
                      "first_ms": BOOT_MS, "last_ms": BOOT_MS + (8 * 25 - 1) * 40}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
