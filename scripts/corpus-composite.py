#!/usr/bin/env python3
"""Pastes the real pink ball into real ball-free frames, for training and scoring the detector.

The ball is cut from the shared 2015 frames with their truth circles (its own pixels and shading,
a soft edge one source pixel wide), scaled to a flight size (radius 2.5-40 px at 640x480, log-uniform)
and pasted into each frame of a corpus split written by `scripts/corpus.py frames`. Each composite
then goes through what a C920 in flight does to it, drawn at random: motion blur of the ball,
defocus, a light cast or exposure change of the whole frame, sensor noise, partial occlusion by a
piece of the background, the frame border cutting the ball, YUYV's halved chroma and JPEG
compression. The frame without the ball goes through the same camera, so the two differ only by
the ball.

  corpus-composite.py stills --frames DIR --balls SHARED_DATA --out DIR [--seed N] [--each K]
      DIR/with/    the composites, truth.json with the pasted ball
      DIR/without/ the same frames through the same camera, no ball (truth present: false)
  corpus-composite.py flight --frames SEQDIR --balls SHARED_DATA --out DIR [--seed N]
      a virtual flight over consecutive frames (a video's, or pans across a photo): the ball drifts,
      changes size, leaves the frame and comes back; truth.json for every frame.

Everything is deterministic for a seed; the group of each frame (its `note`, "corpus SOURCE") is
kept, so that cross-validation and splits stay by source.
"""

import argparse
import json
import math
import os
import random
import sys

import cv2
import numpy as np

R_MIN, R_MAX = 2.5, 40.0
# Sources smaller than this are too coarse to shrink a ball from.
SOURCE_MIN_R = 14.0


def load_truth(d):
    with open(os.path.join(d, "truth.json")) as f:
        return json.load(f)


def ball_sources(shared):
    """Every labelled ball of the shared data large enough to cut: (rgb crop, cx, cy, r)."""
    out = []
    for sub in ("stills", "recordings/sunny_720x480"):
        d = os.path.join(shared, sub)
        for e in load_truth(d):
            if not e.get("present") or e["r"] < SOURCE_MIN_R:
                continue
            img = cv2.imread(os.path.join(d, e["file"]), cv2.IMREAD_COLOR)
            if img is None:
                sys.exit(f"cannot read {d}/{e['file']}")
            x, y, r = e["x"], e["y"], e["r"]
            h = int(math.ceil(1.2 * r)) + 2
            x0, y0 = max(0, int(x) - h), max(0, int(y) - h)
            x1, y1 = min(img.shape[1], int(x) + h + 1), min(img.shape[0], int(y) + h + 1)
            out.append((img[y0:y1, x0:x1].copy(), x - x0, y - y0, r, f"{sub}/{e['file']}"))
    if not out:
        sys.exit(f"no ball of radius >= {SOURCE_MIN_R} in {shared}")
    return out


def cut_ball(src, r_target, rng):
    """The ball scaled to radius r_target: (BGR float patch, alpha, centre x, centre y)."""
    crop, cx, cy, r, _ = src[rng.randrange(len(src))]
    s = r_target / r
    w = max(1, int(round(crop.shape[1] * s)))
    h = max(1, int(round(crop.shape[0] * s)))
    patch = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)
    # Pixel centres: OpenCV's resize maps centre (i + 0.5) / s - 0.5.
    ncx, ncy = (cx + 0.5) * s - 0.5, (cy + 0.5) * s - 0.5
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    d = np.hypot(xx - ncx, yy - ncy)
    feather = max(0.5, s)  # one source pixel, at least half a target pixel
    alpha = np.clip((r_target - d) / feather + 0.5, 0.0, 1.0)
    return patch.astype(np.float32), alpha, ncx, ncy


def motion_kernel(length, angle):
    n = max(1, int(round(length)))
    k = np.zeros((n + 2, n + 2), np.float32)
    c = (n + 1) / 2.0
    for t in np.linspace(-n / 2.0, n / 2.0, 4 * n + 1):
        x, y = c + t * math.cos(angle), c + t * math.sin(angle)
        k[int(round(y)), int(round(x))] += 1.0
    return k / k.sum()


def paste(frame, ball, at, rng, occlude):
    """A copy of frame with the ball (patch, alpha, centre x, centre y) centred at `at` (x, y)."""
    patch, alpha, cx, cy = ball
    img = frame.astype(np.float32)
    ph, pw = alpha.shape
    ox, oy = at[0] - cx, at[1] - cy
    x0, y0 = int(math.floor(ox)), int(math.floor(oy))
    fx, fy = ox - x0, oy - y0
    # Sub-pixel placement: shift the patch by the fraction before pasting.
    m = np.float32([[1, 0, fx], [0, 1, fy]])
    p = cv2.warpAffine(patch, m, (pw + 1, ph + 1), flags=cv2.INTER_LINEAR)
    a = cv2.warpAffine(alpha, m, (pw + 1, ph + 1), flags=cv2.INTER_LINEAR)
    if occlude:
        # A piece of the background (another place of the same frame) covers part of the ball.
        side = rng.choice(["l", "r", "t", "b"])
        frac = rng.uniform(0.15, 0.35)
        cut = int(round(frac * a.shape[1 if side in "lr" else 0]))
        if side == "l":
            a[:, :cut] = 0
        elif side == "r":
            a[:, a.shape[1] - cut:] = 0
        elif side == "t":
            a[:cut, :] = 0
        else:
            a[a.shape[0] - cut:, :] = 0
    H, W = img.shape[:2]
    sx0, sy0 = max(0, -x0), max(0, -y0)
    dx0, dy0 = max(0, x0), max(0, y0)
    dx1, dy1 = min(W, x0 + a.shape[1]), min(H, y0 + a.shape[0])
    if dx1 <= dx0 or dy1 <= dy0:
        return frame
    aa = a[sy0:sy0 + dy1 - dy0, sx0:sx0 + dx1 - dx0, None]
    pp = p[sy0:sy0 + dy1 - dy0, sx0:sx0 + dx1 - dx0]
    img[dy0:dy1, dx0:dx1] = aa * pp + (1 - aa) * img[dy0:dy1, dx0:dx1]
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


def ball_patch(src, r, rng):
    patch, alpha, cx, cy = cut_ball(src, r, rng)
    if rng.random() < 0.35:
        # The ball moves across the exposure: its own motion blur, alpha and colour alike.
        k = motion_kernel(rng.uniform(1.5, 9.0), rng.uniform(0, math.pi))
        pad = k.shape[0]
        patch = cv2.copyMakeBorder(patch, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        alpha = cv2.copyMakeBorder(alpha, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
        pa = cv2.filter2D(patch * alpha[..., None], -1, k)
        alpha = cv2.filter2D(alpha, -1, k)
        patch = pa / np.maximum(alpha[..., None], 1e-3)
        cx, cy = cx + pad, cy + pad
    return (patch, alpha, cx, cy)


def camera(img, rng, kind):
    """What the camera and the light do to a whole frame, from the draw `kind` (a dict)."""
    f = img.astype(np.float32)
    if kind["defocus"] > 0:
        f = cv2.GaussianBlur(f, (0, 0), kind["defocus"])
    if kind["cast"] != 0.0 or kind["gain"] != 1.0:
        c = kind["cast"]  # ln(red / blue) added, split between red and blue
        f[..., 2] *= math.exp(c / 2) * kind["gain"]
        f[..., 0] *= math.exp(-c / 2) * kind["gain"]
        f[..., 1] *= kind["gain"]
    if kind["noise"] > 0:
        f += np.random.default_rng(kind["seed"]).normal(0, kind["noise"], f.shape).astype(np.float32)
    out = np.clip(f + 0.5, 0, 255).astype(np.uint8)
    if kind["yuyv"]:
        ycc = cv2.cvtColor(out, cv2.COLOR_BGR2YCrCb)
        w2 = ycc.shape[1] // 2 * 2
        for ch in (1, 2):
            c = ycc[:, :w2, ch].astype(np.uint16)
            m = ((c[:, 0::2] + c[:, 1::2] + 1) // 2).astype(np.uint8)
            ycc[:, :w2:2, ch] = m
            ycc[:, 1:w2:2, ch] = m
        out = cv2.cvtColor(ycc, cv2.COLOR_YCrCb2BGR)
    return out


def draw_camera(rng):
    return {
        "defocus": rng.choice([0, 0, 0, rng.uniform(0.4, 1.5)]),
        "cast": rng.choice([0.0, 0.0, rng.uniform(-0.2, 0.25)]),
        "gain": rng.choice([1.0, 1.0, rng.uniform(0.6, 1.3)]),
        "noise": rng.choice([0, 0, rng.uniform(1.0, 6.0)]),
        "yuyv": rng.random() < 0.4,
        "quality": rng.choice([95, 90, 85, rng.randint(50, 85)]),
        "seed": rng.randrange(1 << 30),
    }


def write_jpeg(path, img, q):
    cv2.imwrite(path, img, [cv2.IMWRITE_JPEG_QUALITY, int(q)])


def radius_for(rng, width):
    r = math.exp(rng.uniform(math.log(R_MIN), math.log(R_MAX)))
    return r * width / 640.0


def place(rng, w, h, r):
    if rng.random() < 0.1:
        # The frame border cuts the ball: its centre within r of an edge (still inside the frame).
        side = rng.randrange(4)
        t = rng.uniform(0.1, 0.9) * r
        x = [t, w - 1 - t, rng.uniform(r, w - r), rng.uniform(r, w - r)][side]
        y = [rng.uniform(r, h - r), rng.uniform(r, h - r), t, h - 1 - t][side]
        return x, y
    m = 1.2 * r + 2
    return rng.uniform(m, w - m), rng.uniform(m, h - m)


def stills(a):
    src = ball_sources(a.balls)
    truth = sorted(load_truth(a.frames), key=lambda e: e["file"])[: a.max]
    for sub in ("with", "without"):
        os.makedirs(os.path.join(a.out, sub), exist_ok=True)
    with_t, without_t = [], []
    for e in truth:
        rng = random.Random(f"{a.seed}/{e['file']}")
        img = cv2.imread(os.path.join(a.frames, e["file"]), cv2.IMREAD_COLOR)
        if img is None:
            sys.exit(f"cannot read {a.frames}/{e['file']}")
        h, w = img.shape[:2]
        stem = os.path.splitext(e["file"])[0]
        for k in range(a.each):
            r = radius_for(rng, w)
            x, y = place(rng, w, h, r)
            cam = draw_camera(rng)
            patch = ball_patch(src, r, rng)
            comp = paste(img, patch, (x, y), rng, rng.random() < 0.1)
            name = f"{stem}_b{k}.jpg"
            write_jpeg(os.path.join(a.out, "with", name), camera(comp, rng, cam), cam["quality"])
            with_t.append({"file": name, "present": True, "x": round(x, 2), "y": round(y, 2),
                           "r": round(r, 2), "note": e.get("note", "")})
            if k == 0:
                write_jpeg(os.path.join(a.out, "without", e["file"]), camera(img, rng, cam),
                           cam["quality"])
                without_t.append({"file": e["file"], "present": False, "x": None, "y": None,
                                  "r": None, "note": e.get("note", "")})
    for sub, t in (("with", with_t), ("without", without_t)):
        with open(os.path.join(a.out, sub, "truth.json"), "w") as f:
            json.dump(t, f, indent=1)
    print(f"{len(with_t)} composites, {len(without_t)} ball-free frames in {a.out}")


def flight(a):
    """A ball flying over consecutive frames: it drifts and changes size, leaves and comes back."""
    src = ball_sources(a.balls)
    truth = sorted(load_truth(a.frames), key=lambda e: e["file"])[: a.max]
    os.makedirs(a.out, exist_ok=True)
    rng = random.Random(f"{a.seed}/{os.path.basename(os.path.normpath(a.frames))}")
    first = cv2.imread(os.path.join(a.frames, truth[0]["file"]), cv2.IMREAD_COLOR)
    h, w = first.shape[:2]
    r = radius_for(rng, w)
    x, y = rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h
    vx, vy = rng.uniform(-3, 3), rng.uniform(-2, 2)
    cam = draw_camera(rng)
    cam["noise"], cam["defocus"] = 0, 0
    away = 0
    out_t = []
    for i, e in enumerate(truth):
        img = cv2.imread(os.path.join(a.frames, e["file"]), cv2.IMREAD_COLOR)
        if away == 0 and rng.random() < 0.012:
            away = rng.randint(30, 60)  # the ball leaves the view for one to two seconds
        present = away == 0
        if away > 0:
            away -= 1
        if present:
            vx = 0.95 * vx + rng.gauss(0, 0.6)
            vy = 0.95 * vy + rng.gauss(0, 0.4)
            x, y = x + vx, y + vy
            r = min(max(r * math.exp(rng.gauss(0, 0.01)), R_MIN), R_MAX * w / 640.0)
            m = r + 2
            if not (m < x < w - m):
                vx, x = -vx, min(max(x, m), w - m)
            if not (m < y < h - m):
                vy, y = -vy, min(max(y, m), h - m)
            img = paste(img, ball_patch(src, r, rng), (x, y), rng, False)
        name = e["file"]
        write_jpeg(os.path.join(a.out, name), camera(img, rng, cam), cam["quality"])
        t = {"frame": i, "file": name, "present": present, "note": e.get("note", "")}
        t.update({"x": round(x, 2), "y": round(y, 2), "r": round(r, 2)} if present else
                 {"x": None, "y": None, "r": None})
        out_t.append(t)
    with open(os.path.join(a.out, "truth.json"), "w") as f:
        json.dump(out_t, f, indent=1)
    n = sum(t["present"] for t in out_t)
    print(f"{len(out_t)} frames, ball in {n}, in {a.out}")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    for name in ("stills", "flight"):
        s = sub.add_parser(name)
        s.add_argument("--frames", required=True, help="a corpus frame directory with truth.json")
        s.add_argument("--balls", required=True, help="the shared data directory (stills, recordings)")
        s.add_argument("--out", required=True)
        s.add_argument("--seed", type=int, default=2015)
        s.add_argument("--max", type=int, default=None, help="only the first N frames (by name)")
        if name == "stills":
            s.add_argument("--each", type=int, default=1, help="composites per frame")
    a = p.parse_args()
    {"stills": stills, "flight": flight}[a.cmd](a)


if __name__ == "__main__":
    main()
