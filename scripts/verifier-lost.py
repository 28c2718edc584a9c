#!/usr/bin/env python3
"""Why a labelled ball is not reported: for each frame of `train-verifier --as-shot --dump` CSVs
whose ball is missed at the verifier's operating point, says whether the detector proposed no
candidate at all, proposed none on the ball (the Hough stage or the radius band missed it), or
proposed it and the verifier scored it below the threshold (and what it scored instead).

    scripts/verifier-lost.py VERIFIER.json TRUTH_DIR=DUMP.csv [...]

The p_ball of every candidate is recomputed from its features with the given (logistic) verifier.
"""
import csv, json, math, os, sys


def p_ball(v, row):
    z = v["bias"]
    for k, name in enumerate(v["features"]):
        x = float(row[name])
        if math.isfinite(x):
            z += v["weights"][k] * (x - v["mean"][k]) / v["scale"][k]
    return 1 / (1 + math.exp(-max(-40, min(40, z))))


def main():
    v = json.load(open(sys.argv[1]))
    t = v["threshold"]
    print("%-16s %-16s %5s  %-34s %s" % ("set", "frame", "r", "why", "best candidate"))
    for arg in sys.argv[2:]:
        tdir, dump = arg.split("=")
        truth = {os.path.splitext(e["file"])[0]: e for e in json.load(open(os.path.join(tdir, "truth.json")))}
        by = {}
        for r in csv.DictReader(open(dump)):
            by.setdefault(r["frame"], []).append(r)
        for frame, rows in sorted(by.items()):
            e = truth[os.path.splitext(frame.split("/", 1)[1])[0]]
            if not e.get("present"):
                continue
            cands = [(p_ball(v, r), r) for r in rows if r["label"] != ""]
            on = [c for c in cands if c[1]["label"] == "1"]
            best = max(cands, key=lambda c: c[0]) if cands else None
            if best and best[1]["label"] == "1" and best[0] >= t:
                continue
            if not cands:
                why = "no candidate at all"
            elif not on:
                why = "no candidate on the ball"
            else:
                q = max(c[0] for c in on)
                why = "verifier: p %.3f < %.2f" % (q, t) if q < t else "verifier: beaten by clutter"
            other = "-" if not best else "p %.3f r %.1f %s" % (
                best[0], math.exp(float(best[1]["log_r"])), "ball" if best[1]["label"] == "1" else "clutter")
            print("%-16s %-16s %5.1f  %-34s %s" % (os.path.basename(tdir.rstrip("/")), frame.split("/")[-1][:16],
                                                   e["r"], why, other))


if __name__ == "__main__":
    sys.exit(main())
