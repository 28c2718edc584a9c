#!/usr/bin/env python3
"""Regenerates tests/data/patches2015: the 2015 training patches (the ones the 2015 train_svm.py used:
ball_s_1,2,3,5,6 as ball, back_t_1..4 as background) decoded once with OpenCV and stored losslessly
as PNG, and scikit-learn's SVC(C=30, gamma=4) fitted to every one of their pixels, in the JSON layout
balltrack reads. The test `train_reproduces_scikit_learn` trains balltrack on the same PNGs and checks
that the two models agree.

Needs opencv-python and scikit-learn; run from the repository root:
    python3 scripts/sklearn-reference.py ../shared/data/svm/train
"""
import json
import os
import sys

import cv2
import numpy as np
import sklearn
from sklearn.svm import SVC

src = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/svm/train"
out = "tests/data/patches2015"
sets = [("ball", ["ball_s_%d" % i for i in (1, 2, 3, 5, 6)], 1),
        ("background", ["back_t_%d" % i for i in (1, 2, 3, 4)], 0)]
X, y = [], []
for sub, names, label in sets:
    os.makedirs(os.path.join(out, sub), exist_ok=True)
    for n in names:
        img = cv2.imread(os.path.join(src, n + ".jpg"))
        cv2.imwrite(os.path.join(out, sub, n + ".png"), img)
        px = img[:, :, ::-1].reshape(-1, 3) / 255.0
        X.append(px)
        y += [label] * len(px)
clf = SVC(C=30, gamma=4, kernel="rbf").fit(np.vstack(X), np.array(y))
model = {
    "kernel": "rbf", "gamma": 4.0, "C": 30,
    "support_vectors": clf.support_vectors_.tolist(),
    "dual_coef": clf.dual_coef_[0].tolist(),
    "intercept": float(clf.intercept_[0]),
    "source": "scikit-learn %s SVC(C=30, gamma=4) fitted to every pixel of %s (scripts/sklearn-reference.py)"
              % (sklearn.__version__, out),
}
with open(os.path.join(out, "sklearn_model.json"), "w") as f:
    json.dump(model, f, indent=1)
print("%d pixels, %d support vectors" % (len(y), len(clf.support_)))
