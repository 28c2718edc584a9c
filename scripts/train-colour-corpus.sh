#!/usr/bin/env bash
# Retrains a colour model on the ball-free corpus's train split with hard negative mining: the 2015
# patches (every one, as firmware/models/patches2015-all.json is trained), plus the train split's
# composites (ball pixels inside their truth circles, background outside) and its ball-free frames
# (background), then rounds of mining over both (the pixels the table calls ball outside the truth
# circles are added to the background). Only the train split is read: validation and test stay for
# reporting. Deterministic: same sets, same model.
#   scripts/train-colour-corpus.sh OUT.json [extra `balltrack train` options, e.g. --rounds 2]
# The sets are those of scripts/train-verifier.sh, in $BALLTRACK_CORPUS_SETS (default
# target/corpus-sets), made by it if missing.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?OUT.json}
shift
data=${SHARED:-../shared/data}
T=$data/svm/train
sets="${BALLTRACK_CORPUS_SETS:-target/corpus-sets}"
if [ ! -d "$sets/cp/train/with" ]; then
  python3 scripts/corpus.py fetch
  python3 scripts/corpus.py frames --split train --out "$sets/frames/train"
  SPLITS=train SHARED="$data" scripts/corpus-pipeline.sh "$sets/frames" "$sets/cp" make
fi
# One folder holding both (the composites' names end in _bN, the ball-free frames' do not), with
# one truth file.
mine="$sets/cp/train/mine"
rm -rf "$mine"
mkdir -p "$mine"
for k in with without; do
  for f in "$sets/cp/train/$k"/*.jpg; do ln -s "../$k/$(basename "$f")" "$mine/"; done
done
python3 - "$sets/cp/train" <<'EOF'
import json, os, sys
d = sys.argv[1]
entries = []
for k in ("with", "without"):
    with open(os.path.join(d, k, "truth.json")) as f:
        entries += json.load(f)
entries.sort(key=lambda e: e["file"])
with open(os.path.join(d, "mine", "truth.json"), "w") as f:
    json.dump(entries, f, indent=1)
EOF
cargo build --release --quiet
./target/release/balltrack train --ball $T/ball_*.jpg --background $(ls $T/*.jpg | grep -v '/ball_') \
  --frames "$mine" --truth "$mine/truth.json" --mine "$mine" --out "$out" "$@"
