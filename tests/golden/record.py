"""Golden outputs: points, a hash of every map and every preset's image, per face and mode.

``python tests/golden/record.py`` writes ``tests/golden/outputs.json``; ``tests/test_golden.py``
recomputes and compares, so that a change meant to keep behaviour (a move of modules, a
refactor) is proven bit-identical. A change meant to alter results re-records the file in the
same commit and says why in its message.

Only public names are used (``facegen.analyze``, ``facegen.generate``...), so the recorder runs
unchanged on both sides of a reorganisation.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import facegen

REPO = Path(__file__).resolve().parents[2]
OUT = Path(__file__).with_name("outputs.json")
DEV_FACES = REPO.parent / "shared" / "dev_faces"
MODES = ("paper", "classic", "robust")
WARP_MODES = ("triangles", "smooth")


def digest(a: np.ndarray) -> str:
    a = np.ascontiguousarray(a)
    h = hashlib.sha1(str((a.dtype.str, a.shape)).encode())
    h.update(a.tobytes())
    return h.hexdigest()[:16]


def faces() -> list[tuple[str, Path | None]]:
    """(key, path) of each face: the synthetic sets, the astronaut (None), the dev faces."""
    out: list[tuple[str, Path | None]] = []
    for level in ("easy", "hard"):
        for p in sorted((REPO / "data_synthetic" / level).glob(f"{level}_*[0-9].png")):
            out.append((f"synthetic/{p.stem}", p))
    out.append(("astronaut", None))
    if DEV_FACES.exists():
        out += [(f"dev/{p.stem}", p) for p in sorted(DEV_FACES.glob("*.jpg"))]
    return out


def load(path: Path | None) -> np.ndarray:
    return facegen.default_face() if path is None else facegen.load_image(path)


def analysis_record(img: np.ndarray, mode: str) -> tuple[dict, object]:
    params = facegen.params_for_mode(mode)
    try:
        a = facegen.analyze(img, params, partial=True)
    except facegen.FaceGenError as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}, None
    rec = {
        "points": {k: [float(v[0]), float(v[1])] for k, v in sorted(a.points.items())},
        "maps": {k: digest(np.asarray(v)) for k, v in sorted(a.maps.items()) if v is not None},
        "face": repr(a.face.bbox) if a.face is not None else None,
    }
    return rec, a


def generate_record(img: np.ndarray, points) -> dict:
    rec = {}
    for warp in WARP_MODES:
        params = facegen.Params().replace(warp={"mode": warp})
        for name in sorted(facegen.EXPRESSIONS):
            try:
                r = facegen.generate(img, points, name, params=params, clamp=True)
                rec[f"{warp}/{name}"] = digest(r.image)
            except facegen.FaceGenError as exc:
                rec[f"{warp}/{name}"] = f"{type(exc).__name__}: {exc}"
    return rec


def record_face(path: Path | None) -> dict:
    img = load(path)
    out: dict = {}
    robust_points = None
    for mode in MODES:
        rec, a = analysis_record(img, mode)
        out[mode] = rec
        if mode == "robust" and a is not None:
            robust_points = a.points
    if robust_points is not None:
        try:
            out["generate"] = generate_record(img, robust_points)
        except facegen.FaceGenError as exc:  # too few points to build a mesh
            out["generate"] = f"{type(exc).__name__}: {exc}"
    return out


def main() -> None:
    data = {key: record_face(path) for key, path in faces()}
    OUT.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {OUT} ({len(data)} faces)", file=sys.stderr)


if __name__ == "__main__":
    main()
