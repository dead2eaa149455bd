#!/usr/bin/env python3
"""Share of renders recognized, by how much contrast the scene gives the part's edges.

    tools/scene-contrast.py [--json] KIND=SUITE_DIR[,SUITE_DIR...] ...

Each SUITE_DIR holds `tribors render` output (render_NNNNN.json with a "contrast" per visible
edge piece: its median grey step in the scene before occluders, blur and noise) and eval.json,
the `tribors eval --json` output on its images. A render's scene contrast is the lowest
contrast of its visible edges, counted as the verifier counts them: pieces of at least 10 px,
not flat, not lying on a longer piece of another edge (a face seen edge-on: core
MarkCoincident() with the verifier's 3 px / 3 deg), the longest piece of each edge. Since the
ground truth leaves out what an occluder covers and the contrast is measured without it, an
occluded render keeps the contrast its lighting gives the edges that show.

Prints one row per threshold: the renders whose scene contrast reaches it, and how many of them
`tribors eval` graded correct, per KIND. Exit 2 with a one-line message on a missing or
malformed file.
"""
import json
import math
import os
import sys

THRESHOLDS = [0, 3, 5, 8, 10, 12, 15, 20]
MIN_PIECE_PX = 10.0       # RecognizerOptions / EdgeMatchOptions: shortest edge piece counted
COINCIDENT_PX = 3.0       # MarkCoincident() as the verifier calls it
COINCIDENT_DEG = 3.0


def fail(msg):
    print(f"scene-contrast: {msg}", file=sys.stderr)
    sys.exit(2)


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError as e:
        fail(f"{path}: cannot read ({e.strerror})")
    except json.JSONDecodeError as e:
        fail(f"{path}:{e.lineno}: not JSON ({e.msg})")


def length(p):
    return math.hypot(p["p1"][0] - p["p0"][0], p["p1"][1] - p["p0"][1])


def lies_on(p, q):
    """p's end points within COINCIDENT_PX of q's line, nearly parallel, overlapping half of p."""
    lq, lp = length(q), length(p)
    if lq <= 0 or lp <= 0:
        return False
    ux, uy = (q["p1"][0] - q["p0"][0]) / lq, (q["p1"][1] - q["p0"][1]) / lq
    ax, ay = q["p0"]

    def off(x, y):
        return abs((x - ax) * uy - (y - ay) * ux)

    (cx, cy), (dx, dy) = p["p0"], p["p1"]
    if off(cx, cy) > COINCIDENT_PX or off(dx, dy) > COINCIDENT_PX:
        return False
    cos = abs((dx - cx) * ux + (dy - cy) * uy) / lp
    if math.degrees(math.acos(min(1.0, cos))) > COINCIDENT_DEG:
        return False
    t0, t1 = (cx - ax) * ux + (cy - ay) * uy, (dx - ax) * ux + (dy - ay) * uy
    return max(0.0, min(max(t0, t1), lq) - max(min(t0, t1), 0.0)) >= 0.5 * lp


def scene_contrast(gt, path):
    """Lowest contrast of the counted edges; None when no edge counts."""
    pieces = gt.get("edges")
    if not isinstance(pieces, list):
        fail(f"{path}: no \"edges\" list (not `tribors render` ground truth)")
    pieces = [p for p in pieces if p.get("kind") != "flat" and length(p) >= MIN_PIECE_PX]
    longest = {}
    for p in pieces:
        if "contrast" not in p:
            fail(f"{path}: edge {p.get('edge')}: no \"contrast\" (rendered before it was "
                 "written: render the suite again)")
        if p["contrast"] is None:
            continue
        if any(q is not p and q["edge"] != p["edge"] and length(q) > length(p) and lies_on(p, q)
               for q in pieces):
            continue
        e = p["edge"]
        if e not in longest or length(p) > length(longest[e]):
            longest[e] = p
    return min((p["contrast"] for p in longest.values()), default=None)


def main(argv):
    as_json = "--json" in argv
    args = [a for a in argv if a != "--json"]
    if not args or any("=" not in a for a in args):
        fail("usage: tools/scene-contrast.py [--json] KIND=SUITE_DIR[,SUITE_DIR...] ...")
    kinds = []
    counts = {}
    for arg in args:
        kind, dirs = arg.split("=", 1)
        kinds.append(kind)
        c = counts.setdefault(kind, {t: [0, 0] for t in THRESHOLDS})
        for d in dirs.split(","):
            ev_path = os.path.join(d, "eval.json")
            ev = load(ev_path)
            frames = ev.get("per_frame")
            if not isinstance(frames, list):
                fail(f"{ev_path}: no \"per_frame\" list (not `tribors eval --json` output)")
            for fr in frames:
                name = os.path.splitext(os.path.basename(str(fr.get("image"))))[0]
                gt_path = os.path.join(d, name + ".json")
                m = scene_contrast(load(gt_path), gt_path)
                for t in THRESHOLDS:
                    if m is not None and m >= t:
                        c[t][0] += bool(fr.get("correct"))
                        c[t][1] += 1
    kinds = list(dict.fromkeys(kinds))
    if as_json:
        print(json.dumps({k: [{"min_contrast": t, "correct": counts[k][t][0],
                               "graded": counts[k][t][1]} for t in THRESHOLDS] for k in kinds}))
        return
    print("| scene contrast of every visible edge | " + " | ".join(kinds) + " |")
    print("|---|" + "---|" * len(kinds))
    for t in THRESHOLDS:
        cells = []
        for k in kinds:
            ok, n = counts[k][t]
            cells.append(f"{ok:,} / {n:,} ({100 * ok / n:.1f}%)" if n else "-")
        print(f"| >= {t} grey levels | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
