"""The contact sheet of docs/contact_sheet.png: 12 dev faces x 4 presets x both warp modes.

Run: ``.venv/bin/python docs/contact_sheet.py [--out docs/contact_sheet.png] [--cell 150]``.

Each row is one dev face (``../shared/dev_faces``: MIT-licensed test photos of the
serengil/deepface repository, with the 68 points dlib found on them); the columns are the
neutral photo, then happy, sad, angry and tired as the paper's triangles warp them and as the
smooth (C1) mode does (``WarpParams.mode``), at intensity 1 with ``clamp=True`` (what the
workbench and ``facegen generate`` do). Each cell is the face's box from its 68 points with a
margin; the share of the tables' displacement applied is printed under each expression.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

import facegen
from facegen.draw import label

REPO = Path(__file__).resolve().parent.parent
DEV = REPO.parent / "shared" / "dev_faces"
PRESETS = ("happy", "sad", "angry", "tired")
MODES = ("triangles", "smooth")


def _cell(img: np.ndarray, box, side: int) -> np.ndarray:
    x0, y0, x1, y1 = box
    crop = img[y0:y1, x0:x1]
    return cv2.resize(crop, (side, side), interpolation=cv2.INTER_AREA)


def sheet(folder: Path = DEV, side: int = 150, intensity: float = 1.0) -> np.ndarray:
    rows = []
    refs = sorted(folder.glob("*.ibug68.json"))
    if not refs:
        raise SystemExit(f"no dev faces in {folder}")
    header = [np.full((22, side, 3), 255, np.uint8) for _ in range(1 + len(PRESETS) * 2)]
    names = ["neutral"] + [f"{p} {m[:3]}" for m in MODES for p in PRESETS]
    for cell, n in zip(header, names, strict=True):
        cv2.putText(cell, n, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                    cv2.LINE_AA)
    rows.append(np.hstack(header))
    for ref in refs:
        p68 = np.asarray(json.loads(ref.read_text())["points68"], float)
        img = facegen.load_image(ref.with_name(ref.name.replace(".ibug68.json", ".jpg")))
        lo, hi = p68.min(0), p68.max(0)
        c = 0.5 * (lo + hi) - [0, 0.08 * (hi - lo)[1]]
        half = 0.62 * float((hi - lo).max())
        h, w = img.shape[:2]
        box = (max(int(c[0] - half), 0), max(int(c[1] - half), 0),
               min(int(c[0] + half), w), min(int(c[1] + half), h))
        cells = [label(_cell(img, box, side), ref.name.split(".")[0], top=True)]
        for mode in MODES:
            params = facegen.Params().replace(warp={"mode": mode})
            for preset in PRESETS:
                r = facegen.generate(img, p68, preset, intensity=intensity, clamp=True,
                                     params=params)
                cells.append(label(_cell(r.image, box, side), f"{r.share:.0%} applied"))
        rows.append(np.hstack(cells))
    return np.vstack(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "contact_sheet.png")
    ap.add_argument("--cell", type=int, default=150)
    ap.add_argument("--intensity", type=float, default=1.0)
    ap.add_argument("--faces", type=Path, default=DEV)
    args = ap.parse_args(argv)
    out = sheet(args.faces, args.cell, args.intensity)
    facegen.save_image(args.out, out)
    print(f"wrote {args.out} ({out.shape[1]}x{out.shape[0]})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
