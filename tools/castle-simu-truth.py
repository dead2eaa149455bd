#!/usr/bin/env python3
"""Reference poses and calibration of ViSP's mbt-depth/Castle-simu images, for `tribors eval`.

The 40 images (Images/Image_0001..0040.pgm) are the chateau rendered by another renderer than
tribors' own; CameraPose/Camera_NNN.txt holds each one's 4x4 camera-from-model matrix (metres).
Writes OUT_DIR/poses.txt (frame tx ty tz rx ry rz, the format of tests/data/visp-cube/
reference_poses.txt, frame = the image's number) and OUT_DIR/camera.yaml (fx = fy = 700, cx =
320, cy = 240, 640 x 480, no distortion; tools/eval/line_recall.cpp CastleSimuCamera()). Reads
visp-images-data (GPL-2) from /usr/share, copies nothing into the repository. Pure Python.

    tools/castle-simu-truth.py [OUT_DIR]          (default out/castle-simu)
"""
import math
import os
import sys

ROOT = "/usr/share/visp-images-data/ViSP-images/mbt-depth/Castle-simu"

CAMERA = """%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 700., 0., 320., 0., 700., 240., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
"""


def rvec(r):
    """Axis-angle vector of a rotation matrix (list of rows)."""
    c = max(-1.0, min(1.0, (r[0][0] + r[1][1] + r[2][2] - 1) / 2))
    th = math.acos(c)
    if th < 1e-12:
        return (0.0, 0.0, 0.0)
    if math.pi - th < 1e-6:  # near a half turn: the axis from the diagonal
        ax = [math.sqrt(max(0.0, (r[i][i] + 1) / 2)) for i in range(3)]
        k = max(range(3), key=lambda i: ax[i])
        for i in range(3):
            if i != k and r[k][i] + r[i][k] < 0:
                ax[i] = -ax[i]
        return tuple(th * a for a in ax)
    s = 2 * math.sin(th)
    return (th * (r[2][1] - r[1][2]) / s, th * (r[0][2] - r[2][0]) / s,
            th * (r[1][0] - r[0][1]) / s)


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "out/castle-simu"
    if not os.path.isdir(ROOT):
        sys.exit(f"castle-simu-truth: {ROOT}: missing (apt-get install visp-images-data)")
    os.makedirs(out, exist_ok=True)
    lines = ["# frame tx ty tz rx ry rz: camera-from-model (metres, axis-angle radians), from "
             "mbt-depth/Castle-simu/CameraPose/Camera_NNN.txt"]
    for i in range(1, 41):
        path = f"{ROOT}/CameraPose/Camera_{i:03d}.txt"
        try:
            rows = [[float(v) for v in l.split()] for l in open(path) if l.strip()]
        except (OSError, ValueError) as e:
            sys.exit(f"castle-simu-truth: {path}: {e}")
        if len(rows) != 4 or any(len(r) != 4 for r in rows):
            sys.exit(f"castle-simu-truth: {path}: expected a 4x4 matrix, got {len(rows)} rows")
        r = [row[:3] for row in rows[:3]]
        t = [row[3] for row in rows[:3]]
        lines.append("%d %.12g %.12g %.12g %.12g %.12g %.12g" % (i, *t, *rvec(r)))
    with open(os.path.join(out, "poses.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(out, "camera.yaml"), "w") as f:
        f.write(CAMERA)
    print(f"40 poses and the camera -> {out}/poses.txt, {out}/camera.yaml")


if __name__ == "__main__":
    main()
