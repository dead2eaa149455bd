#!/usr/bin/env bash
# Regenerates the seed corpora tests/fuzz/corpus/<target>/ from the repository's own data and
# the `tribors` command: small valid inputs of every format plus a few hostile ones. The result
# is committed (a few hundred KB in all); re-run it when a file format changes. Nothing of the
# GPL visp-images-data is copied: frames and renders here are synthetic (the bundled bracket).
# Usage: tests/fuzz/make-corpus.sh [path/to/tribors]   (default build/release/tools/tribors)
set -euo pipefail
cd "$(dirname "$0")/../.."
T=$(realpath "${1:-build/release/tools/tribors}")
C=tests/fuzz/corpus
CAM=tests/data/visp-cube/camera.yaml
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
rm -rf "$C"
mkdir -p "$C"/{model,recording,pgm,cell_config,cad_cao,cad_stl,cad_obj,cad_ply,calibration,feature_log,poses,modbus}

# model: the bracket trained on a few renders (1 view class), and damaged copies.
"$T" train config/parts/bracket.cao -o "$C/model/bracket.trbm" --camera "$CAM" --views 20 \
  --renders 4 --azimuth 0:60 --elevation 20:50 --threads 1 --seed 1 -q
head -c 64 "$C/model/bracket.trbm" >"$C/model/header_only.trbm"
head -c 1000 "$C/model/bracket.trbm" >"$C/model/truncated.trbm"

# recording: two 16x12 frames from PGM files through `tribors capture`, its grey16 twin, cut ones.
python3 - "$work" <<'PY'
import os, sys
w, h = 16, 12
d = os.path.join(sys.argv[1], "img8")
os.makedirs(d)
for f in range(2):
    body = bytes((x * 7 + y * 13 + f * 31) % 256 for y in range(h) for x in range(w))
    with open(os.path.join(d, f"frame{f}.pgm"), "wb") as out:
        out.write(b"P5\n%d %d\n255\n" % (w, h) + body)
PY
"$T" capture --camera "images:$work/img8" --frames 2 -o "$C/recording/grey8.trrec" -q
# The images: source delivers 8 bits; the 16-bit variant is the same recording rewritten as grey16
# (recording.hpp layout: pixel format at byte 24, sizes at 28 and 32, header CRC at 244).
python3 - "$C/recording/grey8.trrec" "$C/recording/grey16.trrec" <<'PY'
import struct, sys, zlib
src = open(sys.argv[1], "rb").read()
h = bytearray(src[:256])
w, hgt, _, fb, rb = struct.unpack_from("<5I", h, 16)
n = (len(src) - 256) // rb
fb16 = 2 * fb
rb16 = 32 + (fb16 + 7) // 8 * 8
struct.pack_into("<3I", h, 24, 2, fb16, rb16)
struct.pack_into("<I", h, 244, zlib.crc32(bytes(h[:244])))
out = bytes(h)
for i in range(n):
    rec = src[256 + i * rb:256 + (i + 1) * rb]
    px = rec[32:32 + fb]
    payload = b"".join(struct.pack("<H", p * 257) for p in px)
    fh = bytearray(rec[:32])
    struct.pack_into("<I", fh, 4, fb16)
    struct.pack_into("<I", fh, 24, zlib.crc32(payload))
    struct.pack_into("<I", fh, 28, zlib.crc32(bytes(fh[:28])))
    out += bytes(fh) + payload + b"\0" * (rb16 - 32 - fb16)
open(sys.argv[2], "wb").write(out)
PY
size=$(stat -c %s "$C/recording/grey8.trrec")
head -c $((size - 20)) "$C/recording/grey8.trrec" >"$C/recording/cut_last_frame.trrec"
head -c 256 "$C/recording/grey8.trrec" >"$C/recording/header_only.trrec"

# pgm: the frames above, a 16-bit one with comments, bad ones.
cp "$work/img8/frame0.pgm" "$C/pgm/grey8.pgm"
python3 - "$C/pgm" <<'PY'
import struct, sys
d = sys.argv[1]
px = b"".join(struct.pack(">H", (x * 4099 + y * 257) % 65536) for y in range(6) for x in range(8))
open(f"{d}/grey16_comments.pgm", "wb").write(b"P5 # sixteen bits\n8 # width\n6\n65535\n" + px)
open(f"{d}/maxval_1023.pgm", "wb").write(b"P5\n8 6\n1023\n" + px)
open(f"{d}/trailing_bytes.pgm", "wb").write(b"P5\n4 2\n255\n" + bytes(8) + b"\n")
open(f"{d}/ascii_p2.pgm", "wb").write(b"P2\n2 2\n255\n0 1\n2 3\n")
PY

# cell_config: the commented example configs, and a few bad ones.
cp config/demo.toml config/cell-gige.toml config/cell-v4l2.toml "$C/cell_config/"
printf '[camera]\nuri = "replay:x.trrec"\n[calibration]\nfile = "c.yaml"\n[model]\nfiles = ["m.trbm"]\n' \
  >"$C/cell_config/minimal.toml"
printf '[camera]\nuri = "replay:x.trrec?pace=fast&loop=1"\nexposure_us = 1e400\n[bogus]\nx = 1\n' \
  >"$C/cell_config/bad_values.toml"
printf 'a = [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[1]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]\nb = { c = { d = { e = "\\u00e9" } } }\n' \
  >"$C/cell_config/nested.toml"

# cad_cao: the bundled bracket, the test files (good and bad), and one with every record kind.
cp config/parts/bracket.cao "$C/cad_cao/"
cp tests/data/cad/*.cao "$C/cad_cao/"
cat >"$C/cad_cao/all_records.cao" <<'CAO'
V1
# points, lines, faces from lines, faces from points, a cylinder and a circle
5
0 0 0
0.1 0 0
0 0.1 0
0 0 0.1
0.05 0.05 0.05
6
0 1 name=e0
1 2
2 0
0 3
1 3
2 3
2
3 0 1 2 name=bottom
3 0 4 3
2
3 0 1 3
3 1 2 3 name=side
1
0 3 0.01
1
0.02 4 0 1
CAO
cat >"$C/cad_cao/load.cao" <<'CAO'
V1
load("bracket.cao", t=[0.1; 0; 0], tu=[0; 0; 90deg])
0
0
0
0
CAO

# cad_stl / cad_obj / cad_ply: a unit cube in every variant, and the test files.
python3 - "$C" <<'PY'
import struct, sys
C = sys.argv[1]
V = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
Q = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
T = [t for a, b, c, d in Q for t in ((a, b, c), (a, c, d))]
def normal(t):
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = (V[i] for i in t)
    u, v = (bx - ax, by - ay, bz - az), (cx - ax, cy - ay, cz - az)
    return (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
with open(f"{C}/cad_stl/cube_ascii.stl", "w") as f:
    f.write("solid cube\n")
    for t in T:
        f.write("  facet normal %g %g %g\n    outer loop\n" % normal(t))
        for i in t:
            f.write("      vertex %g %g %g\n" % V[i])
        f.write("    endloop\n  endfacet\n")
    f.write("endsolid cube\n")
with open(f"{C}/cad_stl/cube_binary.stl", "wb") as f:
    f.write(b"solid binary cube".ljust(80, b" ") + struct.pack("<I", len(T)))
    for t in T:
        f.write(struct.pack("<3f", *normal(t)))
        for i in t:
            f.write(struct.pack("<3f", *V[i]))
        f.write(b"\0\0")
with open(f"{C}/cad_obj/cube.obj", "w") as f:
    f.write("# cube\no cube\n")
    for v in V:
        f.write("v %g %g %g\n" % v)
    f.write("vt 0 0\nvn 0 0 1\ng sides\ns off\n")
    f.write("f 1 3 4 2\nf 5/1 6/1 8/1 7/1\nf 1//1 2//1 6//1 5//1\nf 3/1/1 7/1/1 8/1/1 4/1/1\n")
    f.write("f -8 -4 -2 -6\nf 2 4 8\nf 2 8 6\n")
def ply(fmt, pack):
    head = ("ply\nformat %s 1.0\ncomment cube\nelement vertex 8\nproperty float x\n"
            "property float y\nproperty float z\nelement face 6\n"
            "property list uchar int vertex_indices\nend_header\n" % fmt).encode()
    return head + pack
body = "".join("%g %g %g\n" % v for v in V) + "".join("4 %d %d %d %d\n" % q for q in Q)
open(f"{C}/cad_ply/cube_ascii.ply", "wb").write(ply("ascii", body.encode()))
for fmt, e in (("binary_little_endian", "<"), ("binary_big_endian", ">")):
    b = b"".join(struct.pack(e + "3f", *v) for v in V)
    b += b"".join(struct.pack(e + "B4i", 4, *q) for q in Q)
    open(f"{C}/cad_ply/cube_{fmt}.ply", "wb").write(ply(fmt, b))
PY
cp tests/data/cad/*.stl "$C/cad_stl/"
cp tests/data/cad/*.obj "$C/cad_obj/"
cp tests/data/cad/*.ply "$C/cad_ply/"

# calibration: calibration_fuzz.cpp's encoding of documents (the target writes the YAML/XML).
python3 - "$C/calibration" <<'PY'
import struct, sys
d = sys.argv[1]
W, H, MAT, DIST, OTHER = range(5)
def i32(key, v): return bytes([key, 0]) + struct.pack("<i", v)
def real(key, v): return bytes([key, 1]) + struct.pack("<d", v)
def mat(key, rows, cols, values, dt=0, delta=2):
    return bytes([key, 5, rows, cols, dt, delta]) + b"".join(struct.pack("<d", v) for v in values)
K = [547.7, 0, 320, 0, 547.7, 240, 0, 0, 1]
D = [-0.21, 0.08, 0.001, -0.0007, -0.015]
good = i32(W, 640) + i32(H, 480) + mat(MAT, 3, 3, K) + mat(DIST, 1, 5, D) + b"\x05"
seeds = {
    "yaml": b"\x00" + good,
    "xml": b"\x01" + good,
    "top_level_sequence": b"\x06" + good,
    "four_coefficients_column": b"\x00" + i32(W, 640) + i32(H, 480) + mat(MAT, 3, 3, K)
        + mat(DIST, 4, 1, D[:4]) + b"\x05",
    "no_distortion_float_matrix": b"\x00" + i32(W, 640) + i32(H, 480) + mat(MAT, 3, 3, K, dt=1),
    "eight_coefficients": b"\x00" + i32(W, 640) + i32(H, 480) + mat(MAT, 3, 3, K)
        + mat(DIST, 1, 8, D + [0, 0.5, 0]),
    "bad_values": b"\x00" + real(W, 640.5) + i32(H, -1) + mat(MAT, 3, 3, [float("nan")] + K[1:])
        + mat(DIST, 1, 5, D, delta=0) + bytes([OTHER, 2]),
    "skew_three_channels": b"\x01" + i32(W, 640) + i32(H, 480)
        + mat(MAT, 3, 3, [547.7, 1.5, 320, 0, 547.7, 240, 0, 0, 1]) + mat(DIST, 1, 5, D * 3, dt=4),
}
for name, data in seeds.items():
    open(f"{d}/{name}.bin", "wb").write(data)
PY
# ... and raw files (byte 0 = 0x80): every test calibration, good or bad, as it is.
for f in tests/data/calib/* tests/data/visp-cube/camera.yaml; do
  { printf '\x80'; cat "$f"; } >"$C/calibration/raw_$(basename "${f%.*}")_${f##*.}.bin"
done

# feature_log: `tribors detect --features` on renders of the bracket with its model; cut copy.
"$T" render config/parts/bracket.cao --camera "$CAM" -o "$work/render" --views 3 --azimuth 10:50 \
  --elevation 25:45 --distance 0.16:0.2 --seed 3 --format pgm >/dev/null
"$T" detect --model "$C/model/bracket.trbm" --camera "$CAM" --budget-ms 0 \
  --features "$C/feature_log/bracket.trfl" "$work"/render/*.pgm >/dev/null || true
size=$(stat -c %s "$C/feature_log/bracket.trfl")
if [ "$size" -le 128 ]; then
  echo "make-corpus: no render of the bracket matched; the feature log has no record" >&2
  exit 1
fi
head -c $((size - 100)) "$C/feature_log/bracket.trfl" >"$C/feature_log/cut.trfl"
head -c 128 "$C/feature_log/bracket.trfl" >"$C/feature_log/header_only.trfl"

# poses: what `render` writes (frame numbers), lines without them and comments, and bad lines.
"$T" render config/parts/bracket.cao --camera "$CAM" -o "$work/poses" --views 3 --seed 5 \
  --format pgm >/dev/null
cp "$work/poses/poses.txt" "$C/poses/frames.txt"
printf '0 0 1 0 0 0\n\n  0.1 0.2 1.5   0 3.14159 0  # trailing comment\n' >"$C/poses/plain.txt"
printf '4 0 0 1 0 0 0\n4 0 0 2 0 0 0\n0 0 1 1e200 1e200 0\n1.5 0 0 1 0 0 0\n0 0 nan 0 0 0\n' \
  >"$C/poses/bad.txt"

# modbus: option byte + 7 float32 published values (modbus_fuzz.cpp), then a client's stream.
python3 - "$C/modbus" <<'PY'
import struct, sys
d = sys.argv[1]
def adu(tid, pdu, unit=255, proto=0):
    return struct.pack(">HHHB", tid, proto, len(pdu) + 1, unit) + pdu
prefix = lambda opt, vals: bytes([opt]) + struct.pack("<7f", *vals)
pose = (12.5, -3.25, 560.0, -59.8, -36.6, -132.7, 0.72)
read_in = adu(1, struct.pack(">BHH", 4, 0, 46))
read_hold = adu(2, struct.pack(">BHH", 3, 0, 2))
mirror = adu(3, struct.pack(">BHH", 3, 100, 46))
trigger = adu(4, struct.pack(">BHH", 6, 0, 3))
ack = adu(5, struct.pack(">BHHBHH", 16, 0, 2, 4, 5, 1))
wr_rd = adu(6, struct.pack(">BHHHHBH", 23, 0, 10, 0, 1, 2, 1))
seeds = {
    "handshake": prefix(0, pose) + read_hold + trigger + read_in + ack + mirror,
    "low_first_pipelined": prefix(1 | 8 * 5, pose) + read_in * 3 + wr_rd,
    "exceptions": prefix(2, (float("nan"), float("inf"), -1e30, 0, 0, 0, 2.0))
        + adu(7, b"\x2b\x0e\x01\x00") + adu(8, struct.pack(">BHH", 3, 199, 2))
        + adu(9, struct.pack(">BHH", 6, 100, 1)) + adu(10, struct.pack(">BHH", 6, 0, 0x10))
        + adu(11, struct.pack(">BHH", 6, 1, 9)) + adu(12, struct.pack(">BHH", 4, 0, 0))
        + adu(13, struct.pack(">BHH", 4, 0, 1), unit=17),
    "malformed_protocol": prefix(0, pose) + read_in + adu(14, struct.pack(">BHH", 4, 0, 1), proto=1),
    "partial": prefix(8 * 31, pose) + read_in + read_in[:5],
}
for name, data in seeds.items():
    open(f"{d}/{name}.bin", "wb").write(data)
PY
# ... and raw files (byte 0 = 0x80): every test calibration, good or bad, as it is.
for f in tests/data/calib/* tests/data/visp-cube/camera.yaml; do
  { printf '\x80'; cat "$f"; } >"$C/calibration/raw_$(basename "${f%.*}")_${f##*.}.bin"
done

du -sh "$C"
for d in "$C"/*/; do printf '%-14s %3d files %6d bytes\n' "$(basename "$d")" "$(ls "$d" | wc -l)" "$(cat "$d"/* | wc -c)"; done
