#!/usr/bin/env python3
"""Frames without the ViSP cube, resized to the cube camera's 640x480, for false-accept checks.

Reads PGM frames of other scenes from visp-images-data (GPL-2; read from /usr/share, never copied
into the repository) and writes bilinearly resized copies to OUT_DIR (default out/negatives):
every 10th frame of mire-2 (a calibration target), the line and ellipse-1 tracking sequences, and
the Klimt, circle and ellipse images. Pure Python (no NumPy), about 1 s per frame.

    tools/make-negatives.py [OUT_DIR]
    build/release/tools/tribors eval ... --negatives OUT_DIR/*.pgm
"""
import glob
import os
import sys

VISP = "/usr/share/visp-images-data/ViSP-images"
W, H = 640, 480


def read_pgm(path):
    data = open(path, "rb").read()
    fields, i = [], 0
    while len(fields) < 4:
        while data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b"#":
            while data[i:i + 1] not in (b"\n", b""):
                i += 1
            continue
        j = i
        while j < len(data) and not data[j:j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    if fields[0] != b"P5" or int(fields[3]) != 255:
        raise SystemExit(f"{path}: expected an 8-bit binary PGM (P5, maxval 255)")
    w, h = int(fields[1]), int(fields[2])
    pixels = data[i + 1:i + 1 + w * h]
    if len(pixels) != w * h:
        raise SystemExit(f"{path}: {len(pixels)} pixel bytes, expected {w * h}")
    return w, h, pixels


def resize(w, h, px):
    out = bytearray(W * H)
    xs = []
    for x in range(W):
        fx = (x + 0.5) * w / W - 0.5
        x0 = max(0, min(w - 1, int(fx)))
        xs.append((x0, min(w - 1, x0 + 1), min(1.0, max(0.0, fx - x0))))
    for y in range(H):
        fy = (y + 0.5) * h / H - 0.5
        y0 = max(0, min(h - 1, int(fy)))
        y1, ay = min(h - 1, y0 + 1), min(1.0, max(0.0, fy - y0))
        r0, r1 = y0 * w, y1 * w
        for x, (x0, x1, ax) in enumerate(xs):
            top = px[r0 + x0] * (1 - ax) + px[r0 + x1] * ax
            bottom = px[r1 + x0] * (1 - ax) + px[r1 + x1] * ax
            out[y * W + x] = int(top * (1 - ay) + bottom * ay + 0.5)
    return bytes(out)


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else "out/negatives"
    os.makedirs(out_dir, exist_ok=True)
    sources = sorted(glob.glob(f"{VISP}/mire-2/*.pgm"))[::10]
    for pattern in ("line/*.pgm", "ellipse-1/*.pgm", "Klimt/Klimt.pgm", "circle/circle.pgm",
                    "ellipse/ellipse.pgm"):
        sources += sorted(glob.glob(f"{VISP}/{pattern}"))
    if not sources:
        raise SystemExit(f"no frames under {VISP} (apt-get install visp-images-data)")
    for src in sources:
        name = os.path.relpath(src, VISP).replace("/", "_")
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(b"P5\n%d %d\n255\n" % (W, H) + resize(*read_pgm(src)))
    print(f"{len(sources)} frames -> {out_dir}")


if __name__ == "__main__":
    main()
