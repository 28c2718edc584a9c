#!/usr/bin/env bash
# Rebuilds the bundled candidate verifier (firmware/models/verifier.json) from the shared labelled
# frames and the 2015 background patches, deterministically (same bytes every run on one machine
# kind), and prints its grouped cross-validation report.
#   scripts/train-verifier.sh [SHARED_DATA_DIR] [extra train-verifier options, e.g. --pr-curve pr.svg]
set -euo pipefail
cd "$(dirname "$0")/.."
data="${1:-../shared/data}"
shift || true
cargo build --release --quiet
./target/release/balltrack train-verifier \
  --set "$data/stills" --set "$data/recordings/sunny_720x480" \
  --patches "$data/svm/train" --seed 2015 --folds 5 \
  -o firmware/models/verifier.json "$@"
