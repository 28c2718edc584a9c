#!/usr/bin/env bash
# Rebuilds the bundled candidate verifier (firmware/models/verifier.json) from the shared labelled
# frames, the 2015 background patches and the ball-free corpus's train split (its frames, and the real
# ball composited into them), deterministically for one machine kind and one set of Python packages,
# and prints its grouped cross-validation report.
#   scripts/train-verifier.sh [SHARED_DATA_DIR] [extra train-verifier options, e.g. --pr-curve pr.svg]
#   scripts/train-verifier.sh --check [SHARED_DATA_DIR]   rebuild into a temporary file and compare
# $VERIFIER_OUT writes it elsewhere (e.g. for another colour model: --model / --confirm-model).
# The corpus sets are made once into $BALLTRACK_CORPUS_SETS (default target/corpus-sets): the
# corpus fetched (scripts/corpus.py, network), the train split's frames written, the composites made
# (scripts/corpus-pipeline.sh). Only the train split is read: validation and test stay for reporting.
set -euo pipefail
cd "$(dirname "$0")/.."
check=0
if [ "${1:-}" = --check ]; then check=1; shift; fi
data="${1:-../shared/data}"
shift || true
sets="${BALLTRACK_CORPUS_SETS:-target/corpus-sets}"
if [ ! -d "$sets/cp/train/with" ]; then
  python3 scripts/corpus.py fetch
  python3 scripts/corpus.py frames --split train --out "$sets/frames/train"
  SPLITS=train SHARED="$data" scripts/corpus-pipeline.sh "$sets/frames" "$sets/cp" make
fi
cargo build --release --quiet
if [ $check = 1 ]; then
  BALLTRACK_CORPUS_SETS="$sets" cargo test --profile bench --quiet --test verifier -- \
    --ignored the_bundled_verifier_is_rebuilt_byte_for_byte_by_its_script
  exit
fi
./target/release/balltrack train-verifier \
  --set "$data/stills" --set "$data/recordings/sunny_720x480" \
  --patches "$data/svm/train" --seed 2015 --folds 5 \
  --corpus "$sets/cp/train/with" --corpus "$sets/cp/train/without" \
  -o "${VERIFIER_OUT:-firmware/models/verifier.json}" "$@"
