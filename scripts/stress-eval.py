#!/usr/bin/env python3
"""Accuracy under conditions the shared frames do not show: every frame of a truth-labelled set is
re-made darker (twice), brighter, colder, warmer (three ways: two tints and tungsten-like light), dim and
warm at once, hazy (twice), smaller (as from altitude), motion-blurred, recompressed and
noisy, with its truth moved to match, and once with the ball painted out (a false-alarm check: every
frame is then ball-absent); each variant is scored with `balltrack eval`.

    scripts/stress-eval.py [--input DIR] [--bin BALLTRACK ...] [--keep DIR]

Every frame is scored as a still (`eval --stills`).

Several --bin binaries are scored on the same variants side by side (e.g. before and after a change).
Needs python3 with numpy and opencv-python-headless.
"""
import argparse, json, os, subprocess, sys, tempfile
import cv2
import numpy as np

def variants():
    def gain(g):
        return lambda im: (np.clip(im.astype(np.float32) * g, 0, 255).astype(np.uint8), 1.0)
    def tint(b, r):
        return lambda im: (np.clip(im.astype(np.float32) * np.array([b, 1.0, r], np.float32), 0, 255).astype(np.uint8), 1.0)
    def gains(bgr):
        return lambda im: (np.clip(im.astype(np.float32) * np.array(bgr, np.float32), 0, 255).astype(np.uint8), 1.0)
    def veil(f):
        # Haze: a light grey veil over a fraction f of every pixel.
        return lambda im: (np.clip(im.astype(np.float32) * (1 - f) + f * np.array([225, 215, 205], np.float32), 0, 255).astype(np.uint8), 1.0)
    def scale(s):
        return lambda im: (cv2.resize(im, None, fx=s, fy=s, interpolation=cv2.INTER_AREA), s)
    def motion(n):
        k = np.zeros((n, n), np.float32); k[n // 2, :] = 1.0 / n
        return lambda im: (cv2.filter2D(im, -1, k), 1.0)
    def jpeg(q):
        return lambda im: (cv2.imdecode(cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, q])[1], 1), 1.0)
    def noise(sd):
        rng = np.random.default_rng(7)
        return lambda im: (np.clip(im + rng.normal(0, sd, im.shape), 0, 255).astype(np.uint8), 1.0)
    return {
        "original": lambda im: (im, 1.0),
        "dark x0.55": gain(0.55),
        "bright x1.3": gain(1.3),
        "cool": tint(1.12, 0.88),
        "warm": tint(0.88, 1.12),
        "tungsten": gains([0.78, 0.95, 1.08]),
        "mild warm": gains([0.92, 1.0, 1.06]),
        "dark x0.7": gain(0.7),
        "dim warm": gains([0.7, 0.78, 0.85]),
        "haze": veil(0.25),
        "haze strong": veil(0.4),
        "half size": scale(0.5),
        "motion blur 9px": motion(9),
        "jpeg q30": jpeg(30),
        "noise sd 8": noise(8),
        "ball removed": lambda im: (im, 1.0),
    }

def remove_ball(im, t):
    """The frame with the ball painted out (OpenCV inpainting over 1.5 r), and its truth: absent."""
    if not t.get("present"):
        return im, t
    mask = np.zeros(im.shape[:2], np.uint8)
    cv2.circle(mask, (int(round(t["x"])), int(round(t["y"]))), int(np.ceil(1.5 * t["r"] + 3)), 255, -1)
    return cv2.inpaint(im, mask, 5, cv2.INPAINT_TELEA), dict(t, present=False, x=None, y=None, r=None)

def main():
    ap = argparse.ArgumentParser()
    here = os.path.dirname(os.path.abspath(__file__))
    ap.add_argument("--input", default=os.path.join(here, "../../shared/data/stills"))
    ap.add_argument("--bin", action="append")
    ap.add_argument("--keep")
    a = ap.parse_args()
    bins = a.bin or [os.path.join(here, "../target/release/balltrack")]
    truth = json.load(open(os.path.join(a.input, "truth.json")))
    work = a.keep or tempfile.mkdtemp()
    rows = []
    for name, f in variants().items():
        d = os.path.join(work, name.replace(" ", "_"))
        os.makedirs(d, exist_ok=True)
        t_out = []
        for t in truth:
            im = cv2.imread(os.path.join(a.input, t["file"]))
            if im is None:
                continue
            if name.startswith("ball removed"):
                im, t = remove_ball(im, t)
            out, s = f(im)
            cv2.imwrite(os.path.join(d, os.path.splitext(t["file"])[0] + ".png"), out)
            t2 = dict(t, file=os.path.splitext(t["file"])[0] + ".png")
            if t.get("present"):
                # Pixel centres: OpenCV's resize maps x to (x + 0.5) * s - 0.5.
                t2["x"] = (t["x"] + 0.5) * s - 0.5
                t2["y"] = (t["y"] + 0.5) * s - 0.5
                t2["r"] = t["r"] * s
            t_out.append(t2)
        json.dump(t_out, open(os.path.join(d, "truth.json"), "w"))
        row = [name]
        for b in bins:
            r = subprocess.run([b, "eval", "--input", d, "--truth", os.path.join(d, "truth.json"), "--stills", "--json"],
                               capture_output=True, text=True, check=True)
            v = json.loads(r.stdout.strip().splitlines()[-1])
            row.append((v["detection_rate"], v["false_rate"], v.get("err_p50")))
        rows.append(row)
    print("%-16s" % "variant" + "".join("  %-38s" % b[-38:] for b in bins))
    tot = [[[], []] for _ in bins]
    for row in rows:
        cells = []
        for i, (det, fal, p50) in enumerate(row[1:]):
            if det is not None:
                tot[i][0].append(det)
            tot[i][1].append(fal)
            cells.append("  det %6s false %5.1f%% p50 %-5s" % (
                "%.1f%%" % (100 * det) if det is not None else "-", 100 * fal,
                "%.2f" % p50 if p50 is not None else "-"))
        print("%-16s" % row[0] + "".join(cells))
    mean = lambda v: 100 * sum(v) / max(len(v), 1)
    print("%-16s" % "mean" + "".join("  det %5.1f%% false %5.1f%%           " % (mean(d), mean(f)) for d, f in tot))

if __name__ == "__main__":
    sys.exit(main())
