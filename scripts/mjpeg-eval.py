#!/usr/bin/env python3
"""Scores balltrack binaries on MJPEG versions of the shared data, so that a board build's MJPEG
decoding (DCT-scaled ACQUIRE, window TRACK) is measured against ground truth, side by side.

    python3 scripts/mjpeg-eval.py --bin LABEL=PATH [--bin LABEL=PATH ...] [--data ../shared/data]

* stills: each still becomes a one-frame MJPEG recording at its own size (`convert --format mjpeg`,
  quality 90; the same recording for every binary), searched with `--stills`;
* the recording, tracked and with `--stills`, at 720x480 (as shot) and upscaled by 1.5 and 2.25
  (1080x720 and 1620x1080: the ball stays round), its truth scaled alike.

A frame counts as found when the reported centre is within max(3 px, r/2) of the truth (as
`balltrack eval` scores), false when a ball is reported where there is none or away from it. It
prints detection and false rates, the median centre error, and the median p_ball of true finds.
The first binary converts the data (any build converts the same way).
"""
import argparse, csv, io, json, math, os, statistics, subprocess, sys, tempfile


def run(cmd):
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def convert(binary, src, out, size=None):
    cmd = [binary, "convert", "--input", src, "--out", out, "--format", "mjpeg"]
    if size:
        cmd += ["--size", size]
    run(cmd)


def track(binary, rec, stills):
    out = run([binary, "track", "--input", rec] + (["--stills"] if stills else []))
    return list(csv.DictReader(io.StringIO(out)))


def judge(row, t, scale):
    """(found, false, error, p_ball) of one frame against its truth entry."""
    det = row is not None and row["detected"] == "1"
    if not t["present"]:
        return (False, det, None, None)
    if not det:
        return (False, False, None, None)
    x, y, r = (float(row[k]) for k in ("x", "y", "r"))
    tx, ty, tr = t["x"] * scale, t["y"] * scale, t["r"] * scale
    err = math.hypot(x - tx, y - ty)
    ok = err <= max(3.0, tr / 2)
    return (ok, not ok, err / scale if ok else None, float(row["p_ball"]) if ok else None)


def summary(results):
    present = [r for r, t in results if t["present"]]
    found = sum(r[0] for r in present)
    false = sum(r[1] for r, _ in results)
    errs = [r[2] for r, _ in results if r[2] is not None]
    ps = [r[3] for r, _ in results if r[3] is not None]
    med = lambda v: f"{statistics.median(v):.3f}" if v else "-"
    return (f"{len(results):3} frames  detection {100 * found / max(1, len(present)):5.1f} %  "
            f"false {100 * false / max(1, len(results)):4.1f} %  centre err p50 {med(errs)} px "
            f"(truth px)  p_ball of true finds: median {med(ps)} min {min(ps) if ps else '-'}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", action="append", required=True, help="LABEL=PATH")
    ap.add_argument("--data", default=os.path.join(os.path.dirname(__file__), "../../shared/data"))
    a = ap.parse_args()
    bins = [b.split("=", 1) for b in a.bin]
    work = tempfile.mkdtemp(prefix="mjpeg-eval-")
    stills_dir = os.path.join(a.data, "stills")
    truth = json.load(open(os.path.join(stills_dir, "truth.json")))
    recs = []
    for i, t in enumerate(truth):
        d = os.path.join(work, f"still{i}")
        convert(bins[0][1], os.path.join(stills_dir, t["file"]), d)
        recs.append((d, t))
    for label, b in bins:
        res = [(judge(track(b, d, True)[0], t, 1.0), t) for d, t in recs]
        print(f"stills, MJPEG at their own size, --stills   {label:8} {summary(res)}")
        for (r, t) in res:
            if t["present"] and not r[0] or r[1]:
                print(f"    {label}: {t['file']} {'missed' if t['present'] and not r[0] else 'false'}")
    rdir = os.path.join(a.data, "recordings", "sunny_720x480")
    rtruth = json.load(open(os.path.join(rdir, "truth.json")))
    for scale, size in [(1.0, None), (1.5, "1080x720"), (2.25, "1620x1080")]:
        d = os.path.join(work, f"rec{scale}")
        convert(bins[0][1], rdir, d, size)
        for stills in (False, True):
            for label, b in bins:
                rows = track(b, d, stills)
                res = [(judge(rows[t["frame"]] if t["frame"] < len(rows) else None, t, scale), t)
                       for t in rtruth]
                mode = "--stills" if stills else "tracked "
                print(f"recording x{scale:<4} {size or '720x480':9} {mode}      {label:8} {summary(res)}")


if __name__ == "__main__":
    main()
