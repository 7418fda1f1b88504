"""The inputs of a batch: the images under ``IN_DIR``, and what says an input changed."""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Sequence
from pathlib import Path

#: File name extensions taken as images; other files are recorded as ``skipped``.
IMAGE_EXTENSIONS = frozenset({".png", ".jpg", ".jpeg", ".webp", ".bmp", ".tif", ".tiff"})


# --- discovery -----------------------------------------------------------------------------

def _excluded(rel: str, patterns: Sequence[str]) -> bool:
    name = rel.rsplit("/", 1)[-1]
    return any(fnmatch.fnmatchcase(rel, p) or fnmatch.fnmatchcase(name, p) for p in patterns)


def discover_inputs(in_dir: str | os.PathLike, *, out_dir: str | os.PathLike | None = None,
                    exclude: Sequence[str] = ()) -> tuple[list[str], list[tuple[str, str]]]:
    """Walk ``in_dir`` (sorted, not following symlinked folders, ignoring hidden entries).

    Returns
    -------
    images : list of str
        Relative POSIX paths of the files whose extension is in :data:`IMAGE_EXTENSIONS`.
    skipped : list of (str, str)
        Other files and symlinked folders, with the reason they are left out.
    """
    root = Path(in_dir).resolve()
    skip_dir = Path(out_dir).resolve() if out_dir is not None else None
    images: list[str] = []
    skipped: list[tuple[str, str]] = []

    def on_error(exc: OSError) -> None:
        rel = Path(exc.filename).relative_to(root).as_posix() if exc.filename else "?"
        skipped.append((rel, f"cannot list this folder: {exc.strerror or exc}"))

    for dirpath, dirnames, filenames in os.walk(root, onerror=on_error):
        here = Path(dirpath)
        keep = []
        for d in sorted(dirnames):
            full = here / d
            rel = full.relative_to(root).as_posix()
            if d.startswith(".") or (skip_dir is not None and full == skip_dir) \
                    or _excluded(rel, exclude):
                continue
            if full.is_symlink():
                skipped.append((rel, "a symlinked folder; not followed"))
                continue
            keep.append(d)
        dirnames[:] = keep
        for f in sorted(filenames):
            full = here / f
            rel = full.relative_to(root).as_posix()
            if f.startswith(".") or _excluded(rel, exclude):
                continue
            if not full.is_file():   # a FIFO or device would block or never end
                skipped.append((rel, "not a regular file (a broken link, a pipe, a device); "
                                     "skipped"))
            elif full.suffix.lower() in IMAGE_EXTENSIONS:
                images.append(rel)
            else:
                skipped.append((rel, f"not an image file (extension {full.suffix or 'none'!r}); "
                                     "skipped"))
    return images, skipped


def input_signature(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return ""
    return f"{st.st_size}-{st.st_mtime_ns}"


def output_readable(path: Path) -> bool:
    """The file is a regular file (not a symlink) holding a complete, decodable image."""
    if path.is_symlink() or not path.is_file():
        return False
    from PIL import Image

    try:
        with Image.open(path) as img:
            img.verify()  # reads every chunk and checks the CRCs, without decoding pixels
    except Exception:
        return False
    return True
