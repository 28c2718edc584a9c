#!/usr/bin/env python3
"""Labelled 1920x1080 stills with a far ball (radius 4.0 and 4.6 px) in the lower half, for
`scripts/sweep-find.py --data OUT` (which reads OUT/stills): how many frames a sweep takes to find a
ball only the full-resolution pass sees.

    python3 scripts/far-ball-stills.py [--data ../shared/data] [--out DIR] [--seed 3]

The ball is ball_t_1's (the largest labelled one), shrunk with area averaging and blended in with an
anti-aliased edge; the backgrounds are four shared stills with their own ball painted out (OpenCV
inpainting over 1.5 r, as scripts/stress-eval.py does), scaled to 1920x1080. Positions are random
(seeded), x in 200..1700, y in 500..1000. Needs python3 with numpy and opencv-python-headless.
"""
import argparse, json, os
import cv2
import numpy as np

BACKGROUNDS = ("cloudy_test_4", "frame_1", "sunny_test_2", "sunny_test_3")
RADII = (4.0, 4.6)


def paint_out(im, t):
    if not t.get("present"):
        return im
    mask = np.zeros(im.shape[:2], np.uint8)
    cv2.circle(mask, (int(t["x"]), int(t["y"])), int(1.5 * t["r"] + 3), 255, -1)
    return cv2.inpaint(im, mask, 5, cv2.INPAINT_TELEA)


def paste(im, ball, r, cx, cy):
    """`ball` (a square crop centred on a ball of radius `ball_r`) shrunk to radius r at (cx, cy)."""
    crop, ball_r = ball
    small = cv2.resize(crop, None, fx=r / ball_r, fy=r / ball_r, interpolation=cv2.INTER_AREA)
    h, w = small.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    alpha = np.clip(r + 0.5 - np.hypot(xx - (w - 1) / 2, yy - (h - 1) / 2), 0, 1)[..., None]
    y0, x0 = cy - h // 2, cx - w // 2
    region = im[y0:y0 + h, x0:x0 + w].astype(np.float32)
    im[y0:y0 + h, x0:x0 + w] = (alpha * small + (1 - alpha) * region).astype(np.uint8)
    return x0 + (w - 1) / 2, y0 + (h - 1) / 2


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.path.join(here, "../../shared/data"))
    ap.add_argument("--out", default="far-ball-stills")
    ap.add_argument("--seed", type=int, default=3)
    a = ap.parse_args()
    stills = os.path.join(a.data, "stills")
    truth = json.load(open(os.path.join(stills, "truth.json")))
    by_name = {os.path.splitext(t["file"])[0]: t for t in truth}
    t1 = by_name["ball_t_1"]
    src = cv2.imread(os.path.join(stills, t1["file"]))
    half = int(t1["r"] * 1.15)
    x, y = int(t1["x"]), int(t1["y"])
    ball = (src[y - half:y + half, x - half:x + half], t1["r"])
    rng = np.random.default_rng(a.seed)
    out_dir = os.path.join(a.out, "stills")
    os.makedirs(out_dir, exist_ok=True)
    labels = []
    for i, name in enumerate(BACKGROUNDS):
        t = by_name[name]
        bg = paint_out(cv2.imread(os.path.join(stills, t["file"])), t)
        bg = cv2.resize(bg, (1920, 1080), interpolation=cv2.INTER_LINEAR)
        for r in RADII:
            im = bg.copy()
            cx, cy = int(rng.uniform(200, 1700)), int(rng.uniform(500, 1000))
            bx, by = paste(im, ball, r, cx, cy)
            f = "far_%d_%s.png" % (i, str(r).replace(".", "_"))
            cv2.imwrite(os.path.join(out_dir, f), im)
            labels.append(dict(file=f, present=True, x=bx, y=by, r=r))
    json.dump(labels, open(os.path.join(out_dir, "truth.json"), "w"), indent=1)
    print("wrote %d stills to %s" % (len(labels), out_dir))


if __name__ == "__main__":
    main()
