"""``facegen analyze``: the face region and feature points of one photo, with every map."""

from __future__ import annotations

import argparse
import sys

EXAMPLE = """\
examples:
  facegen analyze photo.jpg
  facegen analyze photo.jpg --json photo.points.json --maps-dir maps/
  facegen analyze photo.jpg --params tuned.json --partial --maps-dir maps/
  facegen analyze group.jpg --list-faces
  facegen analyze group.jpg --face 1 --mode paper
  facegen analyze group.jpg --face 120,80,300,290

--json writes the points (readable by 'facegen generate --points'), the face region, the
timings and the small facts of every stage. --maps-dir writes every intermediate map as a
PNG: masks as 0/255, float maps scaled from their minimum to their maximum, label maps in
colours (0 black); they are at the working size (a crop around the face on photos larger
than work.max_size), the points and face box in the photo's own pixels."""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "analyze", help="find the face and its feature points in a photo",
        description="Run the paper's analysis (skin, cleanup, face region, feature maps,\n"
                    "eyes, brows, mouth, nose, Table 1 corrections) on one photo and print\n"
                    "a summary: face box, points found, timings.",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("image", metavar="IMG", help="a colour photo of a frontal face")
    from facegen.commands import add_mode_arguments

    add_mode_arguments(p)
    p.add_argument("--face", metavar="K|x0,y0,x1,y1", default=None,
                   help="which face: an index into the candidates (0 = the best, the "
                        "default) or a box in pixels")
    p.add_argument("--list-faces", action="store_true",
                   help="print the candidate faces (index, box, score, how found) and stop")
    p.add_argument("--json", metavar="OUT", help="write points, face region and timings here")
    p.add_argument("--maps-dir", metavar="DIR", help="write every map as DIR/<name>.png")
    p.add_argument("--partial", action="store_true",
                   help="when a feature is not found, go on with the others (exit status 1)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from pathlib import Path

    from facegen.analysis.candidates import find_faces
    from facegen.analysis.pipeline import analyze
    from facegen.commands import params_from_args
    from facegen.errors import FaceGenError
    from facegen.io import load_image

    params = params_from_args(args)
    face = parse_face(args.face)
    image = load_image(args.image)
    if args.list_faces:
        faces = find_faces(image, params)
        print(f"{Path(args.image).name}: {len(faces)} candidate face(s)")
        for c in faces:
            x0, y0, x1, y1 = c.box
            print(f"  {c.index}: x {x0:.0f}-{x1:.0f}, y {y0:.0f}-{y1:.0f}, score "
                  f"{c.score:.2f}, {c.source}")
        return 0
    try:
        a = analyze(image, params, face=face, partial=args.partial)
    except FaceGenError as exc:
        partial = getattr(exc, "partial", None)
        if args.maps_dir and partial is not None:   # the maps so far help to see why
            n = write_maps(partial.maps, args.maps_dir)
            print(f"wrote {n} maps of the stages that ran to {args.maps_dir}", file=sys.stderr)
        raise
    for line in summary_lines(a, Path(args.image).name):
        print(line)
    if args.json:
        path = write_json(a, args.json, source=Path(args.image).name)
        print(f"wrote {path}")
    if args.maps_dir:
        n = write_maps(a.maps, args.maps_dir)
        print(f"wrote {n} maps to {args.maps_dir}")
    for err in a.errors:
        print(f"gave up: {err}", file=sys.stderr)
    return 1 if a.errors else 0


def parse_face(text: str | None):
    """``--face``: None, an index, or four comma-separated numbers (a box)."""
    from facegen.errors import InvalidParamsError

    if text is None:
        return None
    parts = [t.strip() for t in str(text).split(",")]
    try:
        if len(parts) == 1:
            return int(parts[0])
        if len(parts) == 4:
            return tuple(float(t) for t in parts)
    except ValueError:
        pass
    raise InvalidParamsError(f"--face must be an index (0, 1, ...) or a box x0,y0,x1,y1, "
                             f"got {text!r}")


def summary_lines(a, name: str) -> list[str]:
    """A few lines a person reads: size, face box, points, timings."""
    from facegen.points import CORRECTION_POINTS, LOCATED_POINTS

    h, w = a.image.shape[:2]
    lines = [f"{name}: {w}x{h}"]
    faces = getattr(a, "faces", [])
    if faces:
        k = a.face_index
        which = "a box given" if k == -1 else f"candidate {k}"
        lines.append(f"faces: {len(faces)} candidate(s), analysed {which}"
                     + (f" ({faces[k].source})" if k is not None and k >= 0 else ""))
    angle = float(getattr(a, "angle", 0.0))
    if a.scale != 1.0 or a.origin != (0, 0) or angle:
        ww, wh = a.work_image.shape[1], a.work_image.shape[0]
        lines.append(f"working copy: {ww}x{wh} at scale {a.scale:.3f}, origin {a.origin}"
                     + (f", turned {angle:.1f} deg to stand the face upright" if angle else ""))
    if a.face is not None:
        x0, y0, x1, y1 = a.face.bbox
        lines.append(f"face box: x {x0}-{x1}, y {y0}-{y1} ({x1 - x0}x{y1 - y0} px), "
                     f"skin ratio {a.face.skin_ratio:.2f}")
    else:
        lines.append("face box: none")
    located = [n for n in LOCATED_POINTS if n in a.points]
    corrections = [n for n in CORRECTION_POINTS if n in a.points]
    lines.append(f"points: {len(located)}/{len(LOCATED_POINTS)} located, "
                 f"{len(corrections)}/{len(CORRECTION_POINTS)} corrections")
    missing = a.points.missing(LOCATED_POINTS)
    if missing:
        more = f" and {len(missing) - 8} more" if len(missing) > 8 else ""
        lines.append(f"missing: {', '.join(missing[:8])}{more}")
    if a.timings:
        parts = ", ".join(f"{k} {v * 1e3:.0f}" for k, v in a.timings.items())
        lines.append(f"timings (ms): {parts}; total {sum(a.timings.values()) * 1e3:.0f}")
    return lines


def _jsonable(value, depth: int = 0):
    import numpy as np

    if depth > 6:
        return str(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v, depth + 1) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, depth + 1) for v in value]
    if isinstance(value, np.ndarray):
        if value.size <= 64:
            return _jsonable(value.tolist(), depth + 1)
        return f"<array {value.dtype} {value.shape}>"
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if hasattr(value, "to_dict"):
        return _jsonable(value.to_dict(), depth + 1)
    return str(value)


def analysis_dict(a, *, source: str | None = None) -> dict:
    """The analysis as JSON-ready data: FeaturePoints JSON (``image``, ``points``, ``meta``)
    plus ``face``, ``timings``, ``info``, ``errors`` and ``params``."""
    data = a.points.to_dict()
    image = dict(data.get("image") or {})
    h, w = a.image.shape[:2]
    image.setdefault("width", w)
    image.setdefault("height", h)
    if source:
        image.setdefault("name", source)
    data["image"] = image
    data["face"] = a.face.to_dict() if a.face is not None else None
    data["timings"] = {k: round(float(v), 6) for k, v in a.timings.items()}
    data["info"] = _jsonable(a.info)
    data["errors"] = [str(e) for e in a.errors]
    data["faces"] = [c.to_dict() for c in getattr(a, "faces", [])]
    data["face_index"] = getattr(a, "face_index", None)
    data["working"] = {"scale": list(a.scale_xy), "origin": list(a.origin),
                       "size": [a.work_image.shape[1], a.work_image.shape[0]],
                       "angle": float(getattr(a, "angle", 0.0))}
    data["trace"] = [{"point": t.point, "rule": t.rule, "action": t.action,
                      "xy": t.xy, "before": t.before, "note": t.note} for t in a.trace]
    data["params"] = a.params.to_dict()
    return _jsonable(data)


def write_json(a, path, *, source: str | None = None):
    """Write :func:`analysis_dict` atomically; returns the path."""
    import json
    import os
    import tempfile
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(analysis_dict(a, source=source), indent=2) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def map_to_rgb(arr):
    """A map as an RGB uint8 picture (:func:`facegen.draw.as_picture`), or None when it is
    not an image-shaped array.

    Bool masks become 0/255; float maps are scaled from their minimum (0) to their maximum
    (255), non-finite values 0; integer label maps get one colour per label (0 black); RGB
    uint8 is kept as it is.
    """
    import numpy as np

    from facegen.draw import as_picture

    a = np.asarray(arr)
    if a.ndim == 3 and a.shape[2] == 3 and a.dtype == np.uint8:
        return a
    if a.ndim != 2 or a.size == 0:
        return None
    return as_picture(a)


def write_maps(maps: dict, folder) -> int:
    """Every image-shaped map as ``folder/<name>.png`` (written atomically); returns the count."""
    import re
    from pathlib import Path

    from facegen.io import save_image

    folder = Path(folder)
    n = 0
    for name, arr in maps.items():
        rgb = map_to_rgb(arr)
        if rgb is None:
            continue
        safe = re.sub(r"[^A-Za-z0-9_-]+", "_", str(name)).strip("_") or "map"
        save_image(folder / f"{safe}.png", rgb)
        n += 1
    return n
