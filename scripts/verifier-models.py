#!/usr/bin/env python3
"""Compares verifier model classes out of sample on a `balltrack train-verifier --dump` CSV.

    scripts/verifier-models.py DUMP.csv [--gkf] [--models NAME,...]

Every model is fitted on four folds of source frames and predicts the fifth (the dump's own folds,
so every model sees the same split as the Rust trainer; --gkf uses scikit-learn's GroupKFold on the
frame names instead, a second split). The operating point of each model is chosen as the Rust
trainer chooses it (whole-frame searches, out of fold: detection minus 4 x false detections, on a
0.02 grid); the figures are frame-level (an image reports its most likely candidate when it clears
the threshold), counted like `balltrack train-verifier` counts them, images without any candidate
included. Offline analysis only: nothing here is shipped.
"""
import argparse, csv, sys
import numpy as np
from sklearn.ensemble import GradientBoostingClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold

META = ["image", "frame", "fold", "variant", "search", "present", "truth_r", "label", "p_oof"]


def load(path):
    rows = list(csv.DictReader(open(path)))
    feats = [k for k in rows[0] if k not in META and k not in ("x", "y", "pasted")]
    img = {}
    cand = []
    for r in rows:
        n = int(r["image"])
        img[n] = (r["frame"], int(r["fold"]), r["variant"], r["search"], r["present"] == "1")
        if r["label"] != "":
            cand.append((n, int(r["label"]), float(r["p_oof"]), [float(r[k]) for k in feats]))
    ci = np.array([c[0] for c in cand])
    y = np.array([c[1] for c in cand])
    p_rust = np.array([c[2] for c in cand])
    X = np.array([c[3] for c in cand])
    return feats, img, ci, y, p_rust, X


def balanced(y):
    w = np.where(y == 1, 0.5 / max(y.sum(), 1), 0.5 / max((1 - y).sum(), 1))
    return w * len(y)


def standardise(X):
    m = X.mean(0)
    s = np.maximum(X.std(0), 1e-3)
    return m, s


class Logistic:
    """The Rust trainer's model: L2 logistic on standardised features, classes weighed equally,
    lambda per unit of total weight (sklearn's C = 1 / (lambda * n) with weights summing to n)."""

    def __init__(self, lam, cols=None, products=()):
        self.lam, self.cols, self.products = lam, cols, products

    def design(self, X):
        cols = [X[:, j] for j in (self.cols if self.cols is not None else range(X.shape[1]))]
        cols += [X[:, a] * X[:, b] for a, b in self.products]
        return np.stack(cols, 1)

    def fit(self, X, y):
        Z = self.design(X)
        self.m, self.s = standardise(Z)
        n = len(y)
        self.lr = LogisticRegression(C=1.0 / (self.lam * n), max_iter=5000, tol=1e-10)
        self.lr.fit((Z - self.m) / self.s, y, sample_weight=balanced(y))
        return self

    def predict(self, X):
        return self.lr.predict_proba((self.design(X) - self.m) / self.s)[:, 1]


class Boosted:
    def __init__(self, depth, stages, rate, leaf=20):
        self.kw = dict(max_depth=depth, n_estimators=stages, learning_rate=rate,
                       min_samples_leaf=leaf, random_state=0)

    def fit(self, X, y):
        self.g = GradientBoostingClassifier(**self.kw).fit(X, y, sample_weight=balanced(y))
        return self

    def predict(self, X):
        return self.g.predict_proba(X)[:, 1]


def oof(make, X, y, folds):
    p = np.zeros(len(y))
    for f in np.unique(folds):
        tr, te = folds != f, folds == f
        p[te] = make().fit(X[tr], y[tr]).predict(X[te])
    return p


def figures(img, ci, y, p, t, keep):
    """(images, present, detected, false) over the images `keep` selects."""
    best = {}
    for n, lab, q in zip(ci, y, p):
        if n not in best or q > best[n][0]:
            best[n] = (q, lab)
    out = [0, 0, 0, 0]
    for n, meta in img.items():
        if not keep(n, meta):
            continue
        out[0] += 1
        out[1] += meta[4]
        if n in best and best[n][0] >= t:
            out[2 + (best[n][1] == 0)] += 1
    return out


def threshold(img, ci, y, p):
    arg = (-np.inf, 0.5)
    for i in range(1, 50):
        t = i / 50
        fr, pr, d, fa = figures(img, ci, y, p, t, lambda n, m: m[3] == "whole")
        v = d / max(pr, 1) - 4 * fa / max(fr, 1)
        if v > arg[0] + 1e-12:
            arg = (v, t)
    return arg[1]


REMADE = {"original", "dark x0.55", "dark x0.7", "bright x1.3", "cool", "warm", "tungsten", "dim warm",
          "haze", "haze strong", "half size", "third size", "motion blur 9px", "jpeg q30", "noise sd 8"}
SMALL = {"stills/ball_s_10.jpg", "stills/ball_s_17.jpg", "stills/ball_t_3.jpg", "stills/sunny_test_1.jpg"}

ROWS = [
    ("composites ball-absent", lambda n, m: m[2] == "composite, ball removed" and m[3] == "whole"),
    ("ball painted out", lambda n, m: m[2] == "ball removed" and m[3] == "whole"),
    ("stills as shot", lambda n, m: m[2] == "original" and m[0].startswith("stills/") and m[3] == "whole"),
    ("recording as shot", lambda n, m: m[2] == "original" and not m[0].startswith("stills/") and m[3] == "whole"),
    ("small ball pasted", lambda n, m: m[2] == "small ball" and m[3] == "whole"),
    ("all whole-frame", lambda n, m: m[3] == "whole"),
    ("window searches", lambda n, m: m[3] == "window"),
    ("stills re-made", lambda n, m: m[0].startswith("stills/") and m[3] == "whole" and m[4] and m[2] in REMADE),
    ("4 small stills re-made", lambda n, m: m[0] in SMALL and m[3] == "whole" and m[2] in REMADE),
    ("sunny_test_1 as shot", lambda n, m: m[0] == "stills/sunny_test_1.jpg" and m[2] == "original" and m[3] == "whole"),
    ("sunny_test_1 all whole", lambda n, m: m[0] == "stills/sunny_test_1.jpg" and m[3] == "whole" and m[4]),
]


def pct(f):
    fr, pr, d, fa = f
    det = "%5.1f" % (100 * d / pr) if pr else "    -"
    return "%s/%4.1f" % (det, 100 * fa / max(fr, 1))


def zero_false(img, ci, y, p):
    """The lowest threshold on the 0.02 grid at which no ball-absent composite reports a ball."""
    for i in range(1, 51):
        if figures(img, ci, y, p, i / 50, ROWS[0][1])[3] == 0:
            return i / 50
    return 1.0


def report(name, img, ci, y, p, t=None):
    if t == "zero":
        t = zero_false(img, ci, y, p)
        name = "  at no composite false"
    t = threshold(img, ci, y, p) if t is None else t
    cells = [pct(figures(img, ci, y, p, t, k)) for _, k in ROWS]
    ll = -np.mean(balanced(y) * (y * np.log(np.clip(p, 1e-6, 1)) + (1 - y) * np.log(np.clip(1 - p, 1e-6, 1))))
    print("%-34s %4.2f %6.4f " % (name, t, ll) + " ".join("%11s" % c for c in cells))


def models(feats):
    j = {k: i for i, k in enumerate(feats)}
    pr = lambda *pairs: [(j[a], j[b]) for a, b in pairs]
    return {
        "logistic l=1e-3": lambda: Logistic(1e-3),
        "logistic l=1e-2": lambda: Logistic(1e-2),
        "logistic + 4 products": lambda: Logistic(1e-3, products=pr(
            ("confirm", "log_r"), ("contrast", "log_r"), ("pink_spread", "log_r"), ("luma_spread", "log_r"))),
        "stumps 64 x 0.3": lambda: Boosted(1, 64, 0.3),
        "stumps 64 x 0.1": lambda: Boosted(1, 64, 0.1),
        "depth-2 32 x 0.3": lambda: Boosted(2, 32, 0.3),
        "depth-2 64 x 0.1": lambda: Boosted(2, 64, 0.1),
        "depth-2 64 x 0.2": lambda: Boosted(2, 64, 0.2),
        "depth-2 64 x 0.3": lambda: Boosted(2, 64, 0.3),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dump")
    ap.add_argument("--gkf", action="store_true", help="GroupKFold on frame names, not the dump's folds")
    ap.add_argument("--models", help="comma-separated names to run (default: all)")
    ap.add_argument("--insample", action="store_true", help="also each model on its own training data")
    a = ap.parse_args()
    feats, img, ci, y, p_rust, X = load(a.dump)
    frame = np.array([img[n][0] for n in ci])
    if a.gkf:
        folds = np.zeros(len(y), int)
        for f, (_, te) in enumerate(GroupKFold(5).split(X, y, frame)):
            folds[te] = f
    else:
        folds = np.array([img[n][1] for n in ci])
    print("%d images, %d candidates (%d ball); folds: %s" % (len(img), len(y), y.sum(),
          "GroupKFold(5) on frames" if a.gkf else "the dump's"))
    print("%-34s %4s %6s " % ("model (out of sample)", "thr", "logl") + " ".join("%11s" % r[0][:11] for r in ROWS))
    if not a.gkf:
        report("rust logistic (dump p_oof)", img, ci, y, p_rust)
        report("rust logistic @0.30", img, ci, y, p_rust, 0.30)
        report("", img, ci, y, p_rust, "zero")
    for name, make in models(feats).items():
        if a.models and name not in a.models.split(","):
            continue
        p = oof(make, X, y, folds)
        report(name, img, ci, y, p)
        report(name, img, ci, y, p, "zero")
        if a.insample:
            report("  in sample", img, ci, y, make().fit(X, y).predict(X))


if __name__ == "__main__":
    sys.exit(main())
