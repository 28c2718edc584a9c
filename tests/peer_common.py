"""What the test peers written on pymavlink share: the kernel's monotonic clock, WGS-84 geodesy
for positions, and the two lines an autopilot is reached by (a pseudo-terminal, UDP on localhost).
Imported by tests/mavlink_peer.py, tests/mavlink1_peer.py, tests/locate_tlog_peer.py and
tests/locate_bin_peer.py, which are run as scripts from tests/ (so this module is on their path)."""

import math
import os
import socket
import time
import tty


def kernel_us():
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC) // 1000


def ecef(lat_deg, lon_deg, h):
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    n = a / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    return ((n + h) * math.cos(lat) * math.cos(lon), (n + h) * math.cos(lat) * math.sin(lon),
            (n * (1 - e2) + h) * math.sin(lat))


def ned(lat, lon, h, home):
    """(lat, lon, h) in the north-east-down frame at home, m."""
    p, o = ecef(lat, lon, h), ecef(*home)
    dx, dy, dz = (p[i] - o[i] for i in range(3))
    la, lo = math.radians(home[0]), math.radians(home[1])
    n = -math.sin(la) * math.cos(lo) * dx - math.sin(la) * math.sin(lo) * dy + math.cos(la) * dz
    e = -math.sin(lo) * dx + math.cos(lo) * dy
    u = math.cos(la) * math.cos(lo) * dx + math.cos(la) * math.sin(lo) * dy + math.sin(la) * dz
    return n, e, -u


def geodetic(n, e, d, home):
    """The inverse of ned() by Newton steps on a local scale: good to well under a millimetre."""
    lat, lon, h = home[0], home[1], home[2] - d
    for _ in range(6):
        gn, ge, gd = ned(lat, lon, h, home)
        r = 6378137.0
        lat += math.degrees((n - gn) / r)
        lon += math.degrees((e - ge) / (r * math.cos(math.radians(lat))))
        h -= d - gd
    return lat, lon, h


class PtyLine:
    """The autopilot's end of a pseudo-terminal; balltrack opens the other end by its path."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)
        # Nobody may be reading yet: what does not fit is dropped, as a serial line would lose it.
        os.set_blocking(self.master, False)

    def fileno(self):
        return self.master

    def write(self, data):
        try:
            os.write(self.master, data)
        except BlockingIOError:
            pass

    def read(self):
        return os.read(self.master, 4096)


class UdpLine:
    """UDP on localhost: answers whoever wrote last."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.peer = None

    def fileno(self):
        return self.sock.fileno()

    def write(self, data):
        if self.peer is not None:
            self.sock.sendto(data, self.peer)

    def read(self):
        data, self.peer = self.sock.recvfrom(4096)
        return data
