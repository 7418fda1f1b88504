"""The work of one job: the pipeline protocol, facegen's own pipeline, :func:`run_job`."""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from facegen.errors import FaceGenError, InvalidParamsError, describe
from facegen.tools.batch.naming import safe_output_path

# --- the work ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Job:
    """One input image and the outputs to make from it (one per expression).

    Attributes
    ----------
    input : str
        Absolute path of the image (read only).
    rel : str
        Its path relative to ``IN_DIR`` (POSIX): the manifest's ``input``.
    outputs : tuple of (expression, absolute output path)
    intensity : float
    """

    input: str
    rel: str
    outputs: tuple[tuple[str, str], ...]
    intensity: float = 1.0


class Pipeline(Protocol):
    """What :func:`run_job` calls. Must be picklable (it travels to worker processes)."""

    def check(self, expressions: Sequence[str]) -> None: ...
    def fingerprint(self) -> str: ...
    def prepare(self, image: Any, job: Job) -> Any: ...
    def render(self, image: Any, state: Any, expression: str, intensity: float) -> Any: ...


@dataclass(frozen=True)
class FaceGenPipeline:
    """The real work: ``facegen.analyze`` once per image (or its points read from
    ``points_dir``), then ``facegen.generate`` per expression.

    Parameters
    ----------
    params : Params, optional
        Stage and warp parameters (``Params()``, the robust mode, when omitted).
    points_dir : str, optional
        Read each image's points instead of analysing it: for ``IN_DIR/a/b.png`` the first of
        ``points_dir/a/b.json``, ``b.pts``, ``b.csv`` that exists.
    faces : {"best", "largest", "all"}, optional
        Which faces of a photo get the expression: the best candidate of
        :func:`facegen.find_faces` (the default), the largest one, or every one that is a
        face (:func:`facegen.analysis.candidates.faces_to_use`), one after the other in the same
        output.
    points_out : {".json", ".csv", ".pts"}, optional
        Also write where every feature point went (``GenerateResult.target_points``)
        beside each output image, in this format: ``x__happy.png`` -> ``x__happy.json``
        (several faces: ``x__happy.face1.json``, ``x__happy.face2.json``...). ``.pts``
        needs 68-point inputs (``points_dir`` of ``.pts`` or 68-point JSON).
    """

    params: Any = None
    points_dir: str | None = None
    faces: str = "best"
    points_out: str | None = None

    def check(self, expressions: Sequence[str]) -> None:
        import facegen

        try:
            known = facegen.EXPRESSIONS
        except (ImportError, AttributeError):
            raise FaceGenError("facegen.generate is not available in this installation; "
                               "reinstall facegen") from None
        unknown = [e for e in expressions if e not in known]
        if unknown:
            raise InvalidParamsError(
                f"unknown expression(s) {', '.join(unknown)}; known: {', '.join(known)}")

    def fingerprint(self) -> str:
        params = self.params.to_dict() if self.params is not None else None
        return json.dumps({"params": params, "points_dir": self.points_dir,
                           "faces": self.faces, "points_out": self.points_out},
                          sort_keys=True)

    def prepare(self, image, job: Job):
        from facegen.analysis.candidates import faces_to_use, find_faces
        from facegen.analysis.pipeline import analyze
        from facegen.points import read_points

        if self.points_dir is None:
            if self.faces == "best":
                return [analyze(image, self.params).points]
            found = find_faces(image, self.params)
            chosen = faces_to_use(found, self.faces)
            if not chosen:
                return [analyze(image, self.params, faces=found).points]   # raises why not
            sets, first_error = [], None
            for c in chosen:
                try:
                    # the candidate itself (its cascade box is the face prior), found once
                    sets.append(analyze(image, self.params, face=c.index, faces=found).points)
                except FaceGenError as exc:
                    first_error = first_error or exc
            if not sets:
                raise first_error
            return sets
        base = Path(self.points_dir) / job.rel
        tried = [base.with_suffix(s) for s in (".json", ".pts", ".csv")]
        for p in tried:
            if p.is_file():
                return [read_points(p)]
        raise FaceGenError(f"no points file for {job.rel} (looked for "
                           f"{', '.join(p.name for p in tried)} in {base.parent})")

    def render(self, image, state, expression: str, intensity: float):
        from facegen.deformation.generate import generate

        out, moved = image, []
        for points in state:        # one face after the other, each warp is local
            r = generate(out, points, expression=expression, intensity=intensity,
                         params=self.params)
            out = r.image
            moved.append(r.target_points)
        return Rendered(out, moved) if self.points_out else out


@dataclass(frozen=True)
class Rendered:
    """What a pipeline's ``render`` may give instead of the image alone: the image and the
    moved points of each face, written beside the output in ``points_out``'s format."""

    image: Any
    points: Sequence[Any]


def points_paths(output: Path, n_faces: int, suffix: str) -> list[Path]:
    """Where the moved points of an output go: its name with ``suffix``, or one file per
    face (``.face1``, ``.face2``...) when there are several."""
    if n_faces == 1:
        return [output.with_suffix(suffix)]
    return [output.with_suffix(f".face{i + 1}{suffix}") for i in range(n_faces)]


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_job(job: Job, pipeline: Pipeline) -> list[dict[str, Any]]:
    """Do one job: load the image, ``pipeline.prepare`` it once, and for each expression
    ``pipeline.render`` and save the output atomically. Never raises for a bad input: every
    failure becomes a row with ``status="failed"`` and its reason.

    Returns
    -------
    list of dict
        One row per expression, with the manifest's fields ``expression``, ``output``,
        ``status``, ``error``, ``load_s``, ``analyze_s``, ``generate_s``, ``save_s``,
        ``total_s`` and ``worker``.
    """
    from facegen.io import load_image, save_image

    t_start = time.perf_counter()
    worker = _worker_id()
    base = {"load_s": "", "analyze_s": "", "generate_s": "", "save_s": "", "worker": worker}

    def fail_all(reason: str, **times: float) -> list[dict[str, Any]]:
        total = time.perf_counter() - t_start
        return [{**base, **{k: format_seconds(v) for k, v in times.items()}, "expression": expr,
                 "output": Path(out).name, "status": "failed", "error": reason,
                 "total_s": format_seconds(total)} for expr, out in job.outputs]

    try:
        image = load_image(job.input)
    except Exception as exc:
        return fail_all(describe(exc), load_s=time.perf_counter() - t_start)
    t_loaded = time.perf_counter()
    load_s = t_loaded - t_start
    try:
        state = pipeline.prepare(image, job)
    except Exception as exc:
        return fail_all(describe(exc), load_s=load_s,
                        analyze_s=time.perf_counter() - t_loaded)
    analyze_s = time.perf_counter() - t_loaded
    base.update(load_s=format_seconds(load_s), analyze_s=format_seconds(analyze_s))

    rows = []
    for expr, out in job.outputs:
        t0 = time.perf_counter()
        row = {**base, "expression": expr, "output": Path(out).name}
        try:
            result = pipeline.render(image, state, expr, job.intensity)
            moved = None
            if isinstance(result, Rendered):
                result, moved = result.image, result.points
            t1 = time.perf_counter()
            path = safe_output_path(Path(out).parent, Path(out).name)  # again, just before
            if moved is not None:       # the points first: an ok row has both files
                from facegen.points import write_points

                suffix = getattr(pipeline, "points_out", None) or ".json"
                for pts, p in zip(moved, points_paths(path, len(moved), suffix), strict=True):
                    write_points(p, pts)
            save_image(path, result, compress_level=1)  # PNG is lossless: speed first
            t2 = time.perf_counter()
            row.update(status="ok", error="", generate_s=format_seconds(t1 - t0),
                       save_s=format_seconds(t2 - t1),
                       total_s=format_seconds(load_s + analyze_s + t2 - t0))
        except Exception as exc:
            row.update(status="failed", error=describe(exc),
                       total_s=format_seconds(load_s + analyze_s + time.perf_counter() - t0))
        rows.append(row)
    return rows


def format_seconds(value: float) -> str:
    return f"{value:.4f}"
