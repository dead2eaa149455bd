#!/usr/bin/env python3
"""Share of renders recognized, by how much contrast the scene gives the part's edges.

    tools/scene-contrast.py [--json | --misses G] KIND=SUITE_DIR[,SUITE_DIR...] ...

Each SUITE_DIR holds `tribors render` output (render_NNNNN.json with a "contrast" per visible
edge piece: its median grey step in the scene before occluders, blur and noise, and
"coincident": whether the verifier folds it into a longer piece of another edge, core
MarkCoincident()) and eval.json, the `tribors eval --json` output on its images. A render's
scene contrast is the lowest contrast of its visible edges, counted as the verifier counts them:
pieces of at least 10 px, not flat, not coincident (a face seen edge-on shows one image edge),
the longest piece of each edge. Since the
ground truth leaves out what an occluder covers and the contrast is measured without it, an
occluded render keeps the contrast its lighting gives the edges that show.

Prints one row per threshold: the renders whose scene contrast reaches it, and how many of them
`tribors eval` graded correct, per KIND. `--misses G` instead lists each render of scene
contrast G or more that was not graded correct: what the search gave (status, largest vertex
error), and what the verifier gives started at the reference pose (`eval --verify-truth`: status,
whether within 5 px, the pose's vertex sigma in px). Exit 2 with a one-line message on a missing
or malformed file or option.
"""
import json
import math
import os
import sys

THRESHOLDS = [0, 3, 5, 8, 10, 12, 14, 15, 20]
MIN_PIECE_PX = 10.0       # EdgeMatchOptions: shortest edge piece counted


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


def scene_contrast(gt, path):
    """Lowest contrast of the counted edges; None when no edge counts."""
    pieces = gt.get("edges")
    if not isinstance(pieces, list):
        fail(f"{path}: no \"edges\" list (not `tribors render` ground truth)")
    longest = {}
    for p in pieces:
        for key in ("contrast", "coincident"):
            if key not in p:
                fail(f"{path}: edge {p.get('edge')}: no \"{key}\" (rendered before it was "
                     "written: render the suite again)")
        if p.get("kind") == "flat" or p["coincident"] or length(p) < MIN_PIECE_PX:
            continue
        if p["contrast"] is None:
            continue
        e = p["edge"]
        if e not in longest or length(p) > length(longest[e]):
            longest[e] = p
    return min((p["contrast"] for p in longest.values()), default=None)


def parse_misses(argv):
    """(threshold or None, the other arguments) from a `--misses G` among argv."""
    if "--misses" not in argv:
        return None, argv
    i = argv.index("--misses")
    if i + 1 >= len(argv):
        fail("--misses: expected a grey-level step after it")
    try:
        g = float(argv[i + 1])
    except ValueError:
        g = math.nan
    if not (math.isfinite(g) and g >= 0):
        fail(f"--misses: got '{argv[i + 1]}', expected a grey-level step >= 0")
    return g, argv[:i] + argv[i + 2:]


def miss_line(d, fr, m):
    at = fr.get("at_truth") or {}
    err = fr.get("max_reprojection_px")
    sigma = at.get("vertex_sigma_px")
    return (f"{d} frame {fr.get('frame')}: scene contrast {m:.1f}; search "
            f"{fr.get('status')} {fr.get('reason') or ''}".rstrip()
            + (f" {err:.1f} px off" if isinstance(err, (int, float)) else "")
            + f"; from the true pose {at.get('status', 'not verified (no --verify-truth)')}"
            + (" within 5 px" if at.get("correct") else "")
            + (f", vertex sigma {sigma:.2f} px" if isinstance(sigma, (int, float)) else ""))


def main(argv):
    misses, argv = parse_misses(argv)
    as_json = "--json" in argv
    args = [a for a in argv if a != "--json"]
    if not args or any("=" not in a for a in args) or (as_json and misses is not None):
        fail("usage: tools/scene-contrast.py [--json | --misses G] KIND=SUITE_DIR[,SUITE_DIR...] ...")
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
                if misses is not None and m is not None and m >= misses and not fr.get("correct"):
                    print(f"{kind}: " + miss_line(d, fr, m))
                for t in THRESHOLDS:
                    if m is not None and m >= t:
                        c[t][0] += bool(fr.get("correct"))
                        c[t][1] += 1
    kinds = list(dict.fromkeys(kinds))
    if misses is not None:
        return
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
