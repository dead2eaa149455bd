#!/usr/bin/env bash
# Own renders of the ViSP cube with ground truth: renders each suite once (into OUT_DIR, kept for
# the next run) and grades MODEL on it with `tribors eval --budget-ms 0`, one table row a suite.
#
#   tools/eval-render-suites.sh MODEL.trbm [OUT_DIR]      (default OUT_DIR: out/render-suites)
#   EVAL_ARGS="--start-tilts 0" tools/eval-render-suites.sh ...   (more options for each eval)
#
# Suites (200 views at 0.4-0.8 m, textured faces, clutter; the seed-11 ones 100 views):
#   tuned    seed 11, seed 11 with an occluder, seed 12, seed 13: the sets the thresholds of stops
#            14-21 were measured on (docs/recognition-history.md)
#   held-out seeds 14-21, odd seeds with an occluder each: first run at stop 21; stop 25 chose
#            evidence_step on them (with the tuned ones)
#   fresh    seeds 22-29, rendered the same way: first run at stop 25, only to check that choice
# "true pose verifies": the verifier, started at the reference pose, accepts a pose within 5 px
# (`tribors eval --verify-truth`); a miss where it does is the search's, otherwise the verifier's.
# "no faint edge": the renders whose visible edges (as the verifier counts them) all have a median
# grey step of at least 5 levels at the true pose (eval's by_faint_edges group 0).
# Last, the share correct by the scene's contrast (tools/scene-contrast.py): each suite's eval
# output is kept in OUT_DIR/SUITE/eval.json for it.
# Reads the CAD file from visp-images-data (GPL-2, never copied into the repository).
set -euo pipefail
cd "$(dirname "$0")/.."

MODEL=${1:?usage: tools/eval-render-suites.sh MODEL.trbm [OUT_DIR]}
OUT=${2:-out/render-suites}
T=${TRIBORS:-build/release/tools/tribors}
V=/usr/share/visp-images-data/ViSP-images
CAMERA=tests/data/visp-cube/camera.yaml
[ -f "$MODEL" ] || { echo "eval-render-suites: $MODEL: no such model file" >&2; exit 2; }
[ -x "$T" ] || { echo "eval-render-suites: $T: not built (cmake --build build/release)" >&2; exit 2; }
[ -f "$V/mbt/cube.cao" ] || { echo "eval-render-suites: $V/mbt/cube.cao: missing (apt-get install visp-images-data)" >&2; exit 2; }

# name seed views occluders kind
SUITES="R 11 100 0 tuned
RO 11 100 1 tuned
R12 12 200 0 tuned
R13 13 200 0 tuned"
for s in 14 15 16 17 18 19 20 21; do
  SUITES+=$'\n'"S$s $s 200 $((s % 2)) held-out"
done
for s in 22 23 24 25 26 27 28 29; do
  SUITES+=$'\n'"S$s $s 200 $((s % 2)) fresh"
done

printf '| suite | seed | views | occluder | kind | correct | true pose verifies | misses: search / verifier | no faint edge: correct | median rotation | median translation |\n'
printf '|---|---|---|---|---|---|---|---|---|---|---|\n'
declare -A correct total at_truth clear_correct clear_total
while read -r name seed views occ kind; do
  dir="$OUT/$name"
  # Render when missing, or when rendered before the ground truth had each edge's contrast and
  # coincident flag (the images come out bit for bit the same).
  if [ ! -f "$dir/poses.txt" ] || ! grep -q '"coincident"' "$dir/render_00000.json" 2>/dev/null; then
    extra=()
    [ "$occ" = 1 ] && extra=(--occluders 1)
    "$T" render "$V/mbt/cube.cao" --camera "$CAMERA" -o "$dir" --views "$views" --distance 0.4:0.8 \
      --clutter --texture --seed "$seed" "${extra[@]}" --format pgm >/dev/null
  fi
  row=$("$T" eval --model "$MODEL" --camera "$CAMERA" --truth "$dir/poses.txt" "$dir"/render_*.pgm \
    --budget-ms 0 --verify-truth --json ${EVAL_ARGS:-} | tee "$dir/eval.json" | python3 -c '
import json, sys
d = json.load(sys.stdin)
v = d["verify_truth"]
g0 = v["by_faint_edges"][0]
f = lambda x: "n/a" if x is None else "%.2f" % x  # null: no correct match to take it of
print(d["correct"], d["graded"], v["verified"], v["misses_search"], v["misses_verifier"],
      g0["correct"], g0["graded"], f(d["rotation_deg_median"]), f(d["translation_pct_median"]))')
  read -r c g vt ms mv c0 g0 rot tr <<<"$row"
  printf '| %s | %s | %s | %s | %s | %s / %s | %s | %s / %s | %s / %s | %s deg | %s %% |\n' "$name" \
    "$seed" "$views" "$([ "$occ" = 1 ] && echo yes || echo no)" "$kind" "$c" "$g" "$vt" "$ms" "$mv" \
    "$c0" "$g0" "$rot" "$tr"
  correct[$kind]=$((${correct[$kind]:-0} + c))
  total[$kind]=$((${total[$kind]:-0} + g))
  at_truth[$kind]=$((${at_truth[$kind]:-0} + vt))
  clear_correct[$kind]=$((${clear_correct[$kind]:-0} + c0))
  clear_total[$kind]=$((${clear_total[$kind]:-0} + g0))
done <<<"$SUITES"
for kind in tuned held-out fresh; do
  python3 -c "import sys; c, t, v, c0, t0 = map(int, sys.argv[2:7]); print(f'{sys.argv[1]}: {c} / {t} ({100 * c / t:.1f}%); the true pose verifies on {v} ({100 * v / t:.1f}%); no faint edge: {c0} / {t0} ({100 * c0 / max(t0, 1):.1f}%)')" \
    "$kind" "${correct[$kind]}" "${total[$kind]}" "${at_truth[$kind]}" "${clear_correct[$kind]}" \
    "${clear_total[$kind]}"
done
echo
echo "By the scene's contrast (tools/scene-contrast.py: each render's weakest visible edge, its grey"
echo "step before occluders, blur and noise, from the ground truth; the renderer's noise is about 2.8):"
declare -A dirs
while read -r name seed views occ kind; do
  dirs[$kind]+="${dirs[$kind]:+,}$OUT/$name"
done <<<"$SUITES"
python3 tools/scene-contrast.py "tuned=${dirs[tuned]}" "held-out=${dirs[held-out]}" "fresh=${dirs[fresh]}"
