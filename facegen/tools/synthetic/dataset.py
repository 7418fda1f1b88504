"""A synthetic set on disk: one face's PNG, mask and points written and read back."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from facegen.errors import InvalidParamsError
from facegen.points import FeaturePoints
from facegen.tools.synthetic.params import SynthFace, SynthParams

# ------------------------------------------------------------------------------------------
# files


def write_face(face: SynthFace, out_dir: str | Path, name: str | None = None) -> Path:
    """Write one face in the layout of ``data_synthetic/``.

    Parameters
    ----------
    face : SynthFace
    out_dir : path
        Created when missing.
    name : str, optional
        File id (default ``face.name``, e.g. ``easy_0003``).

    Returns
    -------
    Path
        ``<name>.png``; beside it ``<name>.json`` (true points, with ``face_ellipse`` and
        ``params`` in its ``image`` object), ``<name>_mask.png`` (0/255) and
        ``<name>_params.json``.
    """
    from facegen.io import save_image

    out = Path(out_dir)
    name = name or face.name
    out.mkdir(parents=True, exist_ok=True)
    path = save_image(out / f"{name}.png", face.image)
    _save_gray(out / f"{name}_mask.png", face.mask.astype(np.uint8) * 255)
    face.points.to_json(out / f"{name}.json")
    (out / f"{name}_params.json").write_text(json.dumps(face.params.to_dict(), indent=2) + "\n")
    return path


def _save_gray(path: Path, arr: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray(arr, mode=None).save(path, format="PNG")


def load_face(png: str | Path) -> SynthFace:
    """Read a face written by :func:`write_face` back.

    Parameters
    ----------
    png : path
        The face's ``<id>.png``; its ``.json``, ``_mask.png`` and ``_params.json`` must sit
        beside it.

    Returns
    -------
    SynthFace
        With ``layers`` and ``extras`` empty (they are not written).

    Raises
    ------
    InvalidImageError, InvalidParamsError
        A file is missing or unreadable.
    """
    from PIL import Image

    from facegen.io import load_image

    png = Path(png)
    image = load_image(png)
    points = FeaturePoints.from_json(png.with_suffix(".json"))
    mask_path = png.with_name(f"{png.stem}_mask.png")
    try:
        with Image.open(mask_path) as im:
            mask = np.asarray(im.convert("L")) > 127
    except OSError as exc:
        raise InvalidParamsError(f"cannot read the mask {mask_path}: {exc}") from None
    params_path = png.with_name(f"{png.stem}_params.json")
    try:
        params = SynthParams.from_dict(json.loads(params_path.read_text()))
    except OSError as exc:
        raise InvalidParamsError(f"cannot read {params_path}: {exc.strerror or exc}") from None
    ellipse = points.image.get("face_ellipse", {})
    return SynthFace(image=image, points=points, mask=mask, ellipse=ellipse, params=params,
                     name=png.stem)


def load_set(name: str = "easy", root: str | Path | None = None) -> Iterator[SynthFace]:
    """Yield the committed synthetic faces of one subset with their truth.

    Parameters
    ----------
    name : {"easy", "hard"} or a folder name under ``root``
    root : path, optional
        Default: the repository's ``data_synthetic/``.

    Yields
    ------
    SynthFace
    """
    from facegen.data import SYNTHETIC_DIR

    folder = Path(root or SYNTHETIC_DIR) / name
    if not folder.is_dir():
        raise InvalidParamsError(f"no synthetic set {name!r} in {folder.parent}; "
                                 "make one with 'facegen synth --out DIR'")
    for png in sorted(folder.glob("*.png")):
        if png.stem.endswith("_mask") or not png.with_suffix(".json").exists():
            continue
        yield load_face(png)
