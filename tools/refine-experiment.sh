#!/usr/bin/env bash
# The paper's synthetic-vs-real experiment on the real ViSP cube sequence (issue "From synthetic to
# real"): frames 0-185, every 10th frame (0, 10, ..., 180: 19 frames) held out and never used for
# refinement. The synthetic model (trained on renders only) matches the other 167 frames with
# `tribors detect --features`; `tribors refine` builds the real model from those feature logs;
# both models are compared on the held-out frames with `tribors eval --triplet-rates`.
# Usage: tools/refine-experiment.sh [OUT_DIR=out/refine]   (after the Release build)
set -euo pipefail
cd "$(dirname "$0")/.."
T=build/release/tools/tribors
OUT=${1:-out/refine}
V=/usr/share/visp-images-data/ViSP-images
CAM=tests/data/visp-cube/camera.yaml
mkdir -p "$OUT"
if [ ! -f "$OUT/synthetic.trbm" ]; then
  $T train "$V/mbt/cube.cao" -o "$OUT/synthetic.trbm" --camera "$CAM" --distance 0.4:0.8 >/dev/null
fi
train=() held=()
for i in $(seq 0 185); do
  f=$(printf "%s/mbt/cube/image%04d.pgm" "$V" "$i")
  if [ $((i % 10)) -eq 0 ]; then held+=("$f"); else train+=("$f"); fi
done
$T detect --model "$OUT/synthetic.trbm" --camera "$CAM" --budget-ms 0 --features "$OUT/site.trfl" \
  "${train[@]}" > "$OUT/detect_train.jsonl"
$T features info "$OUT/site.trfl" | head -3
# --nearest-class: the frames matched via a symmetric copy of a view class go to the class
# nearest their pose modulo the cube's symmetry, the class the per-class share grades them by.
$T refine --model "$OUT/synthetic.trbm" --features "$OUT/site.trfl" -o "$OUT/real.trbm" \
  --nearest-class
$T eval --triplet-rates --model "$OUT/synthetic.trbm" --model "$OUT/real.trbm" --camera "$CAM" \
  --truth tests/data/visp-cube/reference_poses.txt --symmetry cube --budget-ms 0 "${held[@]}"
$T eval --triplet-rates --json --model "$OUT/synthetic.trbm" --model "$OUT/real.trbm" \
  --camera "$CAM" --truth tests/data/visp-cube/reference_poses.txt --symmetry cube --budget-ms 0 \
  "${held[@]}" > "$OUT/triplet_rates.json"
