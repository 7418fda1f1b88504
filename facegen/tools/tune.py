"""Threshold tuning on a set of faces: sweep a parameter, see the error curve, keep the best.

A threshold judged on the one photo on screen is overfitted to it. :func:`tune` runs the
analysis of every face of a set once per value of one parameter (or per cell of a grid over
two), scores each run against the references exactly as :mod:`facegen.evaluate` does, and
returns a :class:`TuneResult`: a pandas table with one row per value (per-group NME, median,
failure rate, faces found, seconds), the best value by a named criterion, the parameters with
that value, a PNG chart (drawn with OpenCV) and an interactive plotly HTML::

    import facegen
    t = facegen.tune("data_synthetic/hard", "data_synthetic/hard", "eyes.eyemap_threshold",
                     range=(0.3, 0.9), count=13)
    t.table                     # one row per value
    t.best, t.best_params       # by criterion="mean_nme" (or "failure_first")
    t.plot("curve.png"); t.to_html("curve.html")

It reuses work: the analysis runs stage by stage (:data:`facegen.analysis.STAGES`), so the
stages before the first one that reads the swept parameter run once per face, not once per
value (:func:`first_stage` says which stage that is; a parameter of the maps stage, such as
``eyes.canny_low``, reruns from the maps). Faces are spread over local worker processes or a
Dask cluster by the engine of ``facegen batch`` (``workers``, ``scheduler``).
"""

from __future__ import annotations

import builtins
import dataclasses
import itertools
import math
import re
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from facegen.analysis.pipeline import run_stage, start
from facegen.analysis.records import STAGES
from facegen.errors import FaceGenError, FeatureNotFoundError, InvalidParamsError
from facegen.params import Params

__all__ = [
    "CRITERIA",
    "TUNE_GROUPS",
    "TuneResult",
    "extract_zip",
    "first_stage",
    "parse_name",
    "sweep_values",
    "tune",
]

#: Named criteria: the best value has the smallest key (ties: the start value if it ties, else
#: the first). ``mean_nme``: the NME over every
#: scored point of every face (NaN, nothing found, counts as worst); ``failure_first``: the
#: lowest failure rate, ties broken by that NME.
CRITERIA: dict[str, Callable[[Mapping[str, Any]], tuple[float, ...]]] = {
    "mean_nme": lambda row: (_finite(row["nme"]),),
    "failure_first": lambda row: (_finite(row["failure_rate"]), _finite(row["nme"])),
}

#: The groups of the table's ``nme_<group>`` / ``fail_<group>`` columns (evaluate's groups).
TUNE_GROUPS: tuple[str, ...] = ("brows", "eyes", "nose", "mouth", "face")

#: Parameter stage -> the analysis stage that reads it first. A stage not listed here is
#: taken to matter from the start (:func:`facegen.analysis.start`): every stage reruns. That
#: holds for the working resolution ``work`` and the face prior ``detect``, for ``skin``,
#: ``cleanup`` and ``face`` too (start's face candidates, facegen.find_faces, are the skin
#: components, and they choose the working crop), and for ``points`` and anything newer.
_FIRST_STAGE = {"eyes": "eyes", "brows": "brows", "mouth": "mouth", "nose": "nose"}
#: Fields that an earlier analysis stage reads: the maps stage computes Canny (eyes), the lip
#: colour masks and MouthMap (mouth), the vertical Sobel (nose) and its box (mouth.maps_below).
_MAPS_FIELDS = {
    "eyes": ("canny_low", "canny_high"),
    "mouth": ("lip_locus_upper", "lip_locus_lower", "min_r_minus_g", "min_r_minus_b", "min_g",
              "min_b", "eta_factor", "maps_below"),
    "nose": ("sobel_ksize",),
}
#: Parameter stages that do not change the points (nothing to tune against references).
_NOT_ANALYSIS = ("warp",)

_NAME = re.compile(r"([a-z_]+)\.([a-z0-9_]+)(?:\[(\d+)\])?")
_START = "start"   # the pseudo-step before the stages: start() (working copy, face prior)


def _finite(v: Any) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.inf
    return v if math.isfinite(v) else math.inf


# --- parameter names and values --------------------------------------------------------------

@dataclass(frozen=True)
class Axis:
    """One swept parameter: ``stage.field`` (``[index]`` of a tuple field) and its values."""

    name: str
    stage: str
    field: str
    index: int | None
    values: tuple[Any, ...]

    def apply(self, params: Params, value: Any) -> Params:
        if self.index is None:
            return params.replace(**{self.stage: {self.field: value}})
        cur = list(getattr(getattr(params, self.stage), self.field))
        cur[self.index] = value
        return params.replace(**{self.stage: {self.field: tuple(cur)}})

    def current(self, params: Params) -> Any:
        v = getattr(getattr(params, self.stage), self.field)
        return v if self.index is None else v[self.index]


def parse_name(name: str, params: Params | None = None) -> tuple[str, str, int | None]:
    """Split a dotted parameter name: ``"eyes.canny_low"`` -> ``("eyes", "canny_low", None)``;
    ``"skin.cb_range[0]"`` -> ``("skin", "cb_range", 0)`` (one bound of a range).

    Raises
    ------
    InvalidParamsError
        Not ``STAGE.FIELD``, an unknown stage or field, an index on a plain value or out of
        the tuple, or a parameter that does not change the points (``warp.*``).
    """
    params = params or Params()
    stages = [f.name for f in dataclasses.fields(params)]
    m = _NAME.fullmatch(str(name).strip()) if isinstance(name, str) else None
    if m is None:
        raise InvalidParamsError(
            f"parameter name {name!r} must be STAGE.FIELD (e.g. eyes.canny_low, or "
            "skin.cb_range[0] for one bound); stages: " + ", ".join(stages))
    stage, fld, idx = m.group(1), m.group(2), m.group(3)
    if stage not in stages:
        raise InvalidParamsError(f"unknown parameter {name!r}: no stage {stage!r}; stages: "
                                 + ", ".join(stages))
    if stage in _NOT_ANALYSIS:
        raise InvalidParamsError(f"{name} does not change the feature points (it is a "
                                 "deformation parameter); tune a parameter of an analysis stage")
    obj = getattr(params, stage)
    fields = [f.name for f in dataclasses.fields(obj)]
    if fld not in fields:
        raise InvalidParamsError(f"unknown parameter {name!r}: {stage} has "
                                 + ", ".join(fields))
    cur = getattr(obj, fld)
    if idx is not None:
        if not isinstance(cur, tuple) or not cur or isinstance(cur[0], tuple):
            raise InvalidParamsError(f"{name}: {stage}.{fld} is not a list of numbers; drop "
                                     "the [index]")
        if int(idx) >= len(cur):
            raise InvalidParamsError(f"{name}: {stage}.{fld} has {len(cur)} values "
                                     f"(index 0..{len(cur) - 1})")
        return stage, fld, int(idx)
    return stage, fld, None


def first_stage(name: str) -> str | None:
    """The first analysis stage (:data:`facegen.analysis.STAGES`) that reads a parameter:
    every stage before it gives the same result whatever the parameter's value, so a sweep
    runs those once per face. ``None``: the parameter matters from the start (``work.*``,
    ``detect.*``, ``skin.*``, ``cleanup.*``, ``face.*``: the face candidates of
    :func:`facegen.analysis.start` use them; ``points.*``).

    >>> first_stage("eyes.eyemap_threshold"), first_stage("eyes.canny_low")
    ('eyes', 'maps')
    """
    stage, fld, _ = parse_name(name)
    if fld in _MAPS_FIELDS.get(stage, ()):
        return "maps" if "maps" in STAGES else None
    s = _FIRST_STAGE.get(stage)
    return s if s in STAGES else None


def _check_value(name: str, value: Any, cur: Any) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise InvalidParamsError(f"{name}: value {value!r} is not a finite number")
    if isinstance(cur, (int, float)) and not isinstance(cur, bool) and \
            isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = _declared_range(name)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise InvalidParamsError(f"{name}: value {value:g} is outside its range "
                                     f"[{lo:g}, {hi:g}]")


def _declared_range(name: str) -> tuple[float | None, float | None]:
    """The parameter's declared bounds (facegen.params.field_spec, when this build has it):
    a number's, or one bound's of a range parameter; (None, None) otherwise."""
    from facegen import params as params_mod

    fn = getattr(params_mod, "field_spec", None)
    if fn is None:
        return None, None
    stage, fld, idx = parse_name(name)
    try:
        spec = fn(stage, fld)
    except FaceGenError:
        return None, None
    kind = getattr(spec, "kind", None)
    if kind in ("float", "int") or (kind == "range" and idx is not None):
        lo, hi = spec.lo, spec.hi
        if isinstance(lo, (int, float)) and isinstance(hi, (int, float)):
            return float(lo), float(hi)
    return None, None


def sweep_values(name: str, lo: float, hi: float, count: int,
                 params: Params | None = None) -> list[Any]:
    """``count`` evenly spaced values from ``lo`` to ``hi`` (both included) for a numeric
    parameter; whole numbers for an integer parameter (rounded, repeats dropped).

    Raises
    ------
    InvalidParamsError
        An unknown name, a parameter that is not a number (give its values instead), a
        non-finite bound, ``lo >= hi`` or ``count < 2``.
    """
    params = params or Params()
    stage, fld, idx = parse_name(name, params)
    cur = getattr(getattr(params, stage), fld)
    if idx is not None:
        cur = cur[idx]
    if isinstance(cur, bool) or not isinstance(cur, (int, float)):
        kind = "true/false" if isinstance(cur, bool) else type(cur).__name__
        raise InvalidParamsError(f"{name} is {kind}, not a number: give its values "
                                 "(--values) instead of a range")
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise InvalidParamsError(f"{name}: the range must be two numbers, got "
                                 f"{lo!r} {hi!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InvalidParamsError(f"{name}: the range {lo:g} {hi:g} is not finite")
    if not lo < hi:
        raise InvalidParamsError(f"{name}: the range needs LO < HI, got {lo:g} {hi:g}")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 2:
        raise InvalidParamsError(f"{name}: the count must be a whole number >= 2, got {count!r}")
    grid = np.linspace(lo, hi, int(count))
    if isinstance(cur, int):
        out: list[Any] = []
        for v in np.round(grid).astype(int).tolist():
            if v not in out:
                out.append(int(v))
        return out
    return [float(v) for v in grid]


def _axis(name: str, values: Any, params: Params) -> Axis:
    stage, fld, idx = parse_name(name, params)
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
        raise InvalidParamsError(f"{name}: give at least one value (a list), got {values!r}")
    ax = Axis(name.strip(), stage, fld, idx, tuple(values))
    cur = ax.current(params)
    seen = []
    for v in ax.values:
        _check_value(ax.name, v, cur)
        try:
            p = ax.apply(params, v)
        except InvalidParamsError as exc:
            raise InvalidParamsError(f"{ax.name}: bad value {v!r}: {exc}") from None
        norm = ax.current(p)   # as the parameter holds it (int -> float, list -> tuple)
        if norm in seen:
            raise InvalidParamsError(f"{ax.name}: the value {v!r} is given twice")
        seen.append(norm)
    return dataclasses.replace(ax, values=tuple(seen))


def _as_params(params: Any) -> Params:
    if params is None:
        return Params()
    if isinstance(params, Params):
        return params
    if isinstance(params, str) and not params.lower().endswith(".json") and \
            "{" not in params:
        from facegen.params import params_for_mode

        return params_for_mode(params)
    if isinstance(params, (str, Path)):
        path = Path(params)
        if not path.is_file():
            raise InvalidParamsError(f"no such parameter file: {path}")
        return Params.from_json(path)
    if isinstance(params, Mapping):
        return Params.from_dict(dict(params))
    raise InvalidParamsError(f"params must be Params, a mode name, a JSON file or a dict; "
                             f"got {type(params).__name__}")


# --- the set of faces ------------------------------------------------------------------------

@dataclass(frozen=True)
class _Face:
    """One face of the set: its id, the image (a path or an array; None: no image for this
    reference) and the reference points (already read)."""

    input: str                     # the face id (also the batch engine's job key)
    image: Any
    ref: Any
    outputs: tuple = (("tune", ""),)   # one pseudo output: the engine reports a dead worker
    rel: str = ""


def _faces(images: Any, refs: Any) -> tuple[list[_Face], list[tuple[str, str]]]:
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
        faces.append(_Face(stem, img_src.get(stem), ref, rel=stem))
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


# --- the work of one face --------------------------------------------------------------------

@dataclass(frozen=True)
class _Plan:
    """What every face goes through: the base parameters, the axes, from which step each axis
    reruns, and the scoring options. Picklable (it travels to worker processes)."""

    params: Params
    axes: tuple[Axis, ...]
    starts: tuple[int, ...]        # per axis: the index in _steps() from which it reruns
    score_kwargs: tuple[tuple[str, Any], ...] = ()

    # the engine's Pipeline protocol (facegen.batch): only fingerprint is ever called here
    def fingerprint(self) -> str:
        return repr(self)


def _steps() -> tuple[str, ...]:
    return (_START, *STAGES)


def _failure_status(exc: BaseException) -> str:
    """The status facegen.evaluate.evaluate_dirs records for an analysis that raised."""
    return (f"analysis failed: {type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}")


@dataclass
class _State:
    a: Any = None                  # the Analysis so far (None before start)
    next: int = 0                  # index in _steps() of the next step to run
    failed: str = ""               # the status, when a step raised
    seconds: float = 0.0           # time of the steps along this chain


def _advance(state: _State, image: np.ndarray, params: Params, upto: int) -> _State:
    """Run the steps ``state.next .. upto - 1`` with ``params``, as analyze(partial=True)."""
    steps = _steps()
    if state.failed or state.next >= upto:
        return state
    a, secs = state.a, state.seconds
    for i in builtins.range(state.next, upto):
        t0 = time.perf_counter()
        try:
            if steps[i] == _START:
                a = start(image, params)
            else:
                try:
                    a = run_stage(a, steps[i], params)
                except FeatureNotFoundError as exc:   # what analyze(partial=True) does
                    a = exc.partial
                    a.errors.append(exc)
                    exc.partial = None
                    a.done = a.done + (steps[i],)
        except Exception as exc:
            return _State(None, upto, _failure_status(exc), secs + time.perf_counter() - t0)
        secs += time.perf_counter() - t0
    return _State(a, upto, "", secs)


def _point_rows(pred: Any, ref: Any, image: str, status: str,
                include_corrections: bool) -> list[tuple]:
    """The rows facegen.evaluate.point_table makes (in POINT_COLUMNS order), as tuples: the
    same points, the same arithmetic, without a DataFrame per face and value (the sweep makes
    one per value, over every face). ``pred`` None: nothing found (every point a failure)."""
    from facegen.points import POINT_SPECS
    from facegen.tools.evaluate import normalizer, point_names

    norm = normalizer(ref)
    rmeta = ref.meta
    pmeta = pred.meta if pred is not None else {}
    rows = []
    for n in point_names(include_corrections, None):
        if n not in ref or rmeta[n].source in ("estimated",):
            continue
        rx, ry = ref[n]
        found = pred is not None and n in pred
        px, py = pred[n] if found else (math.nan, math.nan)
        err = math.hypot(px - rx, py - ry) if found else math.nan
        rows.append((image, n, POINT_SPECS[n].group, rx, ry, px, py, found, err,
                     100.0 * err / norm, rmeta[n].source, pmeta[n].source if found else "",
                     norm, status))
    return rows


def _sweep_face(image: np.ndarray, face: _Face, plan: _Plan) -> list[tuple]:
    """Every combination of the axes' values on one face, sharing the steps before each axis's
    first step. Returns, in itertools.product order, ``(point rows, face found, seconds)``."""
    corr = bool(dict(plan.score_kwargs).get("include_corrections", False))
    n_steps = len(_steps())
    order = sorted(builtins.range(len(plan.axes)), key=lambda k: plan.starts[k])
    results: dict[tuple[int, ...], tuple] = {}

    def rec(depth: int, state: _State, params: Params, chosen: dict[int, int]) -> None:
        if depth == len(order):
            st = _advance(state, image, params, n_steps)
            key = tuple(chosen[k] for k in builtins.range(len(plan.axes)))
            if st.failed:
                results[key] = (_point_rows(None, face.ref, face.input, st.failed, corr),
                                False, st.seconds)
            else:
                t0 = time.perf_counter()
                rows = _point_rows(st.a.points, face.ref, face.input, "ok", corr)
                results[key] = (rows, st.a.face is not None,
                                st.seconds + time.perf_counter() - t0)
            return
        k = order[depth]
        ax = plan.axes[k]
        shared = _advance(state, image, params, plan.starts[k])
        for j, v in enumerate(ax.values):
            rec(depth + 1, shared, ax.apply(params, v), {**chosen, k: j})

    rec(0, _State(), plan.params, {})
    return [results[key] for key in itertools.product(*(builtins.range(len(ax.values))
                                                         for ax in plan.axes))]


def _failed_face(face: _Face, plan: _Plan, status: str) -> list[tuple]:
    corr = bool(dict(plan.score_kwargs).get("include_corrections", False))
    rows = _point_rows(None, face.ref, face.input, status, corr)
    return [(rows, False, 0.0)] * math.prod(len(ax.values) for ax in plan.axes)


def _tune_job(face: _Face, plan: _Plan) -> list[dict[str, Any]]:
    """The engine's job function (facegen.batch executors): one face, every value. Never
    raises for a bad input: an image that cannot be read fails every value."""
    from facegen.io import load_image

    t0 = time.perf_counter()
    try:
        image = face.image if isinstance(face.image, np.ndarray) else load_image(face.image)
    except Exception as exc:
        return [{"status": "ok", "result": _failed_face(face, plan, _failure_status(exc)),
                 "load_s": 0.0}]
    load_s = time.perf_counter() - t0
    return [{"status": "ok", "result": _sweep_face(image, face, plan), "load_s": load_s}]


# --- the result ------------------------------------------------------------------------------

@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per value (per cell of a grid), in sweep order: a column per swept parameter
        (its dotted name), ``nme_<group>`` (% of the outer-eye distance, over the points
        found), ``nme`` (over every point found), ``median``, ``failure_rate`` (% of the
        reference points not found), ``fail_<group>``, ``points_found``, ``points``,
        ``faces_found`` (faces whose face region was found), ``faces``, ``seconds`` (the
        analysis and scoring time of every face at this value, the shared stages included:
        what one analysis per face costs) and ``score`` (the criterion's first key).
    names : tuple of str
        The swept parameters.
    criterion : str
    params : Params
        The parameters the sweep started from.
    per_face : pandas.DataFrame
        One row per value and face: the parameter columns, ``image``, ``nme_<group>``,
        ``fail_<group>``, ``nme_all``, ``fail_all``, ``status``, ``face_found``.
    points : pandas.DataFrame
        Every per-point row (facegen.evaluate.POINT_COLUMNS) of every value, with the
        parameter columns.
    elapsed : float
        Wall time of the sweep, seconds.
    skipped : list of (str, str)
        References left out, with the reason.
    reuse : bool
        Whether the stages before the parameter's first stage ran once per face.
    """

    table: Any
    names: tuple[str, ...]
    criterion: str
    params: Params
    per_face: Any
    points: Any
    elapsed: float = 0.0
    skipped: list[tuple[str, str]] = field(default_factory=list)
    reuse: bool = True
    _axes: tuple[Axis, ...] = ()
    _best_index: int = 0

    @property
    def best_index(self) -> int:
        """Row of :attr:`table` with the lowest criterion; on ties the start value's row when
        it is among them (no move without evidence), else the first."""
        return self._best_index

    @property
    def best_row(self):
        return self.table.iloc[self._best_index]

    @property
    def best(self) -> Any:
        """The best value (a tuple of values for a grid)."""
        vals = tuple(ax.values[i] for ax, i in zip(self._axes, self._combo(self._best_index),
                                                     strict=True))
        return vals[0] if len(vals) == 1 else vals

    @property
    def best_params(self) -> Params:
        """:attr:`params` with the best value(s)."""
        return self.params_at(self._best_index)

    @property
    def current(self) -> Any:
        """The value(s) in :attr:`params` (where the sweep started)."""
        vals = tuple(ax.current(self.params) for ax in self._axes)
        return vals[0] if len(vals) == 1 else vals

    def with_criterion(self, criterion: str | Callable[[Mapping[str, Any]], Any]
                       ) -> TuneResult:
        """The same sweep judged by another criterion (nothing reruns): a new TuneResult whose
        ``best`` and ``score`` follow ``criterion``."""
        key = _criterion_key(criterion)
        rows = self.table.to_dict("records")
        keys = [tuple(float(x) for x in np.atleast_1d(key(r))) for r in rows]
        table = self.table.copy()
        table["score"] = [k[0] if math.isfinite(k[0]) else math.nan for k in keys]
        best = _pick_best(keys, self._current_rows())
        name = criterion if isinstance(criterion, str) else getattr(criterion, "__name__",
                                                                    "custom")
        return dataclasses.replace(self, table=table, criterion=name, _best_index=best)

    def params_at(self, row: int) -> Params:
        """:attr:`params` with the value(s) of row ``row`` of :attr:`table`."""
        p = self.params
        for ax, i in zip(self._axes, self._combo(row), strict=True):
            p = ax.apply(p, ax.values[i])
        return p

    def _combo(self, row: int) -> tuple[int, ...]:
        return next(itertools.islice(itertools.product(
            *(builtins.range(len(ax.values)) for ax in self._axes)), row, None))

    def summary(self) -> str:
        """A few lines for the terminal: the best value against the starting one."""
        best = self.best_row
        lines = [f"{len(self.table)} value(s) x {int(self.table['faces'].iloc[0])} face(s) "
                 f"in {self.elapsed:.1f} s; criterion {self.criterion}"]
        cur_rows = self._current_rows()
        if cur_rows:
            c = self.table.iloc[cur_rows[0]]
            lines.append(f"start   {_fmt_values(self.names, self.current)}: NME "
                         f"{_f(c['nme'])} %, failure {_f(c['failure_rate'])} %")
        else:
            lines.append(f"start   {_fmt_values(self.names, self.current)} (not among the "
                         "values swept)")
        lines.append(f"best    {_fmt_values(self.names, self.best)}: NME {_f(best['nme'])} %, "
                     f"failure {_f(best['failure_rate'])} %, faces found "
                     f"{int(best['faces_found'])}/{int(best['faces'])}")
        return "\n".join(lines)

    def _current_rows(self) -> list[int]:
        cur = self.current if len(self._axes) > 1 else (self.current,)
        out = []
        for r in builtins.range(len(self.table)):
            combo = self._combo(r)
            if all(ax.values[i] == c for ax, i, c in zip(self._axes, combo, cur, strict=True)):
                out.append(r)
        return out

    def plot(self, path: str | Path | None = None) -> np.ndarray:
        """The error curves (one parameter) or heat maps (a grid) as an RGB image drawn with
        OpenCV; also written to ``path`` (PNG) when given. See :func:`plot_curves`."""
        img = plot_curves(self)
        if path is not None:
            from facegen.io import save_image

            save_image(path, img)
        return img

    def figure(self):
        """The same as an interactive plotly Figure."""
        return plotly_figure(self)

    def to_html(self, path: str | Path | None = None, *, include_plotlyjs: Any = True) -> str:
        """The plotly figure as a standalone HTML page (plotly.js embedded: it opens offline);
        also written to ``path`` when given."""
        html = self.figure().to_html(include_plotlyjs=include_plotlyjs, full_html=True)
        if path is not None:
            write_text(path, html)
        return html

    def to_csv(self, path: str | Path) -> None:
        """Write :attr:`table` as CSV (atomically)."""
        import io as _io

        buf = _io.StringIO()
        self.table.to_csv(buf, index=False)
        write_text(path, buf.getvalue())


def write_text(path: str | Path, text: str) -> None:
    import os
    import tempfile

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)   # mkstemp makes 0600; an ordinary file instead
        os.replace(tmp, path)
    except OSError as exc:
        raise InvalidParamsError(f"cannot write {path}: {exc.strerror or exc}") from None


def _f(v: Any) -> str:
    return "-" if not (isinstance(v, (int, float)) and math.isfinite(v)) else f"{v:.2f}"


def _fmt_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(_fmt_value(x) for x in v) + ")"
    return str(v)


def _fmt_values(names: Sequence[str], values: Any) -> str:
    values = values if len(names) > 1 else (values,)
    return ", ".join(f"{n}={_fmt_value(v)}" for n, v in zip(names, values, strict=True))


# --- the driver ------------------------------------------------------------------------------

def _per_face(points, names: Sequence[str], face_found: list[bool]):
    """Per value and face: ``nme_<group>``, ``fail_<group>``, ``nme_all``, ``fail_all`` (as
    facegen.evaluate.by_image gives them), ``status`` and ``face_found``."""
    import pandas as pd

    keys = [*names, "image"]
    df = points[[*keys, "group", "found", "error_pct", "status"]].copy()
    df["err_found"] = df["error_pct"].where(df["found"])
    both = pd.concat([df, df.assign(group="all")], ignore_index=True)
    g = both.groupby([*keys, "group"], sort=False, dropna=False)
    agg = g.agg(nme=("err_found", "mean"), n=("found", "size"), k=("found", "sum"))
    agg["fail"] = 100.0 * (agg["n"] - agg["k"]) / agg["n"]
    wide = agg[["nme", "fail"]].unstack("group")
    order = [x for x in (*TUNE_GROUPS, "all") if x in wide.columns.get_level_values(1)]
    out = pd.DataFrame(index=wide.index)
    for grp in order:
        out[f"nme_{grp}"] = wide[("nme", grp)]
        out[f"fail_{grp}"] = wide[("fail", grp)]
    out["status"] = df.groupby(keys, sort=False, dropna=False)["status"].first()
    out = out.reset_index()
    out["face_found"] = face_found
    return out


def _aggregate(faces: list[_Face], per_face_results: list[list[tuple]], plan: _Plan,
               criterion: str | Callable) -> tuple[Any, Any, Any, int]:
    import pandas as pd

    from facegen.tools.evaluate import POINT_COLUMNS, summarize

    names = [ax.name for ax in plan.axes]
    combos = list(itertools.product(*(ax.values for ax in plan.axes)))
    rows, point_tables, found_flags = [], [], []
    for c, values in enumerate(combos):
        res = [per_face_results[f][c] for f in builtins.range(len(faces))]
        t = pd.DataFrame([r for rr, _, _ in res for r in rr], columns=POINT_COLUMNS)
        t["found"] = t["found"].astype(bool)
        s = summarize(t)
        row: dict[str, Any] = dict(zip(names, values, strict=True))
        for g in TUNE_GROUPS:
            row[f"nme_{g}"] = float(s.loc[g, "nme"]) if g in s.index else math.nan
        row["nme"] = float(s.loc["all", "nme"])
        row["median"] = float(s.loc["all", "median"])
        row["failure_rate"] = float(s.loc["all", "failure_rate"])
        for g in TUNE_GROUPS:
            row[f"fail_{g}"] = float(s.loc[g, "failure_rate"]) if g in s.index else math.nan
        row["points_found"] = int(s.loc["all", "n_found"])
        row["points"] = int(s.loc["all", "n_ref"])
        row["faces_found"] = int(sum(bool(r[1]) for r in res))
        row["faces"] = len(faces)
        row["seconds"] = float(sum(float(r[2]) for r in res))
        rows.append(row)
        for n, v in zip(reversed(names), reversed(values), strict=True):
            t.insert(0, n, [v] * len(t))
        point_tables.append(t)
        found_flags += [bool(r[1]) for r in res if r[0]]
    table = pd.DataFrame(rows)
    key = _criterion_key(criterion)
    keys = [tuple(float(x) for x in np.atleast_1d(key(r))) for r in rows]
    table["score"] = [k[0] if math.isfinite(k[0]) else math.nan for k in keys]
    start = tuple(ax.current(plan.params) for ax in plan.axes)
    best = _pick_best(keys, [i for i, v in enumerate(combos) if tuple(v) == start])
    points = pd.concat(point_tables, ignore_index=True)
    return table, _per_face(points, names, found_flags), points, best


def _pick_best(keys: Sequence[tuple[float, ...]], start_rows: Sequence[int]) -> int:
    """The row of the smallest key; on ties the start value's row if it ties, else the first."""
    low = min(keys)
    for i in start_rows:
        if keys[i] == low:
            return i
    return keys.index(low)


def _criterion_key(criterion: str | Callable) -> Callable[[Mapping[str, Any]], Any]:
    if isinstance(criterion, str):
        if criterion not in CRITERIA:
            raise InvalidParamsError(f"unknown criterion {criterion!r}; choose from "
                                     + ", ".join(CRITERIA))
        return CRITERIA[criterion]
    if not callable(criterion):
        raise InvalidParamsError("criterion must be a name or a callable")
    return criterion


def _iter_engine(faces: Sequence[_Face], plan: _Plan, workers: int, scheduler: str | None):
    from facegen.tools import batch

    stop = batch.Stop()
    if scheduler is not None:
        return batch.iter_dask(faces, plan, scheduler, stop, fn=_tune_job), stop
    if workers > 1 and len(faces) > 1:
        return batch.iter_pool(faces, plan, min(workers, len(faces)), stop, fn=_tune_job), stop
    return batch.iter_inprocess(faces, plan, stop, fn=_tune_job), stop


def tune(images: Any, refs: Any = None, param: str | Mapping[str, Sequence[Any]] | None = None,
         values: Sequence[Any] | None = None, *, range: tuple[float, float] | None = None,
         count: int | None = None, params: Any = None,
         criterion: str | Callable[[Mapping[str, Any]], Any] = "mean_nme", workers: int = 1,
         scheduler: str | None = None, progress: bool = False, reuse: bool = True,
         include_corrections: bool = False,
         on_face: Callable[[int, int], None] | None = None) -> TuneResult:
    """Sweep one parameter (or a grid over two) over a set of faces and score every value.

    Parameters
    ----------
    images : path, list of paths or dict id -> image
        A folder of images (matched to the references by name, as ``facegen evaluate``
        does), image files, or ids mapped to RGB arrays or paths.
    refs : path or dict id -> points, optional
        A folder of reference point files in any format ``facegen evaluate`` reads, or ids
        mapped to FeaturePoints / files / 68-point arrays. Default: the ``images`` folder
        (a ``facegen synth`` folder holds both).
    param : str or dict
        A dotted name (``"eyes.canny_low"``; ``"skin.cb_range[0]"`` for one bound), or a
        dict of one or two names -> lists of values (a grid).
    values : sequence, optional
        The values of ``param``; or give ``range`` and ``count``.
    range : (lo, hi), optional
        With ``count``: ``count`` evenly spaced values, both ends included (whole numbers
        for an integer parameter). Only for numeric parameters.
    count : int, optional
    params : Params, mode name, JSON path or dict, optional
        Where the sweep starts (every other parameter keeps its value); ``"paper"``,
        ``"classic"`` or ``"robust"`` pick :func:`facegen.params_for_mode`. Default ``Params()``,
        the robust mode.
    criterion : {"mean_nme", "failure_first"} or callable
        How :attr:`TuneResult.best` is chosen: the row with the smallest key (on ties the
        start value when it ties, else the first); a callable gets a table row and returns a
        number or tuple.
    workers : int, optional
        1: in this process; N > 1: N local worker processes (0: one per CPU), one face per job.
    scheduler : str, optional
        A Dask scheduler address: the faces go to that cluster (``facegen[dask]``).
    progress : bool, optional
        A tqdm progress bar on stderr, one step per face.
    reuse : bool, optional
        Run the stages before the parameter's first stage once per face (default). False
        reruns every stage for every value (the same numbers, for the benchmark).
    include_corrections : bool, optional
        Also score the Table 1 correction points (as ``facegen evaluate --corrections``).
    on_face : callable, optional
        Called with (faces done, faces in all) after each face (the workbench's progress).

    Returns
    -------
    TuneResult

    Raises
    ------
    InvalidParamsError
        A bad name, value, range, count, criterion, worker count, folder or parameter file,
        before any work starts (one line naming it).
    FaceGenError
        The Dask scheduler cannot be reached.

    Notes
    -----
    Each value's numbers are those of ``facegen.evaluate.evaluate_dirs`` run with that value
    (``analyze(image, params, partial=True)`` per face, the same scoring); only the order of
    the work differs.
    """
    t_start = time.perf_counter()
    base = _as_params(params)
    if param is None:
        raise InvalidParamsError("give the parameter to sweep, e.g. 'eyes.canny_low'")
    if isinstance(param, Mapping):
        if values is not None or range is not None or count is not None:
            raise InvalidParamsError("with a dict of parameters give their values in the dict, "
                                     "not values/range/count")
        if not 1 <= len(param) <= 2:
            raise InvalidParamsError(f"sweep one parameter or a grid over two; got "
                                     f"{len(param)}: {', '.join(map(str, param))}")
        spec = {str(k): list(v) if isinstance(v, (list, tuple)) else v for k, v in param.items()}
    else:
        if values is not None and (range is not None or count is not None):
            raise InvalidParamsError(f"{param}: give values or a range with a count, not both")
        if values is None:
            if range is None or count is None:
                raise InvalidParamsError(f"{param}: give values, or a range (lo, hi) and a "
                                         "count")
            if isinstance(range, (str, bytes)) or not isinstance(range, Sequence) or \
                    len(range) != 2:
                raise InvalidParamsError(f"{param}: the range must be (lo, hi), got {range!r}")
            values = sweep_values(param, range[0], range[1], count, base)
        spec = {param: list(values) if isinstance(values, (list, tuple)) else values}
    axes = tuple(_axis(n, v, base) for n, v in spec.items())
    if len(axes) == 2 and (axes[0].stage, axes[0].field, axes[0].index) == \
            (axes[1].stage, axes[1].field, axes[1].index):
        raise InvalidParamsError(f"a grid needs two different parameters, got {axes[0].name} "
                                 "twice")
    if isinstance(criterion, str) and criterion not in CRITERIA:
        raise InvalidParamsError(f"unknown criterion {criterion!r}; choose from "
                                 + ", ".join(CRITERIA))
    if not isinstance(criterion, str) and not callable(criterion):
        raise InvalidParamsError("criterion must be a name or a callable")
    if scheduler is None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise InvalidParamsError(f"workers must be a whole number >= 0, got {workers!r}")
        import os

        workers = workers or os.cpu_count() or 1
    steps = _steps()
    starts = []
    for ax in axes:
        s = first_stage(ax.name) if reuse else None
        starts.append(steps.index(s) if s is not None else 0)
    plan = _Plan(base, axes, tuple(starts),
                 (("include_corrections", bool(include_corrections)),))
    faces, skipped = _faces(images, refs)

    results: list[list[tuple] | None] = [None] * len(faces)
    todo: list[_Face] = []
    index = {}
    for i, f in enumerate(faces):
        if f.image is None:   # a reference without an image: every point missing
            results[i] = _failed_face(f, plan, "no prediction")
        else:
            todo.append(f)
            index[f.input] = i
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="face", desc="facegen tune", file=sys.stderr,
                   dynamic_ncols=True, mininterval=0.5)
    done = 0
    if todo:
        from facegen.tools import batch

        it, stop = _iter_engine(todo, plan, workers, scheduler)
        try:
            with batch.graceful_ctrl_c(stop):
                for job, rows in it:
                    row = rows[0] if rows else {"status": "failed",
                                                "error": "internal error: no result"}
                    i = index[job.input]
                    if row.get("status") == "ok" and "result" in row:
                        results[i] = row["result"]
                    else:   # the worker died: every value fails on this face
                        results[i] = _failed_face(job, plan,
                                                  f"analysis failed: {row.get('error', '')}")
                    done += 1
                    if bar is not None:
                        bar.update(1)
                    if on_face is not None:
                        on_face(done, len(todo))
        finally:
            if bar is not None:
                bar.close()
            if hasattr(it, "close"):
                it.close()
        if stop.requested:
            raise KeyboardInterrupt
    table, per_face, points, best = _aggregate(faces, results, plan, criterion)
    name = criterion if isinstance(criterion, str) else getattr(criterion, "__name__", "custom")
    return TuneResult(table=table, names=tuple(ax.name for ax in axes), criterion=name,
                      params=base, per_face=per_face, points=points,
                      elapsed=time.perf_counter() - t_start, skipped=skipped, reuse=reuse,
                      _axes=axes, _best_index=best)


# --- pictures --------------------------------------------------------------------------------

#: Colours of the groups (RGB), the same in the PNG and the HTML; "all" is black.
GROUP_COLORS = {"brows": (148, 103, 189), "eyes": (31, 119, 180), "nose": (44, 160, 44),
                "mouth": (214, 39, 40), "face": (255, 127, 14), "all": (20, 20, 20)}


def _x_positions(values: Sequence[Any]) -> tuple[list[float], bool]:
    """Numeric x of the values (their own numbers), or equally spaced for categories."""
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric and len(values) > 1:
        return [float(v) for v in values], True
    return [float(i) for i in builtins.range(len(values))], False


def _ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    if not hi > lo:
        return [lo]
    raw = (hi - lo) / n
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    out = []
    v = first
    while v <= hi + 1e-9 * step:
        out.append(round(v, 12))
        v += step
    return out


def plot_curves(result: TuneResult) -> np.ndarray:
    """The PNG chart of a sweep, drawn with OpenCV (no browser, no kaleido).

    One parameter: two panels over the values, the NME per group (thin) and over every point
    (thick black) above, the failure rates below; a dashed grey line at the starting value and
    a red ring at the best. A grid: heat maps of the NME and of the failure rate, the best
    cell framed in red and the starting cell in white.

    Returns
    -------
    ndarray, uint8 (H, W, 3), RGB
    """
    if len(result.names) == 2:
        return _plot_grid(result)
    return _plot_line(result)


def _plot_line(result: TuneResult) -> np.ndarray:
    import cv2

    t = result.table
    name = result.names[0]
    vals = list(t[name])
    xs, numeric = _x_positions(vals)
    W, H = 980, 720
    img = np.full((H, W, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    black, grey, light = (30, 30, 30), (150, 150, 150), (225, 225, 225)
    x0, x1 = 80, W - 170
    panels = [("NME, % of the outer-eye distance", "nme", 60, 330),
              ("failure rate, % of the reference points", "fail", 400, 650)]
    xlo, xhi = min(xs), max(xs)
    if xhi == xlo:
        xlo, xhi = xlo - 1, xhi + 1
    pad = 0.04 * (xhi - xlo)
    xlo, xhi = xlo - pad, xhi + pad

    def xpos(x: float) -> int:
        return int(round(x0 + (x1 - x0) * (x - xlo) / (xhi - xlo)))

    cur_rows = result._current_rows()
    cur_x = xs[cur_rows[0]] if cur_rows else None
    if cur_x is None and numeric:
        c = result.current
        if isinstance(c, (int, float)) and not isinstance(c, bool) and xlo <= c <= xhi:
            cur_x = float(c)
    for title, kind, ya, yb in panels:
        cols = ([f"nme_{g}" for g in TUNE_GROUPS] + ["nme"]) if kind == "nme" else \
            ([f"fail_{g}" for g in TUNE_GROUPS] + ["failure_rate"])
        data = [v for c in cols for v in t[c].tolist() if isinstance(v, float) and math.isfinite(v)]
        top = max([1.0] + data) * 1.08
        ticks = _ticks(0.0, top, 5)
        top = max(top, ticks[-1])

        def ypos(v: float, ya=ya, yb=yb, top=top) -> int:
            return int(round(yb - (yb - ya) * v / top))

        for tv in ticks:
            y = ypos(tv)
            cv2.line(img, (x0, y), (x1, y), light, 1)
            cv2.putText(img, f"{tv:g}", (x0 - 48, y + 5), font, 0.42, black, 1, cv2.LINE_AA)
        cv2.rectangle(img, (x0, ya), (x1, yb), grey, 1)
        cv2.putText(img, title, (x0, ya - 10), font, 0.5, black, 1, cv2.LINE_AA)
        if cur_x is not None:
            xc = xpos(cur_x)
            for y in builtins.range(ya, yb, 10):
                cv2.line(img, (xc, y), (xc, min(y + 5, yb)), grey, 1)
        for c in cols:
            g = c.split("_", 1)[1] if c.startswith(("nme_", "fail_")) else "all"
            color = GROUP_COLORS.get(g, black)
            thick = 3 if g == "all" else 1
            pts = [(xpos(x), ypos(v)) for x, v in zip(xs, t[c].tolist(), strict=True)
                   if isinstance(v, float) and math.isfinite(v)]
            for p, q in itertools.pairwise(pts):
                cv2.line(img, p, q, color, thick, cv2.LINE_AA)
            for p in pts:
                cv2.circle(img, p, 3 if g == "all" else 2, color, -1, cv2.LINE_AA)
        bv = t[cols[-1]].iloc[result.best_index]
        if isinstance(bv, float) and math.isfinite(bv):
            cv2.circle(img, (xpos(xs[result.best_index]), ypos(bv)), 9, (220, 30, 30), 2,
                       cv2.LINE_AA)
    # x ticks
    if numeric:
        xt = _ticks(min(xs), max(xs), 8)
        labels = [(x, f"{x:g}") for x in xt]
    else:
        step = max(1, len(vals) // 10)
        labels = [(x, _fmt_value(v)[:10]) for x, v in zip(xs, vals, strict=True)][::step]
    for x, lab in labels:
        xp = xpos(x)
        cv2.line(img, (xp, 650), (xp, 656), black, 1)
        (tw, _), _ = cv2.getTextSize(lab, font, 0.42, 1)
        cv2.putText(img, lab, (xp - tw // 2, 674), font, 0.42, black, 1, cv2.LINE_AA)
    cv2.putText(img, name, (x0 + (x1 - x0) // 2 - 6 * len(name) // 2, 702), font, 0.55,
                black, 1, cv2.LINE_AA)
    # legend
    lx, ly = x1 + 18, 80
    for g in (*TUNE_GROUPS, "all"):
        color = GROUP_COLORS[g]
        cv2.line(img, (lx, ly), (lx + 26, ly), color, 3 if g == "all" else 2, cv2.LINE_AA)
        cv2.putText(img, "every point" if g == "all" else g, (lx + 34, ly + 5), font, 0.45,
                    black, 1, cv2.LINE_AA)
        ly += 24
    ly += 10
    for y in builtins.range(ly - 8, ly + 8, 6):
        cv2.line(img, (lx + 13, y), (lx + 13, y + 3), grey, 1)
    cv2.putText(img, "start value", (lx + 34, ly + 5), font, 0.45, black, 1, cv2.LINE_AA)
    ly += 26
    cv2.circle(img, (lx + 13, ly), 8, (220, 30, 30), 2, cv2.LINE_AA)
    cv2.putText(img, "best", (lx + 34, ly + 5), font, 0.45, black, 1, cv2.LINE_AA)
    ly += 22
    cv2.putText(img, f"({result.criterion})", (lx + 34, ly + 5), font, 0.4, black, 1,
                cv2.LINE_AA)
    ly += 34
    b = result.best_row
    for line in (f"best {_fmt_value(result.best)}", f"NME {_f(b['nme'])} %",
                 f"fail {_f(b['failure_rate'])} %",
                 f"faces {int(b['faces_found'])}/{int(b['faces'])}"):
        cv2.putText(img, line, (lx, ly), font, 0.45, black, 1, cv2.LINE_AA)
        ly += 20
    return img


def _plot_grid(result: TuneResult) -> np.ndarray:
    import cv2

    t = result.table
    n1, n2 = result.names
    v1, v2 = list(dict.fromkeys(t[n1])), list(dict.fromkeys(t[n2]))
    font = cv2.FONT_HERSHEY_SIMPLEX
    black = (30, 30, 30)
    cell = max(34, min(70, 560 // max(len(v1), len(v2))))
    gw, gh = cell * len(v2), cell * len(v1)
    left, top = 110, 70
    W = left + 2 * gw + 120 + 40
    H = top + gh + 90
    img = np.full((H, W, 3), 255, np.uint8)
    cur = set(result._current_rows())
    for p, (col, title) in enumerate((("nme", "NME %"), ("failure_rate", "failure rate %"))):
        ox = left + p * (gw + 120)
        vals = np.array([_finite(v) for v in t[col]], dtype=float)
        fin = vals[np.isfinite(vals)]
        lo, hi = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
        cv2.putText(img, title, (ox, top - 40), font, 0.55, black, 1, cv2.LINE_AA)
        cv2.putText(img, "(yellow: lowest, dark: highest)", (ox, top - 22), font, 0.38, black, 1,
                    cv2.LINE_AA)
        for r in builtins.range(len(t)):
            i, j = v1.index(t[n1].iloc[r]), v2.index(t[n2].iloc[r])
            x, y = ox + j * cell, top + i * cell
            v = vals[r]
            if math.isfinite(v):
                s = 0.0 if hi == lo else (v - lo) / (hi - lo)
                bgr = cv2.applyColorMap(np.uint8([[round(255 * (1 - s))]]),
                                        cv2.COLORMAP_VIRIDIS)[0, 0]
                color = (int(bgr[2]), int(bgr[1]), int(bgr[0]))
            else:
                color = (200, 200, 200)
            cv2.rectangle(img, (x, y), (x + cell - 1, y + cell - 1), color, -1)
            lab = _f(v if math.isfinite(v) else math.nan)
            lum = 0.3 * color[0] + 0.59 * color[1] + 0.11 * color[2]
            cv2.putText(img, lab[:5], (x + 3, y + cell // 2 + 4), font, 0.36,
                        (255, 255, 255) if lum < 110 else black, 1, cv2.LINE_AA)
            if r in cur:
                cv2.rectangle(img, (x + 1, y + 1), (x + cell - 2, y + cell - 2),
                              (255, 255, 255), 2)
            if r == result.best_index:
                cv2.rectangle(img, (x, y), (x + cell - 1, y + cell - 1), (220, 30, 30), 3)
        for j, v in enumerate(v2):
            cv2.putText(img, _fmt_value(v)[:6], (ox + j * cell + 2, top + gh + 18), font, 0.36,
                        black, 1, cv2.LINE_AA)
        cv2.putText(img, n2, (ox, top + gh + 42), font, 0.45, black, 1, cv2.LINE_AA)
        if p == 0:
            for i, v in enumerate(v1):
                cv2.putText(img, _fmt_value(v)[:8], (ox - 70, top + i * cell + cell // 2 + 4),
                            font, 0.38, black, 1, cv2.LINE_AA)
            cv2.putText(img, n1, (8, top - 6), font, 0.45, black, 1, cv2.LINE_AA)
    cv2.putText(img, f"best (red): {_fmt_values(result.names, result.best)}; start: white",
                (left, H - 14), font, 0.45, black, 1, cv2.LINE_AA)
    return img


def plotly_figure(result: TuneResult):
    """The sweep as an interactive plotly Figure: the per-group NME and failure-rate curves
    (one parameter, starting value dashed, best ringed) or two heat maps (a grid)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    t = result.table

    def rgb(g: str) -> str:
        return "rgb({},{},{})".format(*GROUP_COLORS[g])

    if len(result.names) == 2:
        n1, n2 = result.names
        v1, v2 = list(dict.fromkeys(t[n1])), list(dict.fromkeys(t[n2]))
        fig = make_subplots(rows=1, cols=2, subplot_titles=("NME %", "failure rate %"),
                            horizontal_spacing=0.12)
        for k, col in enumerate(("nme", "failure_rate")):
            z = [[None] * len(v2) for _ in v1]
            for r in builtins.range(len(t)):
                v = t[col].iloc[r]
                z[v1.index(t[n1].iloc[r])][v2.index(t[n2].iloc[r])] = \
                    None if not math.isfinite(v) else float(v)
            fig.add_trace(go.Heatmap(z=z, x=[_fmt_value(v) for v in v2],
                                     y=[_fmt_value(v) for v in v1], colorscale="Viridis",
                                     reversescale=True, showscale=True,
                                     colorbar={"x": 0.44 if k == 0 else 1.0},
                                     hovertemplate=f"{n2}=%{{x}}<br>{n1}=%{{y}}<br>{col}="
                                                   "%{z:.2f}<extra></extra>"), 1, k + 1)
            b1, b2 = result.best
            fig.add_trace(go.Scatter(x=[_fmt_value(b2)], y=[_fmt_value(b1)], mode="markers",
                                     marker={"symbol": "square-open", "size": 22,
                                             "color": "red", "line": {"width": 3}},
                                     name="best", showlegend=k == 0), 1, k + 1)
            fig.update_xaxes(title_text=n2, type="category", row=1, col=k + 1)
            fig.update_yaxes(title_text=n1, type="category", row=1, col=k + 1)
        fig.update_layout(title=f"{n1} x {n2}: best {_fmt_values(result.names, result.best)} "
                                f"({result.criterion})", template="plotly_white")
        return fig

    name = result.names[0]
    vals = list(t[name])
    xs, numeric = _x_positions(vals)
    x = xs if numeric else [_fmt_value(v) for v in vals]
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=("NME, % of the outer-eye distance",
                                        "failure rate, % of the reference points"))
    for row, prefix, total in ((1, "nme_", "nme"), (2, "fail_", "failure_rate")):
        for g in (*TUNE_GROUPS, "all"):
            col = total if g == "all" else prefix + g
            ys = [None if not math.isfinite(v) else float(v) for v in t[col]]
            if all(v is None for v in ys):
                continue
            fig.add_trace(go.Scatter(
                x=x, y=ys, mode="lines+markers", name="every point" if g == "all" else g,
                legendgroup=g, showlegend=row == 1,
                line={"color": rgb(g), "width": 4 if g == "all" else 2},
                hovertemplate=f"{name}=%{{x}}<br>{g}: %{{y:.2f}} %<extra></extra>"), row, 1)
    b = result.best_index
    for row, col in ((1, "nme"), (2, "failure_rate")):
        v = t[col].iloc[b]
        if math.isfinite(v):
            fig.add_trace(go.Scatter(x=[x[b]], y=[float(v)], mode="markers", name="best",
                                     legendgroup="best", showlegend=row == 1,
                                     marker={"symbol": "circle-open", "size": 16, "color": "red",
                                             "line": {"width": 3}}), row, 1)
    cur_rows = result._current_rows()
    cur = result.current
    cx = x[cur_rows[0]] if cur_rows else (float(cur) if numeric and isinstance(
        cur, (int, float)) and not isinstance(cur, bool) else None)
    if cx is not None:   # the start value: a dashed line through both panels, in the legend
        fig.add_vline(x=cx, line_dash="dash", line_color="grey")
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name=f"start "
                                 f"{_fmt_value(cur)}", line={"color": "grey", "dash": "dash"}),
                      1, 1)
    fig.update_xaxes(title_text=name, row=2, col=1)
    if not numeric:
        fig.update_xaxes(type="category")
    fig.update_layout(title=f"{name} on {int(t['faces'].iloc[0])} faces: best "
                            f"{_fmt_value(result.best)} ({result.criterion})",
                      template="plotly_white", hovermode="x unified", height=640)
    return fig
