#!/usr/bin/env bash
# From the corpus's ball-free frames to the sets the verifier is trained and scored on, then the
# report: composites of the real ball (scripts/corpus-composite.py), ball-free frames through the
# same camera, virtual flights over the videos; train-verifier on the train split with the shared
# frames; scripts/corpus-eval.py on validation and test.
#   scripts/corpus-pipeline.sh FRAMES OUT [make|train|eval]...   (default: make eval)
# FRAMES holds train/ validation/ test/ and seq-SPLIT/VIDEO/ as `scripts/corpus.py frames` writes
# them; OUT is created. `train` writes OUT/verifier.json (copy it to firmware/models/ to bundle it).
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:?FRAMES}
out=${2:?OUT}
shift 2
steps=${*:-make eval}
shared=${SHARED:-../shared/data}
bt=${BALLTRACK:-target/release/balltrack}
# Frames of each video sequence tracked (the first ones).
seq_max=${SEQ_MAX:-600}
mkdir -p "$out"

make_sets() {
  for split in ${SPLITS:-train validation test}; do
    [ -d "$frames/$split" ] || continue
    # Composites per frame: two to train on (more made the operating point climb on the sources
    # held out, not the figures), three to score on.
    each=3; [ "$split" = train ] && each=${TRAIN_EACH:-2}
    python3 scripts/corpus-composite.py stills --frames "$frames/$split" --balls "$shared" \
      --out "$out/$split" --each "$each"
    if [ -d "$frames/seq-$split" ]; then
      for v in "$frames/seq-$split"/*/; do
        name=$(basename "$v")
        mkdir -p "$out/seq-$split/$name"
        python3 scripts/corpus-composite.py stills --frames "$v" --balls "$shared" \
          --out "$out/seq-$split/.tmp-$name" --each 1 --max "$seq_max" >/dev/null
        # The ball-free video through the camera, as consecutive frames for tracking.
        rm -rf "$out/seq-$split/$name"
        mv "$out/seq-$split/.tmp-$name/without" "$out/seq-$split/$name"
        rm -rf "$out/seq-$split/.tmp-$name"
        python3 scripts/corpus-composite.py flight --frames "$v" --balls "$shared" \
          --out "$out/fly-$split/$name" --max "$seq_max"
      done
    fi
  done
}

train() {
  "$bt" train-verifier --set "$shared/stills" --set "$shared/recordings/sunny_720x480" \
    --patches "$shared/svm/train" --seed 2015 --folds 5 \
    --corpus "$out/train/with" --corpus "$out/train/without" \
    -o "$out/verifier.json" --pr-curve "$out/verifier-pr.svg" ${TRAIN_ARGS:-}
}

evaluate() {
  python3 scripts/corpus-eval.py --root "$out" --bin "$bt" --json "$out/report.json" \
    ${EVAL_ARGS:-}
}

for s in $steps; do
  case $s in
    make) make_sets ;;
    train) train ;;
    eval) evaluate ;;
    *) echo "unknown step $s (make, train, eval)" >&2; exit 2 ;;
  esac
done
