#!/usr/bin/env bash
# The figures of the training issue, on ../shared/data: the 2015 training set retrained here (label
# agreement with the 2015 model, tracking with each), and models trained from truth circles with hard
# negative mining (false detections per round, then scored on frames they were not trained on).
# Usage: scripts/train-figures.sh [OUT_DIR]   (about two minutes on a desktop)
set -euo pipefail
cd "$(dirname "$0")/.."
S=${SHARED:-../shared/data}
T=$S/svm/train
R=$S/recordings/sunny_720x480
out=${1:-target/train-figures}
mkdir -p "$out"
cargo build --release --quiet
bt=target/release/balltrack
score() { # model lut dir truth [--stills]
    "$bt" eval --input "$3" --truth "$4" --model "$1" --lut "$2" ${5:-} | tail -n 1
}
echo "== 2015 patches and parameters, retrained here (the 2015 model: bundled)"
"$bt" train --ball $T/ball_s_1.jpg $T/ball_s_2.jpg $T/ball_s_3.jpg $T/ball_s_5.jpg $T/ball_s_6.jpg \
    --background $T/back_t_1.jpg $T/back_t_2.jpg $T/back_t_3.jpg $T/back_t_4.jpg --no-balance \
    --agree-on $S/stills $R --out "$out/retrained2015.json"
"$bt" lut build --out "$out/svm2015.lut" >/dev/null
for m in retrained2015 svm2015; do
    model=$out/$m.json; [ $m = svm2015 ] && model=firmware/models/svm2015.json
    echo "-- $m: stills (--stills), recording (tracking), recording (--stills)"
    score "$model" "$out/$m.lut" $S/stills $S/stills/truth.json --stills
    score "$model" "$out/$m.lut" $R $R/truth.json
    score "$model" "$out/$m.lut" $R $R/truth.json --stills
done
echo "== every 2015 patch (skin, jacket, shirt, sky... as background), balanced: firmware/models/patches2015-all.json"
"$bt" train --ball $T/ball_*.jpg --background $(ls $T/*.jpg | grep -v '/ball_') --out "$out/patches2015-all.json"
cmp -s "$out/patches2015-all.json" firmware/models/patches2015-all.json && echo "-- same as the bundled one" \
    || echo "-- DIFFERS from firmware/models/patches2015-all.json"
score "$out/patches2015-all.json" "$out/patches2015-all.lut" $S/stills $S/stills/truth.json --stills
score "$out/patches2015-all.json" "$out/patches2015-all.lut" $R $R/truth.json
echo "== truth circles of the stills + mining on the stills (in-sample)"
"$bt" train --frames $S/stills --truth $S/stills/truth.json --mine $S/stills --rounds 3 --folds 0 \
    --out "$out/mined_stills.json"
echo "-- held out: the recording"
score "$out/mined_stills.json" "$out/mined_stills.lut" $R $R/truth.json
echo "== truth circles of the recording + mining on the recording"
"$bt" train --frames $R --truth $R/truth.json --mine $R --rounds 3 --folds 5 --out "$out/mined_rec.json"
echo "-- held out: the stills"
score "$out/mined_rec.json" "$out/mined_rec.lut" $S/stills $S/stills/truth.json --stills
