"""Output names: flat, collision-free, inside ``OUT_DIR``; the expressions of a run."""

from __future__ import annotations

import hashlib
import os
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from facegen.errors import FaceGenError, InvalidParamsError

_CLEAN_PART = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_EXPRESSION = re.compile(r"[a-z][a-z0-9_]*")
_MAX_STEM = 120          # characters of the mapped path kept in a name before hashing
_HASH_CHARS = 10


# --- names and paths -----------------------------------------------------------------------

def _clean(part: str) -> bool:
    return (bool(_CLEAN_PART.fullmatch(part)) and "__" not in part and not part.endswith("_")
            and "@" not in part)


def path_hash(rel: str) -> str:
    return hashlib.sha1(rel.encode("utf-8", "surrogateescape")).hexdigest()[:_HASH_CHARS]


def _mapped_stem(rel: str) -> tuple[str, bool]:
    """The relative path with ``/`` mapped to ``__`` and the extension dropped, and whether
    that mapping is lossless (so that it needs no hash)."""
    parts = rel.split("/")
    last = parts[-1]
    stem = last[: last.rindex(".")] if "." in last[1:] else last
    parts = [*parts[:-1], stem]
    lossless = all(_clean(p) for p in parts)
    if lossless:
        text = "__".join(parts)
    else:
        cleaned = [re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9.-]+", "_", p)).strip("._-") or "x"
                   for p in parts]
        text = "__".join(cleaned)
    if len(text) > _MAX_STEM:
        text, lossless = text[:_MAX_STEM].rstrip("._-"), False
    return text, lossless


def output_name(rel: str, expression: str, *, force_hash: bool = False) -> str:
    """The output file name of input ``rel`` (a relative POSIX path) for ``expression``.

    Parameters
    ----------
    rel : str
        The input's path relative to ``IN_DIR``, with ``/`` separators.
    expression : str
        An expression name (lower case letters, digits and ``_``).
    force_hash : bool, optional
        Append ``@<hash of rel>`` even when the mapped name is lossless (used for inputs whose
        names collide).

    Returns
    -------
    str
        ``"sub__face__happy.png"`` for ``sub/face.jpg``; ``"caf_photo@1a2b3c4d5e__happy.png"``
        for ``café photo.jpg``. A flat name: never a separator, never ``..``, never a leading
        dot.
    """
    if not _EXPRESSION.fullmatch(expression or ""):
        raise InvalidParamsError(
            f"expression name {expression!r} must be lower-case letters, digits and '_'")
    rel = rel.replace(os.sep, "/")
    if not rel or rel.startswith("/") or any(p in ("", ".", "..") for p in rel.split("/")):
        raise InvalidParamsError(f"{rel!r} is not a relative path inside the input folder")
    stem, lossless = _mapped_stem(rel)
    if force_hash or not lossless:
        stem = f"{stem}@{path_hash(rel)}"
    return f"{stem}__{expression}.png"


def plan_output_names(rels: Sequence[str],
                      expressions: Sequence[str]) -> dict[tuple[str, str], str]:
    """Output names for every (input, expression), collision-free even on case-insensitive
    file systems: inputs whose mapped names are equal up to case all get a hash."""
    # lossy names are hashed anyway (and a hashed name holds '@', a lossless one never does)
    stems = {rel: (stem.casefold() if lossless else None)
             for rel in rels for stem, lossless in [_mapped_stem(rel)]}
    counts = Counter(stems.values())
    names: dict[tuple[str, str], str] = {}
    for rel in rels:
        force = stems[rel] is not None and counts[stems[rel]] > 1
        for expr in expressions:
            names[rel, expr] = output_name(rel, expr, force_hash=force)
    folded = Counter(n.casefold() for n in names.values())
    clash = [n for n, c in folded.items() if c > 1]
    if clash:  # a hash collision of 40 bits between two inputs: tell, never overwrite
        raise FaceGenError(f"two inputs map to the output name {clash[0]!r}; rename one of them")
    return names


def safe_output_path(out_dir: str | os.PathLike, name: str) -> Path:
    """``OUT_DIR / name``, refusing anything that would write outside ``OUT_DIR``.

    Raises
    ------
    InvalidParamsError
        ``name`` holds a separator, is ``.``/``..`` or hidden, or the path exists as a symlink
        or as something other than a regular file.
    """
    out = Path(out_dir).resolve()
    if (not name or name in (".", "..") or name.startswith(".") or "/" in name
            or "\\" in name or "\0" in name or (os.altsep and os.altsep in name)):
        raise InvalidParamsError(f"refusing output name {name!r}: it would leave {out}")
    path = out / name
    if path.is_symlink():
        raise InvalidParamsError(
            f"refusing to write {path}: it is a symlink (it could point outside {out}); "
            "remove it and run again")
    if path.exists() and not path.is_file():
        raise InvalidParamsError(f"refusing to write {path}: it exists and is not a file")
    if path.parent != out:
        raise InvalidParamsError(f"refusing output name {name!r}: it would leave {out}")
    return path


def parse_expressions(expressions: str | Sequence[str]) -> list[str]:
    items = expressions.split(",") if isinstance(expressions, str) else list(expressions)
    out: list[str] = []
    for e in (str(x).strip() for x in items):
        if e and e not in out:
            out.append(e)
    if not out:
        raise InvalidParamsError("give at least one expression, e.g. --expressions happy,sad")
    for e in out:
        if not _EXPRESSION.fullmatch(e):
            raise InvalidParamsError(
                f"expression name {e!r} must be lower-case letters, digits and '_'")
    return out
