#!/usr/bin/env bash
# The main job on the bundled data, from a fresh Debian 12 machine: installs the dependencies,
# builds tribors and tribors-cell (Release), and runs the cell as it runs in production, on a
# replay of the real ViSP cube sequence (visp-images-data):
#   1. compiles the cube model from its CAD file on renders only (tribors train, ~3 s);
#   2. records the 186 real frames 0-185 into a replay file (tribors capture);
#   3. starts tribors-cell with config/demo.toml (Modbus TCP on 127.0.0.1:1502, overlays on);
#   4. a PLC stand-in (tools/plc/tribors_plc.py, python3-pymodbus) runs the trigger handshake for
#      every frame and prints each result; the cell is stopped with SIGTERM at the end.
# Also renders the bundled sample part (config/parts/bracket.cao) and extracts its lines
# (overlay*.png; the README's picture is a detect overlay of that part, not made here). Everything
# is written to out/demo/.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup-debian.sh
cmake --preset release -G Ninja >/dev/null
cmake --build --preset release -j "$(nproc)" --target tribors tribors-cell
T=build/release/tools/tribors
CELL=build/release/firmware/tribors-cell
OUT=out/demo
V=/usr/share/visp-images-data/ViSP-images
mkdir -p "$OUT"

echo "== the bundled sample part: render and line segments"
$T render config/parts/bracket.cao --camera tests/data/visp-cube/camera.yaml -o "$OUT" \
  --views 4 --seed 1 --clutter --texture --format png >/dev/null
$T lines --json "$OUT"/render_0000[0-3].png --overlay "$OUT/overlay.png" > "$OUT/lines.jsonl"
echo "   overlays: $OUT/overlay*.png"

echo "== compile the cube model from CAD (renders only)"
if [ ! -f "$OUT/cube.trbm" ]; then
  $T train "$V/mbt/cube.cao" -o "$OUT/cube.trbm" --camera tests/data/visp-cube/camera.yaml \
    --distance 0.4:0.8
fi
$T model info "$OUT/cube.trbm" | head -4

echo "== record the real cube sequence (frames 0-185) for replay"
$T capture --camera "images:$V/mbt/cube/image%04d.pgm?loop=0" --frames 186 \
  -o "$OUT/cube.trrec" --quiet
$T recording info "$OUT/cube.trrec" | head -3

echo "== tribors-cell on the replay, Modbus on 127.0.0.1:1502, PLC stand-in triggering"
rm -rf "$OUT/cell-overlays"
$CELL --config config/demo.toml --check
$CELL --config config/demo.toml 2> "$OUT/cell.log" > "$OUT/cell-results.log" &
CELL_PID=$!
trap 'kill $CELL_PID 2>/dev/null || true' EXIT
for _ in $(seq 100); do
  # A cell that ended (a port already taken): stop here, not talk to whatever holds the port.
  kill -0 $CELL_PID 2>/dev/null || { echo "demo: tribors-cell ended; see $OUT/cell.log" >&2; cat "$OUT/cell.log" >&2; exit 1; }
  (exec 3<>/dev/tcp/127.0.0.1/1502) 2>/dev/null && break
  sleep 0.05
done
/usr/bin/python3 tools/plc/tribors_plc.py --port 1502 --until-end | tee "$OUT/plc.log"
kill -TERM $CELL_PID
wait $CELL_PID
trap - EXIT
echo "== done: results $OUT/plc.log, cell log $OUT/cell.log, overlays $OUT/cell-overlays/"
