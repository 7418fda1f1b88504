""":func:`tune`: the faces spread over the batch engine, the per-value table."""

from __future__ import annotations

import builtins
import itertools
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from facegen.errors import InvalidParamsError
from facegen.tools.tune.faces import TuneFace, collect_faces
from facegen.tools.tune.names import TUNE_GROUPS, as_params, first_stage, make_axis, sweep_values
from facegen.tools.tune.result import CRITERIA, TuneResult, criterion_key, pick_best
from facegen.tools.tune.work import SweepPlan, failed_face, sweep_steps, tune_job

# --- the driver ------------------------------------------------------------------------------

def _per_face(points, names: Sequence[str], face_found: list[bool]):
    """Per value and face: ``nme_<group>``, ``miss_<group>``, ``nme_all``, ``miss_all`` (as
    facegen.evaluate.by_image gives them), ``status`` and ``face_found``."""
    import pandas as pd

    keys = [*names, "image"]
    df = points[[*keys, "group", "found", "error_pct", "status"]].copy()
    df["err_found"] = df["error_pct"].where(df["found"])
    both = pd.concat([df, df.assign(group="all")], ignore_index=True)
    g = both.groupby([*keys, "group"], sort=False, dropna=False)
    agg = g.agg(nme=("err_found", "mean"), n=("found", "size"), k=("found", "sum"))
    agg["miss"] = 100.0 * (agg["n"] - agg["k"]) / agg["n"]
    wide = agg[["nme", "miss"]].unstack("group")
    order = [x for x in (*TUNE_GROUPS, "all") if x in wide.columns.get_level_values(1)]
    out = pd.DataFrame(index=wide.index)
    for grp in order:
        out[f"nme_{grp}"] = wide[("nme", grp)]
        out[f"miss_{grp}"] = wide[("miss", grp)]
    out["status"] = df.groupby(keys, sort=False, dropna=False)["status"].first()
    out = out.reset_index()
    out["face_found"] = face_found
    return out


def _aggregate(faces: list[TuneFace], per_face_results: list[list[tuple]], plan: SweepPlan,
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
        row["missing_rate"] = float(s.loc["all", "missing_rate"])
        for g in TUNE_GROUPS:
            row[f"miss_{g}"] = float(s.loc[g, "missing_rate"]) if g in s.index else math.nan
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
    key = criterion_key(criterion)
    keys = [tuple(float(x) for x in np.atleast_1d(key(r))) for r in rows]
    table["score"] = [k[0] if math.isfinite(k[0]) else math.nan for k in keys]
    start = tuple(ax.current(plan.params) for ax in plan.axes)
    best = pick_best(keys, [i for i, v in enumerate(combos) if tuple(v) == start])
    points = pd.concat(point_tables, ignore_index=True)
    return table, _per_face(points, names, found_flags), points, best


def _iter_engine(faces: Sequence[TuneFace], plan: SweepPlan, workers: int, scheduler: str | None):
    from facegen.tools.batch import engine

    stop = engine.Stop()
    if scheduler is not None:
        return engine.iter_dask(faces, plan, scheduler, stop, fn=tune_job), stop
    if workers > 1 and len(faces) > 1:
        return engine.iter_pool(faces, plan, min(workers, len(faces)), stop, fn=tune_job), stop
    return engine.iter_inprocess(faces, plan, stop, fn=tune_job), stop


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
    criterion : {"mean_nme", "missing_first"} or callable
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
    base = as_params(params)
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
    axes = tuple(make_axis(n, v, base) for n, v in spec.items())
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
    steps = sweep_steps()
    starts = []
    for ax in axes:
        s = first_stage(ax.name) if reuse else None
        starts.append(steps.index(s) if s is not None else 0)
    plan = SweepPlan(base, axes, tuple(starts),
                 (("include_corrections", bool(include_corrections)),))
    faces, skipped = collect_faces(images, refs)

    results: list[list[tuple] | None] = [None] * len(faces)
    todo: list[TuneFace] = []
    index = {}
    for i, f in enumerate(faces):
        if f.image is None:   # a reference without an image: every point missing
            results[i] = failed_face(f, plan, "no prediction")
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
        from facegen.tools.batch import engine

        it, stop = _iter_engine(todo, plan, workers, scheduler)
        try:
            with engine.graceful_ctrl_c(stop):
                for job, rows in it:
                    row = rows[0] if rows else {"status": "failed",
                                                "error": "internal error: no result"}
                    i = index[job.input]
                    if row.get("status") == "ok" and "result" in row:
                        results[i] = row["result"]
                    else:   # the worker died: every value fails on this face
                        results[i] = failed_face(job, plan,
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
