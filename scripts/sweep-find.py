#!/usr/bin/env python3
"""How soon a tracked MJPEG run first reports the ball when ACQUIRE searches in bands, per still.

    python3 scripts/sweep-find.py --bin LABEL=PATH [--bin LABEL=PATH ...] [--frames 24] [--size WxH]
                                  [--data ../shared/data] [--track-args "ARGS"]

Each labelled still becomes an MJPEG recording of the same picture repeated `--frames` times
(`convert --format mjpeg`, optionally `--size`, the truth scaled alike; a still whose aspect ratio
the size would change is left out), tracked with `balltrack track` as a camera's frames would be: with
the board's budget in force (`--track-args "--acquire-budget 30"`, the value of
firmware/balltrack.toml), ACQUIRE sweeps the frame in bands over consecutive frames, so a ball only
the fine pass sees (a small one) is reported some frames in. Prints, per binary, the first
frame that reports the ball (within max(3 px, r/2) of the truth, as `balltrack eval` scores), how
many frames do, and how many report a ball elsewhere (or at all, in a still without one).
"""
import argparse, csv, io, json, math, os, subprocess, tempfile


def jpeg_size(path):
    """Width and height from a JPEG's first SOFn segment."""
    d = open(path, "rb").read()
    i = 2
    while i + 9 < len(d):
        marker, length = d[i + 1], int.from_bytes(d[i + 2:i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            return int.from_bytes(d[i + 7:i + 9], "big"), int.from_bytes(d[i + 5:i + 7], "big")
        i += 2 + length
    raise ValueError(f"{path}: no SOF segment")


def track(binary, rec, extra=()):
    out = subprocess.run([binary, "track", "--input", rec, *extra], check=True, capture_output=True, text=True)
    return list(csv.DictReader(io.StringIO(out.stdout)))


def score(rows, t, k):
    found, false = [], 0
    for i, r in enumerate(rows):
        if not r.get("x"):
            continue
        x, y = float(r["x"]), float(r["y"])
        near = t["present"] and math.hypot(x - t["x"] * k, y - t["y"] * k) <= max(3, t["r"] * k / 2)
        if near:
            found.append(i)
        else:
            false += 1
    return found, false


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", action="append", required=True)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(__file__), "../../shared/data"))
    ap.add_argument("--track-args", default="", help='more options for every track run, e.g. "--min-radius 3.5"')
    a = ap.parse_args()
    bins = dict(b.split("=", 1) for b in a.bin)
    first = next(iter(bins.values()))
    stills = os.path.join(a.data, "stills")
    truth = json.load(open(os.path.join(stills, "truth.json")))
    work = tempfile.mkdtemp()
    for t in truth:
        name = t["file"].rsplit(".", 1)[0]
        src, rec = f"{work}/{name}", f"{work}/{name}.rec"
        os.makedirs(src)
        for i in range(a.frames):
            os.symlink(os.path.abspath(os.path.join(stills, t["file"])), f"{src}/{i:03}.jpg")
        cmd = [first, "convert", "--input", src, "--out", rec, "--format", "mjpeg"]
        k = 1.0
        if a.size:
            w, h = map(int, a.size.split("x"))
            sw, sh = jpeg_size(os.path.join(stills, t["file"]))
            if abs(sw / sh - w / h) > 0.01:
                continue
            k = w / sw
            cmd += ["--size", a.size]
        subprocess.run(cmd, check=True, capture_output=True)
        cells = [f"{name:16} r {(t.get('r') or 0) * k:6.1f}"]
        for label, b in bins.items():
            rows = track(b, rec, a.track_args.split())
            found, false = score(rows, t, k)
            at = found[0] if found else "-"
            cells.append(f"{label}: first {at:>2}, found {len(found):2}/{len(rows)}, false {false:2}")
        print("  ".join(cells), flush=True)


if __name__ == "__main__":
    main()
