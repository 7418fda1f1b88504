"""The work of one face: the analysis run stage by stage, each value rerun from its first stage."""

from __future__ import annotations

import builtins
import itertools
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from facegen.analysis.pipeline import run_stage, start
from facegen.analysis.records import STAGES
from facegen.errors import FeatureNotFoundError
from facegen.params import Params
from facegen.tools.tune.faces import TuneFace
from facegen.tools.tune.names import START_STEP, Axis

# --- the work of one face --------------------------------------------------------------------

@dataclass(frozen=True)
class SweepPlan:
    """What every face goes through: the base parameters, the axes, from which step each axis
    reruns, and the scoring options. Picklable (it travels to worker processes)."""

    params: Params
    axes: tuple[Axis, ...]
    starts: tuple[int, ...]        # per axis: the index in sweep_steps() from which it reruns
    score_kwargs: tuple[tuple[str, Any], ...] = ()

    # the engine's Pipeline protocol (facegen.batch): only fingerprint is ever called here
    def fingerprint(self) -> str:
        return repr(self)


def sweep_steps() -> tuple[str, ...]:
    return (START_STEP, *STAGES)


def _failure_status(exc: BaseException) -> str:
    """The status facegen.evaluate.evaluate_dirs records for an analysis that raised."""
    return (f"analysis failed: {type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}")


@dataclass
class _State:
    a: Any = None                  # the Analysis so far (None before start)
    next: int = 0                  # index in sweep_steps() of the next step to run
    failed: str = ""               # the status, when a step raised
    seconds: float = 0.0           # time of the steps along this chain


def _advance(state: _State, image: np.ndarray, params: Params, upto: int) -> _State:
    """Run the steps ``state.next .. upto - 1`` with ``params``, as analyze(partial=True)."""
    steps = sweep_steps()
    if state.failed or state.next >= upto:
        return state
    a, secs = state.a, state.seconds
    for i in builtins.range(state.next, upto):
        t0 = time.perf_counter()
        try:
            if steps[i] == START_STEP:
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


def _sweep_face(image: np.ndarray, face: TuneFace, plan: SweepPlan) -> list[tuple]:
    """Every combination of the axes' values on one face, sharing the steps before each axis's
    first step. Returns, in itertools.product order, ``(point rows, face found, seconds)``."""
    corr = bool(dict(plan.score_kwargs).get("include_corrections", False))
    n_steps = len(sweep_steps())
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


def failed_face(face: TuneFace, plan: SweepPlan, status: str) -> list[tuple]:
    corr = bool(dict(plan.score_kwargs).get("include_corrections", False))
    rows = _point_rows(None, face.ref, face.input, status, corr)
    return [(rows, False, 0.0)] * math.prod(len(ax.values) for ax in plan.axes)


def tune_job(face: TuneFace, plan: SweepPlan) -> list[dict[str, Any]]:
    """The engine's job function (facegen.batch executors): one face, every value. Never
    raises for a bad input: an image that cannot be read fails every value."""
    from facegen.io import load_image

    t0 = time.perf_counter()
    try:
        image = face.image if isinstance(face.image, np.ndarray) else load_image(face.image)
    except Exception as exc:
        return [{"status": "ok", "result": failed_face(face, plan, _failure_status(exc)),
                 "load_s": 0.0}]
    load_s = time.perf_counter() - t0
    return [{"status": "ok", "result": _sweep_face(image, face, plan), "load_s": load_s}]
