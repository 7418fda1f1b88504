"""The faces of a sweep: images matched with their reference points, and the zip upload."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from facegen.errors import FaceGenError, InvalidParamsError

# --- the set of faces ------------------------------------------------------------------------

@dataclass(frozen=True)
class TuneFace:
    """One face of the set: its id, the image (a path or an array; None: no image for this
    reference) and the reference points (already read)."""

    input: str                     # the face id (also the batch engine's job key)
    image: Any
    ref: Any
    outputs: tuple = (("tune", ""),)   # one pseudo output: the engine reports a dead worker
    rel: str = ""


def collect_faces(images: Any, refs: Any) -> tuple[list[TuneFace], list[tuple[str, str]]]:
    """The faces to score, in the order facegen.evaluate.evaluate_dirs scores them, and the
    references skipped (unreadable, no outer eye corners) with the reason."""
    from facegen.points import read_points
    from facegen.tools.evaluate import as_points, match_files, normalizer

    if refs is None:
        if isinstance(images, (str, Path)):
            refs = images
        else:
            raise InvalidParamsError("give the reference points (a folder or a dict id -> "
                                     "points) with the images")
    # references, in order
    if isinstance(refs, (str, Path)):
        ref_src: dict[str, Any] = dict(match_files(refs, "points"))
        if not ref_src:
            raise InvalidParamsError(f"no reference point files (.json, .pts, .csv) in {refs}")
    elif isinstance(refs, Mapping):
        ref_src = {str(k): refs[k] for k in sorted(refs, key=str)}
    else:
        raise InvalidParamsError(f"refs must be a folder or a dict id -> points; got "
                                 f"{type(refs).__name__}")
    # images by id
    if isinstance(images, (str, Path)):
        img_src: dict[str, Any] = {k: str(v) for k, v in match_files(images, "images").items()}
    elif isinstance(images, Mapping):
        img_src = {str(k): v for k, v in images.items()}
    elif isinstance(images, Sequence):
        from facegen.tools.evaluate import reference_stem

        img_src = {}
        for p in images:
            if not isinstance(p, (str, Path)):
                raise InvalidParamsError("a list of images must hold file paths; give a dict "
                                         "id -> array for images in memory")
            stem = reference_stem(Path(p))
            if stem is None:
                raise InvalidParamsError(f"{p} is not an image file")
            img_src[stem] = str(p)
    else:
        raise InvalidParamsError(f"images must be a folder, a list of paths or a dict id -> "
                                 f"image; got {type(images).__name__}")
    faces, skipped = [], []
    for stem, src in ref_src.items():
        try:
            ref = read_points(src) if isinstance(src, (str, Path)) else as_points(src,
                                                                                    "reference")
            normalizer(ref)
        except FaceGenError as exc:
            skipped.append((stem, f"reference unusable: {exc}"))
            continue
        faces.append(TuneFace(stem, img_src.get(stem), ref, rel=stem))
    if not faces:
        raise InvalidParamsError("nothing to score: no usable reference point file"
                                 + (f" ({skipped[0][0]}: {skipped[0][1]})" if skipped else ""))
    return faces, skipped


#: Limits of :func:`extract_zip` (a zip bomb is refused before anything is written).
MAX_ZIP_FILES = 2000
MAX_ZIP_BYTES = 200 * 2**20


def extract_zip(data: bytes, folder: str | Path) -> list[str]:
    """Unpack a zip of images and reference point files, flat, into ``folder`` (for
    :func:`tune`: ``tune(folder, folder, ...)``). Only file names are kept (no folders, so
    nothing lands outside ``folder``); hidden files, ``_*`` and macOS metadata are left out.

    Returns
    -------
    list of str
        The entries left out.

    Raises
    ------
    InvalidParamsError
        Not a zip, more than :data:`MAX_ZIP_FILES` files, more than :data:`MAX_ZIP_BYTES`
        unpacked, or two entries with the same file name.
    """
    import io as _io
    import zipfile

    folder = Path(folder)
    try:
        zf = zipfile.ZipFile(_io.BytesIO(data))
    except zipfile.BadZipFile:
        raise InvalidParamsError("this is not a zip file") from None
    with zf:
        infos = [i for i in zf.infolist() if not i.is_dir()]
        if len(infos) > MAX_ZIP_FILES:
            raise InvalidParamsError(f"the zip holds {len(infos)} files; at most "
                                     f"{MAX_ZIP_FILES}")
        if sum(i.file_size for i in infos) > MAX_ZIP_BYTES:
            raise InvalidParamsError(f"the zip unpacks to more than {MAX_ZIP_BYTES // 2**20} MB")
        left_out, seen = [], set()
        for info in infos:
            raw = info.filename.replace("\\", "/")
            name = raw.rsplit("/", 1)[-1]
            if not name or name.startswith((".", "_")) or "__MACOSX" in raw:
                left_out.append(info.filename)
                continue
            if name in seen:
                raise InvalidParamsError(f"the zip holds two files named {name}; keep one")
            seen.add(name)
            folder.mkdir(parents=True, exist_ok=True)
            (folder / name).write_bytes(zf.read(info))
    return left_out
