"""The error against the face's size: faces scaled down and pasted between two other faces.

Run by hand::

    .venv/bin/python benchmarks/bench_small_faces.py                 # 20-120 px, all sources
    .venv/bin/python benchmarks/bench_small_faces.py --sizes 30 60 --mode classic

Each face of the synthetic easy and hard sets and of the dev photos (../shared/dev_faces, when
present) is scaled so that its outer eye corners lie N px apart and pasted between the next
two faces of its set at the same scale (tests/small_face_cases.py); ``facegen.analyze`` gets
the face's box (its reference points' box, a tenth larger on every side). Per size and set:
the faces with every point found, the median and mean NME (% of the outer-eye distance, over
the points found) and the points outside the box enlarged by a quarter (always 0: such a
point is removed, with a FeatureNotFoundError).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from small_face_cases import cases, dev_sources, inside, synthetic_sources

import facegen
from facegen.points import LOCATED_POINTS
from facegen.tools import evaluate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", nargs="+", type=float, default=[20, 25, 30, 40, 60, 120])
    ap.add_argument("--mode", default=None, help="paper, classic or robust (the default)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    params = facegen.params_for_mode(args.mode)
    sets = {"synthetic easy": synthetic_sources("easy"),
            "synthetic hard": synthetic_sources("hard"), "dev faces": dev_sources()}
    sets = {k: v for k, v in sets.items() if len(v) >= 3}
    print(f"mode {args.mode or facegen.DEFAULT_MODE}, face box given; NME % of the outer-eye "
          "distance over the points found")
    print(f"{'set':16} {'eye px':>6} {'faces':>5} {'every point':>11} {'median':>7} "
          f"{'mean':>7} {'outside':>7}")
    for name, src in sets.items():
        for size in args.sizes:
            errs, full, outside = [], 0, 0
            for c in cases(src, [size]):
                try:
                    a = facegen.analyze(c.image, params, face=c.box, partial=True)
                except facegen.FaceNotFoundError:
                    errs.append(np.nan)
                    continue
                errs.append(evaluate.score(a.points, c.ref)["all"]["nme"] if len(a.points)
                            else np.nan)
                full += not a.points.missing(LOCATED_POINTS)
                outside += len(inside(a.points, c.box))
            e = np.asarray(errs, float)
            med = np.nanmedian(e) if np.isfinite(e).any() else float("nan")
            mean = np.nanmean(e) if np.isfinite(e).any() else float("nan")
            print(f"{name:16} {size:6g} {len(e):5d} {full:>5d} of {len(e):<3d} {med:7.1f} "
                  f"{mean:7.1f} {outside:7d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
