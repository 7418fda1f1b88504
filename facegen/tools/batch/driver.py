"""The batch driver: :func:`run_batch` plans the jobs, resumes, runs them and keeps the manifest."""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from facegen.errors import FaceGenError, InvalidParamsError, describe
from facegen.tools.batch.discovery import discover_inputs, input_signature, output_readable
from facegen.tools.batch.engine import Stop, graceful_ctrl_c, iter_dask, iter_inprocess, iter_pool
from facegen.tools.batch.manifest import (
    MANIFEST_NAME,
    ManifestWriter,
    lock_out_dir,
    remove_stale_temporaries,
)
from facegen.tools.batch.naming import parse_expressions, plan_output_names, safe_output_path
from facegen.tools.batch.work import FaceGenPipeline, Job, Pipeline

# --- the driver ----------------------------------------------------------------------------

@dataclass
class BatchSummary:
    """What a batch run did. ``exit_status`` is 1 when any row failed, else 0."""

    out_dir: Path
    manifest: Path
    total: int = 0            # image x expression tasks planned
    ok: int = 0               # made in this run
    resumed: int = 0          # already done by an earlier run, skipped
    failed: int = 0
    skipped: int = 0          # files that are not images
    images: int = 0           # images analysed in this run
    elapsed: float = 0.0
    failures: list[tuple[str, str, str]] = field(default_factory=list)  # input, expr, error

    @property
    def exit_status(self) -> int:
        return 1 if self.failed else 0

    @property
    def images_per_second(self) -> float:
        return self.images / self.elapsed if self.elapsed > 0 else 0.0


def run_batch(in_dir: str | os.PathLike, out_dir: str | os.PathLike,
              expressions: str | Sequence[str], *, intensity: float = 1.0,
              workers: int = 1, scheduler: str | None = None,
              pipeline: Pipeline | None = None, params: Any = None,
              points_dir: str | os.PathLike | None = None, exclude: Sequence[str] = (),
              progress: bool = True, faces: str = "best", points_out: str | None = None,
              on_result: Callable[[Job, list[dict[str, Any]]], None] | None = None,
              ) -> BatchSummary:
    """Every image of ``in_dir`` times every expression, into ``out_dir``, resumably.

    Parameters
    ----------
    in_dir, out_dir : path
        Input folder (walked recursively, only read) and output folder (created).
    expressions : str or sequence of str
        ``"happy,sad"`` or ``["happy", "sad"]``.
    intensity : float, optional
        Expression intensity for every output.
    workers : int, optional
        1: in this process; N > 1: N local worker processes; 0: one per CPU.
    scheduler : str, optional
        A Dask scheduler address (``tcp://host:port``): run the jobs on that cluster instead.
    pipeline : Pipeline, optional
        The per-image work; :class:`FaceGenPipeline` with ``params`` and ``points_dir`` by
        default.
    exclude : sequence of str, optional
        Glob patterns (matched against the relative path and the file name) to leave out.
    points_out : {"json", "csv", "pts"}, optional
        Also write each output's moved feature points beside it in this format
        (:class:`FaceGenPipeline`'s ``points_out``).
    progress : bool, optional
        Show a tqdm progress bar on stderr.
    on_result : callable, optional
        Called with each finished job and its rows, after the manifest is written.

    Returns
    -------
    BatchSummary

    Raises
    ------
    InvalidParamsError
        Bad folders, expressions, intensity or worker count (before any work starts).
    FaceGenError
        Another batch holds OUT_DIR, or the Dask scheduler cannot be reached.
    """
    t_start = time.perf_counter()
    in_path = Path(in_dir)
    if not in_path.is_dir():
        raise InvalidParamsError(f"input folder {in_path} does not exist or is not a folder")
    in_root = in_path.resolve()
    out_root = Path(out_dir).resolve()
    if out_root == in_root or in_root.is_relative_to(out_root):
        raise InvalidParamsError(
            f"OUT_DIR {out_root} holds the input folder; outputs could land on inputs; "
            "choose an OUT_DIR outside IN_DIR")
    exprs = parse_expressions(expressions)
    if isinstance(intensity, bool) or not isinstance(intensity, (int, float)) \
            or not math.isfinite(intensity) or intensity < 0:
        raise InvalidParamsError(f"intensity must be a number >= 0, got {intensity!r}")
    if scheduler is None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise InvalidParamsError(f"workers must be a whole number >= 0, got {workers!r}")
        workers = workers or os.cpu_count() or 1
    if pipeline is None:
        if faces not in ("best", "largest", "all"):
            raise InvalidParamsError(f"faces must be best, largest or all, got {faces!r}")
        fmt = None
        if points_out:
            fmt = "." + str(points_out).lower().lstrip(".")
            if fmt not in (".json", ".csv", ".pts"):
                raise InvalidParamsError(f"points_out must be json, csv or pts, got "
                                         f"{points_out!r}")
        pipeline = FaceGenPipeline(params=params,
                                   points_dir=str(Path(points_dir).resolve()) if points_dir
                                   else None, faces=faces, points_out=fmt)
    pipeline.check(exprs)
    settings = hashlib.sha1(f"{pipeline.fingerprint()}|{float(intensity)!r}".encode()
                            ).hexdigest()[:12]

    try:
        out_root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidParamsError(f"cannot create OUT_DIR {out_root}: {exc.strerror or exc}") \
            from None
    summary = BatchSummary(out_dir=out_root, manifest=out_root / MANIFEST_NAME)
    stop = Stop()
    with lock_out_dir(out_root):
        remove_stale_temporaries(out_root)
        manifest = ManifestWriter(out_root / MANIFEST_NAME)
        manifest.rewrite()  # compacted: drops rows a kill tore, one row per task
        try:
            images, skipped = discover_inputs(in_root, out_dir=out_root, exclude=exclude)
            names = plan_output_names(images, exprs)
            now = datetime.now(UTC).isoformat(timespec="seconds")
            manifest.append({"input": rel, "expression": "", "output": "", "status": "skipped",
                             "error": reason, "finished": now} for rel, reason in skipped)
            summary.skipped = len(skipped)

            jobs: list[Job] = []
            meta: dict[str, tuple[str, str]] = {}   # rel -> (settings, input_sig)
            for rel in images:
                src = in_root / rel
                sig = input_signature(src)
                meta[rel] = (settings, sig)
                todo = []
                for expr in exprs:
                    summary.total += 1
                    name = names[rel, expr]
                    prev = manifest.rows.get((rel, expr))
                    if (prev and prev["status"] == "ok" and prev["output"] == name
                            and prev["settings"] == settings and prev["input_sig"] == sig
                            and output_readable(out_root / name)):
                        summary.resumed += 1
                        continue
                    try:
                        path = safe_output_path(out_root, name)
                    except FaceGenError as exc:
                        row = {"input": rel, "expression": expr, "output": name,
                               "status": "failed", "error": describe(exc),
                               "intensity": intensity, "settings": settings, "input_sig": sig,
                               "finished": now}
                        manifest.append([row])
                        summary.failed += 1
                        summary.failures.append((rel, expr, row["error"]))
                        continue
                    todo.append((expr, str(path)))
                if todo:
                    jobs.append(Job(str(src), rel, tuple(todo), float(intensity)))

            n_out = sum(len(j.outputs) for j in jobs)
            if scheduler is not None:
                results = iter_dask(jobs, pipeline, scheduler, stop)
            elif workers > 1 and len(jobs) > 1:
                results = iter_pool(jobs, pipeline, min(workers, len(jobs)), stop)
            else:
                results = iter_inprocess(jobs, pipeline, stop)
            bar = _progress_bar(n_out, summary.resumed, progress)
            try:
                with graceful_ctrl_c(stop):
                    for job, rows in results:
                        finished = datetime.now(UTC).isoformat(timespec="seconds")
                        st, sig = meta[job.rel]
                        full = [{**r, "input": job.rel, "intensity": job.intensity, "settings": st,
                                 "input_sig": sig, "finished": finished} for r in rows]
                        manifest.append(full)
                        summary.images += 1
                        for r in full:
                            if r["status"] == "ok":
                                summary.ok += 1
                            else:
                                summary.failed += 1
                                summary.failures.append((job.rel, r["expression"], r["error"]))
                        if bar is not None:
                            bar.update(len(full))
                            bar.set_postfix(failed=summary.failed, refresh=False)
                        if on_result is not None:
                            on_result(job, full)
            finally:
                if bar is not None:
                    bar.close()
                if hasattr(results, "close"):
                    results.close()
        finally:
            manifest.rewrite()
    summary.elapsed = time.perf_counter() - t_start
    if stop.requested:   # stopped by a Ctrl-C, after recording the images in progress
        raise KeyboardInterrupt
    return summary


def _progress_bar(todo: int, done: int, enabled: bool):
    """A bar over every output of the run, starting at the ones done by earlier runs."""
    if not enabled or todo == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=todo + done, initial=done, unit="img", desc="facegen batch",
                file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
