#!/usr/bin/env python3
"""Writes an ArduPilot dataflash log (.BIN) of a flight for balltrack's `locate --attitude FLIGHT.BIN`
test, byte by byte with `struct` from the published record layout (so the log is not balltrack's
own making), then reads it back with pymavlink's DFReader into the CSV `locate --attitude` takes by
hand.

    locate_bin_peer.py DIR STYLE  ->  DIR/flight.BIN, DIR/attitude.csv; prints one JSON line

STYLE:
  current  ArduPilot 4 layouts: TimeUS, ATT in centi-degrees, POS (the EKF's position, float
           altitude), GPS (3D fixes, a few metres off POS, so taking GPS over POS shows), ORGN
           (the EKF origin) from the second second on, BARO; the final record cut short.
  2015     ArduCopter 3.2 layouts: TimeMS, GPS only (centimetre altitude, the first fix the
           origin), no ORGN.
  reboot   as current, but the boot clock starts over half-way (the autopilot rebooted).

The flight, 8 s: ATT and the positions at 25 Hz on the same stamps; the vehicle rolls, pitches
and turns (yaw through north), and flies a curve from 400 m north, 300 m east and 60 m above the
origin. The CSV: every ATT as DFReader read it (degrees), with the position record of the same
stamp (POS, else GPS) converted about ORGN, else the first fix (WGS-84 in peer_common).
"""

import csv
import json
import math
import os
import struct
import sys

from pymavlink import mavutil
from peer_common import ned

HEAD = b"\xa3\x95"
ORIGIN = (47.3977, 8.5456, 488.0)
BOOT_MS = 183_000

# name: (type, struct layout after the header, format characters, labels)
CURRENT = {
    "ATT": (129, "<QhhhhHHHHB", "QccccCCCCB",
            "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF"),
    "POS": (130, "<Qiifff", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt"),
    "GPS": (131, "<QBBIHBhiiiffffB", "QBBIHBcLLeffffB",
            "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U"),
    "ORGN": (132, "<QBiii", "QBLLe", "TimeUS,Type,Lat,Lng,Alt"),
    "BARO": (133, "<Qfff", "Qfff", "TimeUS,Alt,Press,Temp"),
}
OLD = {
    "ATT": (129, "<IhhhhHHHH", "IccccCCCC", "TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw"),
    "GPS": (131, "<BIHBhiiiiIiiI", "BIHBcLLeeEeiI",
            "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T"),
}


def record(kind, layout, *values):
    return HEAD + bytes([kind]) + struct.pack(layout, *values)


def fmt_record(kind, layout, chars, labels, name):
    length = 3 + struct.calcsize(layout)
    return record(128, "<BB4s16s64s", kind, length, name.encode(), chars.encode(), labels.encode())


def flight(k):
    """(boot ms, roll, pitch, yaw in centi-degrees, lat, lng in 1e-7 degrees, alt in m)."""
    t = k / 25.0
    roll, pitch = 20.0 * math.sin(t), -6.0 + 3.0 * math.cos(2 * t)
    yaw = (330.0 + 10.0 * t) % 360.0  # through north
    north, east = 400 + 30 * math.sin(0.3 * t), 300 + 8 * t
    lat = ORIGIN[0] + north / 111_180.0
    lng = ORIGIN[1] + east / (111_320.0 * math.cos(math.radians(ORIGIN[0])))
    # Whole eighths of a metre: exact as a float32 and in millimetres, as balltrack holds altitude.
    alt = ORIGIN[2] + 60 + round(8 * t) / 8
    return (BOOT_MS + k * 40, round(roll * 100), round(pitch * 100), round(yaw * 100) % 36000,
            round(lat * 1e7), round(lng * 1e7), alt)


def write_log(path, style):
    layouts = OLD if style == "2015" else CURRENT
    out = bytearray(fmt_record(128, "<BB4s16s64s", "BBnNZ", "Type,Length,Name,Format,Labels", "FMT"))
    for name, (kind, layout, chars, labels) in layouts.items():
        out += fmt_record(kind, layout, chars, labels, name)
    for k in range(8 * 25):
        ms, roll, pitch, yaw, lat, lng, alt = flight(k)
        if style == "reboot" and k >= 100:
            ms -= 150_000
        if style == "2015":
            out += record(129, OLD["ATT"][1], ms, 0, roll, 0, pitch, 0, yaw, 0, 0)
            out += record(131, OLD["GPS"][1], 3, ms, 1800, 12, 80, lat, lng, 6000,
                          round(alt * 100), 500, 9000, 0, 0)
            continue
        us = ms * 1000
        out += record(129, CURRENT["ATT"][1], us, 0, roll, 0, pitch, 0, yaw, 0, 0, 0)
        out += record(130, CURRENT["POS"][1], us, lat, lng, alt, 60.0, 60.0)
        out += record(131, CURRENT["GPS"][1], us, 0, 3, 0, 1800, 12, 80, lat + 40, lng,
                      round(alt * 100) + 300, 5.0, 90.0, 0.0, 0.0, 1)
        if k % 5 == 0:
            out += record(133, CURRENT["BARO"][1], us, 60.0, 95000.0, 20.0)
        if k == 25:
            out += record(132, CURRENT["ORGN"][1], us, 0, round(ORIGIN[0] * 1e7),
                          round(ORIGIN[1] * 1e7), round(ORIGIN[2] * 100))
    if style == "current":
        out += record(129, CURRENT["ATT"][1], 999_999_999, 0, 0, 0, 0, 0, 0, 0, 0, 0)[:12]
    with open(path, "wb") as f:
        f.write(out)


def read_back(path, out_csv):
    log = mavutil.mavlink_connection(path)
    origin, attitude, fixes = None, [], {}
    while True:
        m = log.recv_match(type=["ATT", "POS", "GPS", "ORGN"])
        if m is None:
            break
        kind = m.get_type()
        stamp = getattr(m, "TimeUS", None)
        stamp = stamp if stamp is not None else m.TimeMS * 1000
        if kind == "ORGN" and m.Type == 0:
            origin = (m.Lat, m.Lng, m.Alt)
        elif kind == "ATT":
            attitude.append((stamp, m.Roll, m.Pitch, m.Yaw))
        elif kind == "POS" or (kind == "GPS" and "POS" not in log.name_to_id):
            fixes[stamp] = (m.Lat, m.Lng, m.Alt)
    if origin is None:
        origin = fixes[min(fixes)]
    with open(out_csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_us", "roll_deg", "pitch_deg", "yaw_deg", "north_m", "east_m", "down_m"])
        for us, r, p, y in attitude:
            n, e, d = ned(*fixes[us], origin)
            w.writerow([us, repr(r), repr(p), repr(y), repr(n), repr(e), repr(d)])
    return len(attitude), origin


def main():
    out, style = sys.argv[1], sys.argv[2]
    path, out_csv = os.path.join(out, "flight.BIN"), os.path.join(out, "attitude.csv")
    write_log(path, style)
    n = origin = None
    if style != "reboot":
        n, origin = read_back(path, out_csv)
    print(json.dumps({"bin": path, "csv": out_csv, "attitude": n, "origin": origin,
                      "first_ms": BOOT_MS}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
