"""The robust mode on the dev faces changed the way photos people bring differ (issue 12).

Run: ``.venv/bin/python benchmarks/perturbations.py [--mode robust] [--only cold,tilt+12]
[--set JSON]``.

Each dev face (``../shared/dev_faces``, with its 68-point reference moved the same way) is
given a colour cast (cold, magenta, warm), a tilt (the photo turned by 12 or -20 degrees
about its centre), a smaller size (0.3x), darker or brighter tones (gamma 1.8 / 0.55) or
strong JPEG compression (quality 20), and analysed; the table prints per change how many
faces gave an analysis, the mean error (% of the outer-eye-corner distance, every located
point), how many are under 10 % and the worst. Not a test: the figures are for reading
beside the README's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import facegen
from facegen.points import FeaturePoints
from facegen.tools import evaluate

DEV = Path(__file__).resolve().parent.parent.parent / "shared" / "dev_faces"


def _cast(gains):
    def f(img, pts):
        return np.clip(img * np.array(gains), 0, 255).astype(np.uint8), pts
    return f


def _tilt(deg):
    def f(img, pts):
        h, w = img.shape[:2]
        m = cv2.getRotationMatrix2D((w / 2, h / 2), -deg, 1.0)
        out = cv2.warpAffine(img, m, (w, h), borderMode=cv2.BORDER_REPLICATE)
        return out, {n: tuple(m @ np.array([*xy, 1.0])) for n, xy in pts.items()}
    return f


def _scale(s):
    def f(img, pts):
        out = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        return out, {n: (x * s, y * s) for n, (x, y) in pts.items()}
    return f


def _gamma(g):
    def f(img, pts):
        return (255 * (img / 255.0) ** g).astype(np.uint8), pts
    return f


def _jpeg(q):
    def f(img, pts):
        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                               [cv2.IMWRITE_JPEG_QUALITY, q])
        return cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB), pts
    return f


CHANGES = {
    "none": lambda img, pts: (img, pts),
    "cold": _cast([0.7, 0.9, 1.35]), "magenta": _cast([1.2, 0.8, 1.2]),
    "warm": _cast([1.25, 1.0, 0.7]),
    "tilt+12": _tilt(12), "tilt-20": _tilt(-20),   # degrees, positive: clockwise on screen
    "small0.3": _scale(0.3), "dark": _gamma(1.8), "bright": _gamma(0.55), "jpeg20": _jpeg(20),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", default="robust", choices=facegen.MODES)
    ap.add_argument("--only", help="comma-separated changes (default: all)")
    ap.add_argument("--faces", default=str(DEV), help="folder of photos with .ibug68.json")
    ap.add_argument("--set", default="", help='parameter changes as JSON, e.g. '
                    '\'{"work": {"derotate": false}}\' (the anchor without the turn)')
    args = ap.parse_args(argv)
    files = sorted(Path(args.faces).glob("*.jpg"))
    if not files:
        print(f"no dev faces in {args.faces}")
        return 0
    params = facegen.params_for_mode(args.mode)
    if args.set:
        params = params.replace(**json.loads(args.set))
    names = args.only.split(",") if args.only else list(CHANGES)
    print(f"{args.mode} mode{' with ' + args.set if args.set else ''}, {len(files)} faces; "
          "NME % of the outer-eye-corner distance")
    print(f"{'change':10}{'analysed':>10}{'mean':>8}{'<= 10 %':>9}{'worst':>8}")
    for name in names:
        errs, failed = [], 0
        for f in files:
            ref = FeaturePoints.from_json(f.with_suffix(".ibug68.json"))
            img, pts = CHANGES[name](facegen.load_image(f), dict(ref.items()))
            try:
                a = facegen.analyze(img, params, partial=True)
            except facegen.FaceGenError:
                failed += 1
                continue
            errs.append(evaluate.score(a.points, ref.with_points(pts))["all"]["nme"])
        e = np.array(errs) if errs else np.array([np.nan])
        print(f"{name:10}{len(errs):>7}/{len(files):<2}{np.nanmean(e):8.1f}"
              f"{int((e <= 10).sum()):>9}{np.nanmax(e):8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
