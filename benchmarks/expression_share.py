"""How much of the tables' displacement each preset applies on each dev face (issue 13).

Run: ``.venv/bin/python benchmarks/expression_share.py [--mode triangles|smooth]
[--paper] [--intensity 1] [--faces DIR]`` (``--paper``: the paper's triangles,
``WarpParams.fade = 0``; default: the faded field).

For each dev face (``../shared/dev_faces/*.ibug68.json``: the 68 points dlib found; the
synthetic easy faces' true points when that folder is absent) and each preset of Table 5
(happy, sad, angry, tired) it prints

``limits``  the share of the tables' displacement :func:`facegen.generate` applies with
            ``clamp=True`` (the safety limits FROWN_KEEP_GAP, LIP_KEEP, CHEEK_KEEP,
            CHIN_KEEP, LID_KEEP of :mod:`facegen.deformation.expressions`, then the fold clamp);
``folds``   the share applied with the limits off and only the fold clamp (what the mesh
            itself allows: the most any limit could leave), but for the lids and lips,
            which still stop short of turning inside out (:data:`ORGAN_FOLDS`);
``ok``      whether ``limits >= min(0.9, folds)`` (the target: 0.9 wherever no fold forces
            less);
``seam``    the band measure of the generated image
            (:func:`facegen.deformation.measures.outline_seam`: the 95th percentile of
            |after - before| in the 1-px band inside the changed pixels; a smooth fade ~2,
            the target <= 4);
``most cut``  the three points shortened most by the limits (their share).

The share is the applied displacement projected on the table's, summed over the points,
over the sum of the table's lengths (:func:`facegen.deformation.generate.applied_share`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

import facegen
from facegen.deformation.expressions import Expression, get_expression
from facegen.deformation.measures import outline_seam

REPO = Path(__file__).resolve().parent.parent
DEV = REPO.parent / "shared" / "dev_faces"
PRESETS = ("happy", "sad", "angry", "tired")


#: the limits that stop an organ turning inside out (a lid past the line of its eye's
#: corners, LID_KEEP; a lip past the mouth's centre, LIP_KEEP): real folds of the face, which
#: the ``folds`` column keeps; the others (the brow gap, the contour, the chin) are margins
ORGAN_FOLDS = ("mouth_center", "eye_{s}_inner,eye_{s}_outer")


def without_limits(expr: Expression) -> Expression:
    """The same expression with every safety limit of its moves turned off but those that
    stop an organ turning inside out (:data:`ORGAN_FOLDS`)."""
    moves = tuple(m if m.keep_from in ORGAN_FOLDS and m.keep_gap is None
                  else dataclasses.replace(m, keep_gap=None, keep_from=None, keep=0.0)
                  for m in expr.moves)
    parts = tuple((without_limits(p), w) for p, w in expr.parts)
    return dataclasses.replace(expr, moves=moves, parts=parts)


def faces(folder: Path):
    """(name, image shape, points) of the dev faces, or of 12 synthetic easy faces."""
    if folder.exists():
        for ref in sorted(folder.glob("*.ibug68.json")):
            d = json.loads(ref.read_text())
            img = facegen.load_image(ref.with_name(ref.name.replace(".ibug68.json", ".jpg")))
            yield ref.name.split(".")[0], img, np.asarray(d["points68"], float)
        return
    from facegen.tools.synthetic import load_set

    for f in list(load_set("easy"))[:12]:
        yield f.name, f.image, f.points


def table(folder: Path = DEV, *, mode: str = "smooth", intensity: float = 1.0,
          paper: bool = False):
    """Rows (face, preset, limits share, folds share, most-cut points, seam)."""
    params = facegen.Params().replace(warp={"mode": mode, **({"fade": 0.0} if paper else {})})
    rows = []
    for name, img, pts in faces(folder):
        for preset in PRESETS:
            e = get_expression(preset)
            r = facegen.generate(img, pts, e, intensity=intensity, clamp=True, params=params)
            free = facegen.generate(img, pts, without_limits(e), intensity=intensity,
                                    clamp=True, params=params)
            cut = sorted(r.applied.items(), key=lambda kv: kv[1])[:3]
            rows.append((name, preset, r.share, free.share,
                         [(n, f) for n, f in cut if f < 0.995], outline_seam(img, r.image)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", default="smooth", choices=("triangles", "smooth"))
    ap.add_argument("--paper", action="store_true", help="the paper's triangles (fade=0)")
    ap.add_argument("--intensity", type=float, default=1.0)
    ap.add_argument("--faces", type=Path, default=DEV)
    args = ap.parse_args(argv)
    rows = table(args.faces, mode=args.mode, intensity=args.intensity, paper=args.paper)
    print(f"mode {args.mode}{' (paper triangles)' if args.paper else ''}, intensity "
          f"{args.intensity:g}; faces: "
          f"{args.faces if args.faces.exists() else 'synthetic easy (no dev faces)'}")
    print(f"{'face':<12} {'preset':<6} {'limits':>6} {'folds':>6} {'ok':>3} {'seam':>5}  "
          "most cut")
    bad = 0
    for name, preset, lim, free, cut, seam in rows:
        ok = lim >= min(0.9, free) - 1e-3
        bad += not ok
        print(f"{name:<12} {preset:<6} {lim:>6.2f} {free:>6.2f} {'yes' if ok else 'NO':>3} "
              f"{seam:>5.1f}  " + ", ".join(f"{n} {f:.2f}" for n, f in cut))
    for preset in PRESETS:
        v = [lim for _, p, lim, _, _, _ in rows if p == preset]
        sm = [sm for _, p, _, _, _, sm in rows if p == preset]
        print(f"{preset:<6} limits share: min {min(v):.2f}, median {np.median(v):.2f}; seam: "
              f"median {np.median(sm):.1f}, max {max(sm):.1f}")
    print(f"{len(rows) - bad} of {len(rows)} rows meet limits >= min(0.9, folds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
