"""Feature points: names, MPEG-4 numbers, the 68-point mapping, files, and Table 1.

Coordinates are ``(x, y)`` floats in pixels of the input image, x to the right and y down
(``points_xy``); ``r`` and ``l`` are the *subject's* right and left, as in MPEG-4, so the
subject's right eye is on the image's left.

MPEG-4 numbers are the Facial Definition Parameter feature points of ISO/IEC 14496-2 Annex C
(e.g. 3.12 is the inner corner of the right eye, 8.4 the right outer lip corner). Points the
standard has no number for (the nose bridge points, the mouth centre, every correction point)
carry ``None``.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from facegen._jsonio import dump_json, load_json
from facegen.errors import InvalidParamsError

__all__ = [
    "CORRECTION_POINTS",
    "GROUPS",
    "LOCATED_POINTS",
    "POINT_SPECS",
    "FeaturePoints",
    "PointMeta",
    "PointSpec",
    "correction_points",
    "parse_pts",
    "read_points",
    "write_points",
]


@dataclass(frozen=True)
class PointSpec:
    """What a point is: its group, MPEG-4 number, paper name and 68-point indices."""

    name: str
    group: str                      # "brows", "eyes", "nose", "mouth", "face"
    paper_name: str
    mpeg4: str | None = None
    ibug68: tuple[int, ...] = ()    # 0-based indices; the point is their mean
    correction: bool = False        # a Table 1 correction point, derived from located ones


_SPECS = [
    PointSpec("brow_r_inner", "brows", "eyebrow start point", "4.2", (21,)),
    PointSpec("brow_l_inner", "brows", "eyebrow start point", "4.1", (22,)),
    PointSpec("brow_r_outer", "brows", "eyebrow end point", "4.6", (17,)),
    PointSpec("brow_l_outer", "brows", "eyebrow end point", "4.5", (26,)),
    PointSpec("brow_r_top", "brows", "eyebrow upper point", "4.4", (19,)),
    PointSpec("brow_l_top", "brows", "eyebrow upper point", "4.3", (24,)),
    PointSpec("eye_r_inner", "eyes", "eye corner near the nose", "3.12", (39,)),
    PointSpec("eye_l_inner", "eyes", "eye corner near the nose", "3.11", (42,)),
    PointSpec("eye_r_outer", "eyes", "eye corner near the ear", "3.8", (36,)),
    PointSpec("eye_l_outer", "eyes", "eye corner near the ear", "3.7", (45,)),
    PointSpec("eye_r_top", "eyes", "eye upper point", "3.2", (37, 38)),
    PointSpec("eye_l_top", "eyes", "eye upper point", "3.1", (43, 44)),
    PointSpec("eye_r_bottom", "eyes", "eye lower point", "3.4", (40, 41)),
    PointSpec("eye_l_bottom", "eyes", "eye lower point", "3.3", (46, 47)),
    PointSpec("nose_center", "nose", "nose central point", "9.15", (33,)),
    PointSpec("nose_r_wing", "nose", "nose wing point", "9.2", (31,)),
    PointSpec("nose_l_wing", "nose", "nose wing point", "9.1", (35,)),
    PointSpec("nose_r_bridge", "nose", "nose bridge point", None, ()),
    PointSpec("nose_l_bridge", "nose", "nose bridge point", None, ()),
    PointSpec("mouth_r_corner", "mouth", "mouth corner point", "8.4", (48,)),
    PointSpec("mouth_l_corner", "mouth", "mouth corner point", "8.3", (54,)),
    PointSpec("mouth_top", "mouth", "lip upper point", "8.1", (51,)),
    PointSpec("mouth_bottom", "mouth", "lip lower point", "8.2", (57,)),
    PointSpec("mouth_center", "mouth", "centre of the mouth", None, (62, 66)),
    PointSpec("mouth_r_upper", "mouth", "lip upper right point", "8.6", (50,)),
    PointSpec("mouth_l_upper", "mouth", "lip upper left point", "8.5", (52,)),
    PointSpec("mouth_r_lower", "mouth", "lip lower right point", "8.8", (58,)),
    PointSpec("mouth_l_lower", "mouth", "lip lower left point", "8.7", (56,)),
    PointSpec("face_bottom", "face", "lower edge of the face", "2.1", (8,)),
    # Table 1 correction points
    PointSpec("brow_r_center", "brows", "eyebrow central point", correction=True),
    PointSpec("brow_l_center", "brows", "eyebrow central point", correction=True),
    PointSpec("brow_r_inner_upper", "brows", "upper point inside the eyebrow", correction=True),
    PointSpec("brow_l_inner_upper", "brows", "upper point inside the eyebrow", correction=True),
    PointSpec("brow_r_outer_upper", "brows", "outside point above the eyebrow", correction=True),
    PointSpec("brow_l_outer_upper", "brows", "outside point above the eyebrow", correction=True),
    PointSpec("eye_r_below_outer", "eyes", "point below outside the eye", correction=True),
    PointSpec("eye_l_below_outer", "eyes", "point below outside the eye", correction=True),
    PointSpec("mouth_r_below", "mouth", "right lower point of the mouth", correction=True),
    PointSpec("mouth_l_below", "mouth", "left lower point of the mouth", correction=True),
]

#: name -> PointSpec, located points first, then the Table 1 correction points
POINT_SPECS: dict[str, PointSpec] = {s.name: s for s in _SPECS}
LOCATED_POINTS: tuple[str, ...] = tuple(s.name for s in _SPECS if not s.correction)
CORRECTION_POINTS: tuple[str, ...] = tuple(s.name for s in _SPECS if s.correction)
GROUPS: tuple[str, ...] = ("brows", "eyes", "nose", "mouth", "face")


@dataclass(frozen=True)
class PointMeta:
    """Where a point came from.

    ``source`` is one of ``"rule"`` (located by the analysis), ``"correction"`` (Table 1),
    ``"ibug68"`` (mapped from a 68-point set), ``"estimated"`` (derived where the 68-point
    set has no counterpart), ``"manual"`` (moved by hand), ``"truth"`` (synthetic ground
    truth) or ``"file"``. ``rule`` names the rule that placed or last corrected it.
    """

    source: str = "rule"
    rule: str = ""

    @staticmethod
    def mpeg4_of(name: str) -> str | None:
        spec = POINT_SPECS.get(name)
        return spec.mpeg4 if spec else None


def _as_xy(value: Any, name: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise InvalidParamsError(f"point {name!r} must be [x, y], got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InvalidParamsError(f"point {name!r} is not finite: {value!r}")
    return x, y


class FeaturePoints(Mapping):
    """An immutable mapping ``name -> (x, y)`` with per-point :class:`PointMeta`.

    Parameters
    ----------
    points : mapping of str to (x, y)
        Names from :data:`POINT_SPECS`.
    meta : mapping of str to PointMeta, optional
        Missing entries get ``PointMeta(source=default_source)``.
    image : dict, optional
        Free-form facts about the image the points belong to (``{"width":..., "height":...}``).
    points68 : (68, 2) array, optional
        The 68-point set (iBUG order, 0-based pixel coordinates) the named points were mapped
        from, kept as it came (:meth:`from_ibug68` sets it); written by :meth:`to_pts`.
    """

    __slots__ = ("_image", "_meta", "_points", "_points68")

    def __init__(self, points: Mapping[str, Any] | None = None,
                 meta: Mapping[str, PointMeta] | None = None, *,
                 image: Mapping[str, Any] | None = None, default_source: str = "rule",
                 points68: Any = None):
        pts: dict[str, tuple[float, float]] = {}
        for name, value in (points or {}).items():
            if name not in POINT_SPECS:
                raise InvalidParamsError(
                    f"unknown point name {name!r}; see FEATURE_POINTS.md for the names")
            pts[name] = _as_xy(value, name)
        order = {n: i for i, n in enumerate(POINT_SPECS)}
        self._points = dict(sorted(pts.items(), key=lambda kv: order[kv[0]]))
        meta = dict(meta or {})
        self._meta = {n: meta.get(n, PointMeta(default_source)) for n in self._points}
        self._image = dict(image or {})
        self._points68 = None if points68 is None else _as_68(points68)

    # Mapping protocol
    def __getitem__(self, name: str) -> tuple[float, float]:
        return self._points[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._points)

    def __len__(self) -> int:
        return len(self._points)

    def __repr__(self) -> str:
        return f"FeaturePoints({len(self)} points: {', '.join(list(self)[:4])}...)"

    def picture(self, image: np.ndarray | None = None) -> np.ndarray:
        """The points as dots coloured by group, on ``image`` (shrunk for display) or on a
        white canvas around them: what Jupyter shows (:mod:`facegen.display`)."""
        from facegen.display import points_canvas

        return points_canvas(self._points, {n: POINT_SPECS[n].group for n in self._points},
                             image)

    def _repr_png_(self) -> bytes:
        from facegen.display import png_bytes

        return png_bytes(self.picture())

    def _repr_html_(self) -> str:
        from facegen.display import html_figure

        extra = ", with its 68-point set" if self._points68 is not None else ""
        return html_figure(self.picture(), f"{len(self)} feature points{extra}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FeaturePoints):
            return NotImplemented
        return self._points == other._points and self._meta == other._meta

    def __hash__(self) -> int:
        return hash(tuple(self._points.items()))

    @property
    def meta(self) -> dict[str, PointMeta]:
        return dict(self._meta)

    @property
    def image(self) -> dict[str, Any]:
        return dict(self._image)

    @property
    def points68(self) -> np.ndarray | None:
        """The 68-point set these points came from (a copy, (68, 2), 0-based), or None."""
        return None if self._points68 is None else self._points68.copy()

    def with_points68(self, points68: Any) -> FeaturePoints:
        """The same named points carrying another 68-point set (None: none)."""
        return FeaturePoints(self._points, self._meta, image=self._image, points68=points68)

    def xy(self, name: str) -> np.ndarray:
        """The point as a float64 array ``[x, y]``."""
        return np.array(self._points[name], dtype=np.float64)

    def array(self, names: Iterable[str] | None = None) -> np.ndarray:
        """``(N, 2)`` float64 array of the named points (all, in canonical order, by default)."""
        names = list(self._points) if names is None else list(names)
        missing = [n for n in names if n not in self._points]
        if missing:
            raise KeyError(f"missing points: {', '.join(missing)}")
        return np.array([self._points[n] for n in names], dtype=np.float64).reshape(-1, 2)

    def missing(self, names: Iterable[str] = LOCATED_POINTS) -> list[str]:
        return [n for n in names if n not in self._points]

    def group(self, group: str) -> FeaturePoints:
        """Only the points of one group (``"brows"``, ``"eyes"``, ``"nose"``, ``"mouth"``)."""
        keep = {n: p for n, p in self._points.items() if POINT_SPECS[n].group == group}
        return FeaturePoints(keep, self._meta, image=self._image)

    def with_points(self, updates: Mapping[str, Any], *, source: str = "manual",
                    rule: str = "") -> FeaturePoints:
        """A copy with some points set or moved (their meta becomes ``source``/``rule``)."""
        pts = dict(self._points)
        meta = dict(self._meta)
        for name, value in updates.items():
            pts[name] = value
            meta[name] = PointMeta(source, rule)
        return FeaturePoints(pts, meta, image=self._image)

    def without(self, names: Iterable[str]) -> FeaturePoints:
        drop = set(names)
        return FeaturePoints({n: p for n, p in self._points.items() if n not in drop},
                             self._meta, image=self._image, points68=self._points68)

    def translated(self, offset: Mapping[str, tuple[float, float]]) -> FeaturePoints:
        """A copy with per-point ``(dx, dy)`` added (meta unchanged)."""
        pts = {n: (p[0] + offset.get(n, (0, 0))[0], p[1] + offset.get(n, (0, 0))[1])
               for n, p in self._points.items()}
        return FeaturePoints(pts, self._meta, image=self._image)

    def mapped(self, fn, *, image: Mapping[str, Any] | None = None) -> FeaturePoints:
        """A copy with every point passed through ``fn((x, y)) -> (x, y)`` (meta unchanged),
        e.g. from working to full-image coordinates; ``image`` replaces the image facts."""
        pts = {n: fn(p) for n, p in self._points.items()}
        p68 = None if self._points68 is None else [fn(tuple(p)) for p in self._points68]
        return FeaturePoints(pts, self._meta, image=self._image if image is None else image,
                             points68=p68)

    def with_image(self, image: Mapping[str, Any]) -> FeaturePoints:
        """The same points with other image facts."""
        return FeaturePoints(self._points, self._meta, image=image, points68=self._points68)

    def with_corrections(self, *, brow_mask: np.ndarray | None = None,
                         overwrite: bool = True) -> FeaturePoints:
        """A copy with the Table 1 correction points added (see :func:`correction_points`)."""
        corr = correction_points(self, brow_mask=brow_mask)
        if not overwrite:
            corr = {n: p for n, p in corr.items() if n not in self._points}
        pts = dict(self._points)
        pts.update(corr)
        meta = dict(self._meta)
        meta.update({n: PointMeta("correction", "Table 1") for n in corr})
        return FeaturePoints(pts, meta, image=self._image, points68=self._points68)

    # --- files --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """``{"image": {...}, "points": {name: [x, y]}, "meta": {name: {...}}}``, and
        ``"points68": [[x, y] * 68]`` (0-based) when the points carry a 68-point set."""
        out = {
            "image": self._image,
            "points": {n: [round(x, 3), round(y, 3)] for n, (x, y) in self._points.items()},
            "meta": {n: {"mpeg4": POINT_SPECS[n].mpeg4, "source": m.source, "rule": m.rule}
                     for n, m in self._meta.items()},
        }
        if self._points68 is not None:
            out["points68"] = [[round(float(x), 3), round(float(y), 3)]
                               for x, y in self._points68]
        return out

    def to_pts(self, path: str | Path | None = None, *, one_based: bool = True) -> str:
        """The 68-point set as an iBUG ``.pts`` file (``version: 1``, ``n_points: 68``).

        Parameters
        ----------
        path : path, optional
            Also write the text here.
        one_based : bool
            Add 1 to every coordinate, iBUG 300-W's convention (its first pixel's centre is
            (1, 1); menpo subtracts 1 on reading). False writes the 0-based values as they
            are.

        Raises
        ------
        InvalidParamsError
            The points carry no 68-point set (a ``.pts`` holds the 68 points in iBUG order,
            which the named points cannot be turned back into; use ``.json`` or ``.csv``).
        """
        if self._points68 is None:
            raise InvalidParamsError(
                "a .pts file holds a 68-point set, and these points were not made from one; "
                "write .json or .csv instead")
        off = 1.0 if one_based else 0.0
        rows = "\n".join(f"{_num(x + off)} {_num(y + off)}" for x, y in self._points68)
        text = f"version: 1\nn_points: 68\n{{\n{rows}\n}}\n"
        if path is not None:
            Path(path).write_text(text)
        return text

    def to_json(self, path: str | Path | None = None, *, indent: int = 2) -> str:
        return dump_json(self.to_dict(), path, indent=indent)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FeaturePoints:
        if "points68" in data and "points" not in data:
            return cls.from_ibug68(data["points68"], image=_image_of(data))
        if "points" not in data or not isinstance(data["points"], Mapping):
            raise InvalidParamsError(
                "a points file needs a 'points' object {name: [x, y]} or a 'points68' list")
        meta = {}
        for name, m in (data.get("meta") or {}).items():
            if isinstance(m, Mapping):
                meta[name] = PointMeta(str(m.get("source", "file")), str(m.get("rule", "")))
        return cls(data["points"], meta, image=_image_of(data), default_source="file",
                   points68=data.get("points68"))

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> FeaturePoints:
        """Our JSON, a ``{"points68": [...]}`` object, or a JSON list of 68 ``[x, y]``;
        text or a path."""
        data = load_json(text_or_path, what="points")
        if isinstance(data, list):
            return cls.from_ibug68(data)
        if not isinstance(data, Mapping):
            raise InvalidParamsError("a points file must hold a JSON object or a list of 68 [x, y]")
        return cls.from_dict(data)

    def to_frame(self):
        """A pandas DataFrame, one row per point: name, x, y, group, mpeg4, source, rule."""
        import pandas as pd

        rows = [{"name": n, "x": x, "y": y, "group": POINT_SPECS[n].group,
                 "mpeg4": POINT_SPECS[n].mpeg4 or "", "source": self._meta[n].source,
                 "rule": self._meta[n].rule} for n, (x, y) in self._points.items()]
        return pd.DataFrame(rows, columns=["name", "x", "y", "group", "mpeg4", "source", "rule"])

    def to_csv(self, path: str | Path | None = None) -> str:
        text = self.to_frame().to_csv(index=False)
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_frame(cls, frame) -> FeaturePoints:
        """From a DataFrame with at least name, x, y (source/rule kept when present)."""
        missing = {"name", "x", "y"} - set(frame.columns)
        if missing:
            raise InvalidParamsError(f"a points table needs columns {sorted(missing)}")
        pts, meta = {}, {}
        for row in frame.to_dict("records"):
            name = str(row["name"])
            pts[name] = (row["x"], row["y"])
            meta[name] = PointMeta(str(row.get("source") or "file"), str(row.get("rule") or ""))
        return cls(pts, meta, default_source="file")

    @classmethod
    def from_ibug68(cls, points68: Any, *, image: Mapping[str, Any] | None = None,
                    estimate_missing: bool = True) -> FeaturePoints:
        """Map a 68-point set (iBUG/dlib order, 0-based) through FEATURE_POINTS.md.

        The nose bridge points have no 68-point counterpart; with ``estimate_missing`` they
        are placed as the paper places them: at mid-height between the eye centres and the
        nose centre, on the sides of the nose (x between the nose ridge and the wings).
        """
        arr = np.asarray(points68, dtype=np.float64)
        if arr.shape != (68, 2) or not np.isfinite(arr).all():
            raise InvalidParamsError(
                f"a 68-point set must be 68 finite [x, y] pairs, got shape {arr.shape}")
        pts = {s.name: tuple(arr[list(s.ibug68)].mean(axis=0))
               for s in _SPECS if s.ibug68}
        meta = {n: PointMeta("ibug68", "68-point mapping") for n in pts}
        if estimate_missing:
            eye_y = arr[36:48, 1].mean()
            nose_y = arr[33, 1]
            y = 0.5 * (eye_y + nose_y)
            ridge_x = np.interp(y, arr[27:31, 1], arr[27:31, 0])
            half = 0.3 * (arr[35, 0] - arr[31, 0])
            pts["nose_r_bridge"] = (ridge_x - half, y)
            pts["nose_l_bridge"] = (ridge_x + half, y)
            for n in ("nose_r_bridge", "nose_l_bridge"):
                meta[n] = PointMeta("estimated", "paper rule: mid-height eyes-nose")
        return cls(pts, meta, image=image, points68=arr)

    @classmethod
    def from_pts(cls, text_or_path: str | Path, *, one_based: bool = True) -> FeaturePoints:
        """A 68-point iBUG ``.pts`` (text or path), mapped as :meth:`from_ibug68`.

        ``one_based`` (default): the file follows iBUG 300-W's convention, whose first pixel's
        centre is (1, 1), so 1 is subtracted from every coordinate (as menpo does); False
        takes the values as they are (files written 0-based, as some tools do).
        """
        if isinstance(text_or_path, Path) or "{" not in str(text_or_path):
            name, text = Path(text_or_path).stem, _read_text(text_or_path)
        else:
            name, text = "", str(text_or_path)
        arr = parse_pts(text)
        if one_based:
            arr = arr - 1.0
        return cls.from_ibug68(arr, image={"name": name} if name else None)


def _as_68(value: Any) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.shape != (68, 2) or not np.isfinite(arr).all():
        raise InvalidParamsError(
            f"a 68-point set must be 68 finite [x, y] pairs, got shape {arr.shape}")
    arr.setflags(write=False)
    return arr


def _num(v: float) -> str:
    """A coordinate for a text file: at most 3 decimals, no trailing zeros."""
    return f"{round(float(v), 3):.3f}".rstrip("0").rstrip(".")


def _image_of(data: Mapping[str, Any]) -> dict[str, Any]:
    img = data.get("image")
    if isinstance(img, Mapping):
        return dict(img)
    return {"name": img} if isinstance(img, str) else {}


def _read_text(path: Any) -> str:
    try:
        return Path(path).read_text()
    except OSError as exc:
        raise InvalidParamsError(f"cannot read points from {path}: {exc.strerror or exc}") \
            from None


def parse_pts(text: str) -> np.ndarray:
    """The coordinates of an iBUG ``.pts`` file, as written (``(N, 2)``, no offset taken).

    The file is a header of ``key: value`` lines (``version: 1``, ``n_points: N``) and the
    points, one ``x y`` a line, between ``{`` and ``}``. A header is checked: the version
    must be 1 and ``n_points`` the number of points found.

    Raises
    ------
    InvalidParamsError
        No ``{ ... }`` block, a line that is not two numbers, another version, or a point
        count that disagrees with ``n_points``.
    """
    if "{" not in text or "}" not in text:
        raise InvalidParamsError("not an iBUG .pts file: no '{ ... }' block of points")
    head, rest = text.split("{", 1)
    body = rest[:rest.rindex("}")]
    header: dict[str, str] = {}
    for line in head.splitlines():
        if line.strip():
            key, sep, value = line.partition(":")
            if not sep:
                raise InvalidParamsError(f"not an iBUG .pts header line: {line.strip()!r}")
            header[key.strip().lower()] = value.strip()
    if "version" in header and header["version"] not in ("1", "1.0"):
        raise InvalidParamsError(f"iBUG .pts version {header['version']!r}; only version 1 "
                                 "is known")
    rows = []
    for line in body.splitlines():
        if not line.strip():
            continue
        parts = line.split()
        try:
            if len(parts) != 2:
                raise ValueError
            rows.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise InvalidParamsError(f"not an iBUG .pts point line (expected 'x y'): "
                                     f"{line.strip()!r}") from None
    if "n_points" in header:
        try:
            n = int(header["n_points"])
        except ValueError:
            raise InvalidParamsError(f"iBUG .pts n_points {header['n_points']!r} is not a "
                                     "number") from None
        if n != len(rows):
            raise InvalidParamsError(f"the .pts header says n_points: {n} but the file holds "
                                     f"{len(rows)} points")
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def read_points(path: str | Path, *, one_based: bool = True) -> FeaturePoints:
    """Read points from ``.json`` (ours, ``points68``, or a list of 68), ``.pts`` or ``.csv``.

    A ``.pts`` is a 68-point set in iBUG 300-W's 1-based convention (the first pixel's centre
    is (1, 1)): 1 is subtracted from its coordinates, as menpo does; ``one_based=False``
    takes them as they are. JSON and CSV coordinates are 0-based, as every facegen file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".pts":
        return FeaturePoints.from_pts(path, one_based=one_based)
    if suffix == ".csv":
        import pandas as pd

        return FeaturePoints.from_frame(pd.read_csv(io.StringIO(_read_text(path))))
    return FeaturePoints.from_json(path if isinstance(path, Path) else Path(path))


def write_points(path: str | Path, points: FeaturePoints, *, one_based: bool = True) -> Path:
    """Write points in the format the suffix names: ``.json`` (ours, with ``points68`` when
    the points carry a 68-point set), ``.csv`` (one row per named point) or ``.pts`` (the
    68-point set, 1-based unless ``one_based=False``; see :meth:`FeaturePoints.to_pts`).

    Returns the path. Raises InvalidParamsError for another suffix, a ``.pts`` of points that
    carry no 68-point set, or a file that cannot be written.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".csv", ".pts"):
        raise InvalidParamsError(f"cannot tell the points format of {path.name!r}; name it "
                                 "*.json, *.csv or *.pts")
    if suffix == ".pts":
        text = points.to_pts(one_based=one_based)
    elif suffix == ".csv":
        text = points.to_csv()
    else:
        text = points.to_json() + "\n"
    try:
        path.write_text(text)
    except OSError as exc:
        raise InvalidParamsError(f"cannot write points to {path}: {exc.strerror or exc}") \
            from None
    return path


def correction_points(points: Mapping[str, tuple[float, float]], *,
                      brow_mask: np.ndarray | None = None,
                      center_fraction: float = 1 / 3,
                      below_mouth_fraction: float = 2 / 5) -> dict[str, tuple[float, float]]:
    """The correction points of Table 1, from the located points.

    Parameters
    ----------
    points : mapping name -> (x, y)
        Needs, per side, the brow start (inner), end (outer) and upper (top) points, the nose
        bridge points, and ``mouth_bottom`` and ``face_bottom``. Correction points whose
        inputs are missing are left out.
    brow_mask : bool ndarray (H, W), optional
        Brow pixels. When given, the brow centre's y becomes the lowest brow pixel in its
        column (the paper's eyelid-triangle variant), when that column holds brow pixels
        between the brow line and one eye height below it.
    center_fraction : float
        Brow centre: this fraction of the way from the start-end line up to the upper point
        (Table 1: 1/3).
    below_mouth_fraction : float
        Mouth lower points: this fraction of the way from ``mouth_bottom`` to ``face_bottom``
        (Table 1: 2/5).

    Returns
    -------
    dict name -> (x, y)

    Notes
    -----
    Table 1 of [1]_. Brow centre x is the midpoint of brow start and end; the upper points sit
    above the brow start and end at the brow upper point's height; the point below outside
    the eye has the brow end's x and the nose bridge point's y; the two points below the mouth
    have the brow end's x of that side.

    References
    ----------
    .. [1] J.-S. Sheu, T.-S. Hsieh, H.-N. Shou, "Automatic Generation of Facial Expression
       Using Triangular Geometric Deformation", J. Appl. Res. Technol. 12(6), 2014.
    """
    out: dict[str, tuple[float, float]] = {}
    for side in ("r", "l"):
        inner, outer, top = (points.get(f"brow_{side}_{k}") for k in ("inner", "outer", "top"))
        if inner and outer and top:
            cx = 0.5 * (inner[0] + outer[0])
            line_y = 0.5 * (inner[1] + outer[1])
            cy = line_y + center_fraction * (top[1] - line_y)
            if brow_mask is not None:
                cy = _lowest_brow_pixel(brow_mask, cx, line_y, cy)
            out[f"brow_{side}_center"] = (cx, cy)
            out[f"brow_{side}_inner_upper"] = (inner[0], top[1])
            out[f"brow_{side}_outer_upper"] = (outer[0], top[1])
        bridge = points.get(f"nose_{side}_bridge")
        if outer and bridge:
            out[f"eye_{side}_below_outer"] = (outer[0], bridge[1])
        mb, fb = points.get("mouth_bottom"), points.get("face_bottom")
        if outer and mb and fb:
            out[f"mouth_{side}_below"] = (outer[0], mb[1] + below_mouth_fraction * (fb[1] - mb[1]))
    return out


def _lowest_brow_pixel(mask: np.ndarray, x: float, line_y: float, default_y: float) -> float:
    h, w = mask.shape
    col = int(round(x))
    if not 0 <= col < w:
        return default_y
    lo = max(0, int(math.floor(min(line_y, default_y))) - 2)
    hi = min(h, int(math.ceil(line_y + 2 * abs(line_y - default_y) + 3)))
    rows = np.flatnonzero(mask[lo:hi, col])
    return float(lo + rows[-1]) if rows.size else default_y


def with_meta_source(points: FeaturePoints, source: str) -> FeaturePoints:
    """A copy whose every point has ``source`` (used for ground truth and imports)."""
    return FeaturePoints(dict(points), {n: replace(points.meta[n], source=source) for n in points},
                         image=points.image)
