"""Parameter names (``stage.field[index]``), the first stage reading each, the values swept."""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from facegen.analysis.pipeline import DRIVER_PARAMS, STAGE_PARAMS, START_PARAMS
from facegen.analysis.records import STAGES
from facegen.errors import FaceGenError, InvalidParamsError
from facegen.params import Params

#: The groups of the table's ``nme_<group>`` / ``miss_<group>`` columns (evaluate's groups).
TUNE_GROUPS: tuple[str, ...] = ("brows", "eyes", "nose", "mouth", "face")

#: Parameter stages that do not change the points (nothing to tune against references).
_NOT_ANALYSIS = ("warp",)

_NAME = re.compile(r"([a-z_]+)\.([a-z0-9_]+)(?:\[(\d+)\])?")
START_STEP = "start"   # the pseudo-step before the stages: start() (working copy, face prior)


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
    runs those once per face (the table :data:`facegen.analysis.pipeline.STAGE_PARAMS`).
    ``None``: the parameter matters from the start (``work.*``,
    ``detect.*``, ``skin.*``, ``cleanup.*``, ``face.*``: the face candidates of
    :func:`facegen.analysis.start` use them; ``points.*``).

    >>> first_stage("eyes.eyemap_threshold"), first_stage("eyes.canny_low")
    ('eyes', 'maps')
    """
    stage, fld, _ = parse_name(name)
    if stage in START_PARAMS or stage in DRIVER_PARAMS:
        return None
    for s in STAGES:
        reads = STAGE_PARAMS.get(s, ())
        if stage in reads or f"{stage}.{fld}" in reads:
            return s
    return None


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


def make_axis(name: str, values: Any, params: Params) -> Axis:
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


def as_params(params: Any) -> Params:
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


def format_number(v: Any) -> str:
    return "-" if not (isinstance(v, (int, float)) and math.isfinite(v)) else f"{v:.2f}"


def format_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(format_value(x) for x in v) + ")"
    return str(v)


def format_values(names: Sequence[str], values: Any) -> str:
    values = values if len(names) > 1 else (values,)
    return ", ".join(f"{n}={format_value(v)}" for n, v in zip(names, values, strict=True))

def finite_or_inf(v: Any) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return math.inf
    return v if math.isfinite(v) else math.inf
