#!/usr/bin/env python3
"""Scores balltrack on the corpus's splits: what the ball-free footage reports, and how well the
real ball composited into it is found, per split and kind of source.

  corpus-eval.py --root DIR [--bin target/release/balltrack] [--split test] [--json FILE]
                 [-- extra track options]

DIR is what `scripts/corpus-pipeline.sh` builds: for each split S,
  DIR/S/without/   ball-free frames (photos and video frames), searched as stills
  DIR/S/with/      the same frames with the ball pasted in, searched as stills
  DIR/seq-S/NAME/  consecutive frames of a video (ball-free), tracked
  DIR/fly-S/NAME/  a virtual flight of the ball over them, tracked
each with its truth.json. Rows are read by column name. A report is the ball found when the
reported centre is within max(3 px, r / 2) of the truth, as `balltrack eval` counts.
"""

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile

BINS = [(2.5, 4.0), (4.0, 8.0), (8.0, 16.0), (16.0, 41.0)]


def truth_of(d):
    with open(os.path.join(d, "truth.json")) as f:
        return {e["file"]: e for e in json.load(f)}


def track(binary, d, stills, extra):
    with tempfile.NamedTemporaryFile(suffix=".csv", delete=False) as t:
        out = t.name
    cmd = [binary, "track", "--input", d, "--output", out] + (["--stills"] if stills else []) + extra
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr}")
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    os.unlink(out)
    return rows


def score(rows, truth):
    """Per frame: (present, r, reported, hit, centre error)."""
    out = []
    for row in rows:
        e = truth.get(os.path.basename(row["source"]))
        if e is None:
            continue
        reported = row["detected"] in ("1", "true", "True")
        present = bool(e.get("present"))
        hit, err = False, None
        if reported and present:
            err = math.hypot(float(row["x"]) - e["x"], float(row["y"]) - e["y"])
            hit = err <= max(3.0, e["r"] / 2.0)
        out.append((present, e.get("r"), reported, hit, err, e.get("note", "")))
    return out


VIDEO_EXT = (".mp4", ".avi", ".mkv", ".webm", ".ogv", ".mov", ".y4m", ".mpg", ".mpeg")


def kind_of(note):
    """A frame's kind of source, from its truth note ("corpus SOURCE"): a video's or a photo."""
    return "video" if any(e in note.lower() for e in VIDEO_EXT) else "photo"


def summarise(scored):
    n = len(scored)
    present = [s for s in scored if s[0]]
    false = sum(1 for s in scored if s[2] and not s[3])
    res = {"frames": n, "false_frames": false, "false_per_1000": round(1000.0 * false / max(n, 1), 1)}
    if present:
        res["present"] = len(present)
        res["detected_pct"] = round(100.0 * sum(s[3] for s in present) / len(present), 1)
        errs = sorted(s[4] for s in present if s[3])
        res["centre_err_p50"] = round(errs[len(errs) // 2], 2) if errs else None
        for lo, hi in BINS:
            b = [s for s in present if lo <= s[1] < hi]
            if b:
                res[f"det_{lo}-{hi}px"] = f"{100.0 * sum(s[3] for s in b) / len(b):.1f} % of {len(b)}"
    return res


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--root", required=True)
    p.add_argument("--bin", default="target/release/balltrack")
    p.add_argument("--split", action="append", help="train, validation, test (default: validation, test)")
    p.add_argument("--json", help="also write the report here")
    p.add_argument("extra", nargs="*", help="options passed to every track run (after --)")
    a = p.parse_args()
    report = {}
    for split in a.split or ["validation", "test"]:
        sec = {}
        for sub in ("without", "with"):
            d = os.path.join(a.root, split, sub)
            if not os.path.isdir(d):
                continue
            scored = score(track(a.bin, d, True, a.extra), truth_of(d))
            for kind in ("photo", "video"):
                part = [s for s in scored if kind_of(s[5]) == kind]
                if part:
                    sec[f"stills {sub} ball, {kind}s"] = summarise(part)
        for prefix, label in (("seq", "ball-free video, tracked"), ("fly", "flight over video, tracked")):
            root = os.path.join(a.root, f"{prefix}-{split}")
            if not os.path.isdir(root):
                continue
            scored = []
            for name in sorted(os.listdir(root)):
                d = os.path.join(root, name)
                if os.path.isfile(os.path.join(d, "truth.json")):
                    scored += score(track(a.bin, d, False, a.extra), truth_of(d))
            if scored:
                sec[label] = summarise(scored)
        report[split] = sec
    for split, sec in report.items():
        print(f"== {split}")
        for k, v in sec.items():
            print(f"  {k:<34} " + ", ".join(f"{kk} {vv}" for kk, vv in v.items()))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
