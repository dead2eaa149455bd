#!/usr/bin/env bash
# The main job on the bundled data, from a fresh Debian 12 machine: installs the dependencies,
# builds tribors (Release), renders the bundled sample part (config/parts/bracket.cao) through the
# ViSP cube camera at a few viewpoints with clutter, texture, shadows and noise, extracts line
# segments from the renders and from a real ViSP frame, and writes overlays to out/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup-debian.sh
cmake --preset release -G Ninja >/dev/null
cmake --build --preset release -j "$(nproc)" --target tribors
T=build/release/tools/tribors
OUT=out/demo
mkdir -p "$OUT"

$T cad info config/parts/bracket.cao
$T render config/parts/bracket.cao --camera tests/data/visp-cube/camera.yaml -o "$OUT" \
  --views 4 --seed 1 --clutter --texture --format png
$T lines --json "$OUT"/render_0000[0-3].png --overlay "$OUT/overlay.png" > "$OUT/lines.jsonl"
REAL=/usr/share/visp-images-data/ViSP-images/mbt/cube/image0000.pgm
$T lines --json "$REAL" --overlay "$OUT/overlay_real.png" > "$OUT/lines_real.jsonl"
echo "demo: segments per render (and per real frame), extraction time:"
python3 - "$OUT/lines.jsonl" "$OUT/lines_real.jsonl" <<'PY'
import json, sys
for path in sys.argv[1:]:
    for line in open(path):
        o = json.loads(line)
        print(f"  {o['image']}: {len(o['segments'])} segments in {o['time_ms']:.2f} ms")
PY
echo "demo: overlays in $OUT/ (overlay*.png), ground truth in $OUT/render_*.json"
