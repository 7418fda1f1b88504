"""Batch generation: every image of a folder times every expression, from one core to a cluster.

:func:`run_batch` walks ``IN_DIR``, plans one *job* per image (the image is analysed once and the
analysis is shared by all of its expressions), skips the work a previous run finished, runs the
rest in this process, in local worker processes, or on a Dask cluster, and keeps a manifest
(``OUT_DIR/manifest.csv``, one row per input and expression) of what happened::

    from facegen.tools.batch import run_batch
    summary = run_batch("photos/", "out/", ["happy", "sad"], workers=2)
    summary.failed      # rows that failed, with their reasons in the manifest

Guarantees
----------
- Inputs are only read. ``OUT_DIR`` may not contain ``IN_DIR`` (outputs could land on inputs);
  when ``OUT_DIR`` lies inside ``IN_DIR`` its subtree is left out of the walk.
- Outputs are written atomically (a temporary file in ``OUT_DIR``, fsync, ``os.replace``), so
  no half-written image survives a kill; temporaries left by a killed run are removed by the
  next one.
- Output names are flat, cannot collide and cannot leave ``OUT_DIR``: the input's relative
  path with ``/`` mapped to ``__``, then ``__<expression>.png``; a name that would be lossy
  (characters outside ``[A-Za-z0-9._-]``, a part starting with ``.`` or ``_``, ``__`` inside a
  part) or that collides with another input's (``face.jpg`` and ``face.png``, or names equal
  but for case) gets ``@`` and a hash of the exact relative path. An existing symlink where an
  output would go is refused.
- The manifest is appended row by row with fsync (a kill loses at most the row being written)
  and rewritten atomically, one row per (input, expression), at the start and end of a run.
- Resume: a task is skipped when its last manifest row says ``ok``, names the same output, was
  made with the same settings (parameters, intensity, points source) from the same input
  (size and modification time), and the output file exists and is a readable image.
- A failure on one image is recorded with its reason (the :class:`FaceGenError` message, or
  ``internal error: ...`` for anything unexpected, including a worker process that died) and
  the run goes on. :attr:`BatchSummary.exit_status` is 1 when anything failed.

The work done per image is a *pipeline* object (:class:`FaceGenPipeline` by default): anything
picklable with ``check(expressions)``, ``fingerprint()``, ``prepare(image, job)`` (once per image)
and ``render(image, state, expression, intensity)`` (once per expression) can be injected.
"""

from __future__ import annotations

import contextlib
import csv
import fnmatch
import hashlib
import json
import math
import os
import re
import socket
import sys
import tempfile
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Protocol

from facegen.errors import FaceGenError, InvalidParamsError

__all__ = [
    "IMAGE_EXTENSIONS",
    "MANIFEST_FIELDS",
    "MANIFEST_NAME",
    "BatchSummary",
    "FaceGenPipeline",
    "Job",
    "Pipeline",
    "discover_inputs",
    "output_name",
    "plan_output_names",
    "read_manifest",
    "run_batch",
    "run_job",
    "safe_output_path",
]

MANIFEST_NAME = "manifest.csv"
LOCK_NAME = ".facegen-batch.lock"
#: Columns of the manifest, in order. Times are seconds; ``analyze_s`` is the shared analysis
#: of the input (the same on every row of that input).
MANIFEST_FIELDS: tuple[str, ...] = (
    "input", "expression", "output", "status", "error", "load_s", "analyze_s", "generate_s",
    "save_s", "total_s", "intensity", "settings", "input_sig", "worker", "finished")
STATUSES = ("ok", "failed", "skipped")
#: File name extensions taken as images; other files are recorded as ``skipped``.
IMAGE_EXTENSIONS = frozenset({".png", ".jpg", ".jpeg", ".webp", ".bmp", ".tif", ".tiff"})

_CLEAN_PART = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_EXPRESSION = re.compile(r"[a-z][a-z0-9_]*")
_MAX_STEM = 120          # characters of the mapped path kept in a name before hashing
_HASH_CHARS = 10
#: How long to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = "10s"


# --- names and paths -----------------------------------------------------------------------

def _clean(part: str) -> bool:
    return (bool(_CLEAN_PART.fullmatch(part)) and "__" not in part and not part.endswith("_")
            and "@" not in part)


def _path_hash(rel: str) -> str:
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
        stem = f"{stem}@{_path_hash(rel)}"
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


def _input_sig(path: Path) -> str:
    try:
        st = path.stat()
    except OSError:
        return ""
    return f"{st.st_size}-{st.st_mtime_ns}"


def _output_readable(path: Path) -> bool:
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
    """

    params: Any = None
    points_dir: str | None = None
    faces: str = "best"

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
                           "faces": self.faces}, sort_keys=True)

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

        out = image
        for points in state:        # one face after the other, each warp is local
            out = generate(out, points, expression=expression, intensity=intensity,
                           params=self.params).image
        return out


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _describe(exc: BaseException) -> str:
    if isinstance(exc, FaceGenError):
        return " ".join(str(exc).split()) or type(exc).__name__
    text = " ".join(str(exc).split())
    return f"internal error: {type(exc).__name__}" + (f": {text}" if text else "")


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
        return [{**base, **{k: _sec(v) for k, v in times.items()}, "expression": expr,
                 "output": Path(out).name, "status": "failed", "error": reason,
                 "total_s": _sec(total)} for expr, out in job.outputs]

    try:
        image = load_image(job.input)
    except Exception as exc:
        return fail_all(_describe(exc), load_s=time.perf_counter() - t_start)
    t_loaded = time.perf_counter()
    load_s = t_loaded - t_start
    try:
        state = pipeline.prepare(image, job)
    except Exception as exc:
        return fail_all(_describe(exc), load_s=load_s, analyze_s=time.perf_counter() - t_loaded)
    analyze_s = time.perf_counter() - t_loaded
    base.update(load_s=_sec(load_s), analyze_s=_sec(analyze_s))

    rows = []
    for expr, out in job.outputs:
        t0 = time.perf_counter()
        row = {**base, "expression": expr, "output": Path(out).name}
        try:
            result = pipeline.render(image, state, expr, job.intensity)
            t1 = time.perf_counter()
            path = safe_output_path(Path(out).parent, Path(out).name)  # again, just before
            save_image(path, result, compress_level=1)  # PNG is lossless: speed first
            t2 = time.perf_counter()
            row.update(status="ok", error="", generate_s=_sec(t1 - t0), save_s=_sec(t2 - t1),
                       total_s=_sec(load_s + analyze_s + t2 - t0))
        except Exception as exc:
            row.update(status="failed", error=_describe(exc),
                       total_s=_sec(load_s + analyze_s + time.perf_counter() - t0))
        rows.append(row)
    return rows


def _sec(value: float) -> str:
    return f"{value:.4f}"


# --- the manifest --------------------------------------------------------------------------

def read_manifest(path: str | os.PathLike) -> dict[tuple[str, str], dict[str, str]]:
    """The last row of every (input, expression) in a manifest; rows torn by a kill (wrong
    number of fields, unknown status) are dropped. A missing file gives ``{}``."""
    path = Path(path)
    rows: dict[tuple[str, str], dict[str, str]] = {}
    try:
        with open(path, encoding="utf-8", newline="", errors="surrogateescape") as fh:
            text = fh.read()
    except FileNotFoundError:
        return rows
    except OSError as exc:
        raise FaceGenError(f"cannot read the manifest {path}: {exc.strerror or exc}") from None
    reader = csv.reader(text.splitlines(keepends=True))
    header = next(reader, None)
    if header is None:
        return rows
    if "input" not in header or "status" not in header:
        raise FaceGenError(f"{path} is not a facegen batch manifest; use another OUT_DIR")
    for values in reader:
        if len(values) != len(header):
            continue
        row = dict(zip(header, values, strict=True))
        if row.get("status") not in STATUSES:
            continue
        rows[row["input"], row.get("expression", "")] = {k: row.get(k, "")
                                                         for k in MANIFEST_FIELDS}
    return rows


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every platform can open a folder
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class _Manifest:
    """The single writer of ``OUT_DIR/manifest.csv`` (only the driving process writes it)."""

    def __init__(self, path: Path):
        self.path = path
        self.rows = read_manifest(path)
        self._fh = None

    def rewrite(self) -> None:
        """Atomically replace the file by one row per (input, expression)."""
        self.close()
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part",
                                   dir=self.path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8", newline="",
                           errors="surrogateescape") as fh:
                w = csv.DictWriter(fh, MANIFEST_FIELDS, lineterminator="\n")
                w.writeheader()
                for key in sorted(self.rows):
                    w.writerow(self.rows[key])
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync_dir(self.path.parent)

    def append(self, rows: Iterable[dict[str, Any]]) -> None:
        if self._fh is None:
            self._fh = open(self.path, "a", encoding="utf-8", newline="",
                            errors="surrogateescape")
            self._writer = csv.DictWriter(self._fh, MANIFEST_FIELDS, lineterminator="\n")
        for row in rows:
            row = {k: row.get(k, "") for k in MANIFEST_FIELDS}
            self._writer.writerow(row)
            self.rows[row["input"], row["expression"]] = row
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


@contextlib.contextmanager
def _locked(out_dir: Path):
    """One batch at a time per OUT_DIR (released by the OS if the process is killed)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory lock
        yield
        return
    fd = os.open(out_dir / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise FaceGenError(f"another facegen batch is writing to {out_dir}; wait for it "
                               "to finish or use another OUT_DIR") from None
        except OSError:  # a file system without locks (some network mounts): go on unlocked
            pass
        yield
    finally:
        os.close(fd)


def _remove_stale_temporaries(out_dir: Path) -> int:
    """Delete the ``.<name>.<random>.part`` files a killed run left (we hold the lock)."""
    n = 0
    for p in out_dir.glob(".*.part"):
        if p.is_file() and not p.is_symlink():
            with contextlib.suppress(OSError):
                p.unlink()
                n += 1
    return n


# --- executors: each yields (job, rows) as jobs finish ------------------------------------
# (each job is done by ``fn(job, pipeline)``: run_job here; facegen.tune passes its own)

class Stop:
    """Set by the first Ctrl-C: finish the images in progress, record them, start no other."""

    requested = False


@contextlib.contextmanager
def graceful_ctrl_c(stop: Stop):
    """The first SIGINT sets ``stop`` (and says so); the second raises KeyboardInterrupt as
    usual. Only in the main thread, and only when SIGINT is not ignored."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous in (signal.SIG_IGN, None):
        yield
        return

    def first(signum, frame):
        stop.requested = True
        signal.signal(signal.SIGINT, previous)
        print("\nfacegen batch: stopping after the images in progress "
              "(Ctrl-C again to stop now)", file=sys.stderr, flush=True)

    signal.signal(signal.SIGINT, first)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _limit_threads() -> int | None:
    """One OpenCV thread per worker (the workers are the parallelism); returns the old count."""
    try:
        import cv2
    except ImportError:  # pragma: no cover
        return None
    old = cv2.getNumThreads()
    cv2.setNumThreads(1)
    return old


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: the driver handles it (it records what is
    # done and stops the pool); a worker finishes its job instead of printing a traceback.
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _limit_threads()


def _died_rows(job: Job, reason: str) -> list[dict[str, Any]]:
    return [{"expression": e, "output": Path(o).name, "status": "failed", "error": reason}
            for e, o in job.outputs]


def iter_inprocess(jobs: Sequence[Job], pipeline: Pipeline, stop: Stop,
                    fn: Callable[[Any, Any], list] = run_job) -> Iterator[tuple[Job, list]]:
    old = _limit_threads()
    try:
        for job in jobs:
            if stop.requested:
                return
            yield job, fn(job, pipeline)
    finally:
        if old is not None:
            import cv2

            cv2.setNumThreads(old)


def iter_pool(jobs: Sequence[Job], pipeline: Pipeline, workers: int, stop: Stop,
               fn: Callable[[Any, Any], list] = run_job) -> Iterator[tuple[Job, list]]:
    """A pool of ``workers`` processes started once (spawn), at most two jobs in flight per
    worker.

    A worker that dies (a crash, the OOM killer) breaks the pool and every job in flight with
    it. Those jobs become suspects: a new pool runs each suspect alone, and a suspect that
    breaks the pool alone is recorded as failed; the others then go on in parallel.

    When ``stop`` is requested (a first Ctrl-C; the workers ignore it), the jobs in progress
    finish and are yielded, and no other starts.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    queue = deque(jobs)
    suspects: deque[Job] = deque()
    while queue or suspects:
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init)
        inflight: dict[Any, tuple[Job, bool]] = {}   # future -> (job, running alone)
        broken = clean = False
        try:
            while True:
                while not broken and (suspects or queue):
                    if any(a for _, a in inflight.values()):
                        break              # a suspect runs alone until it is done
                    alone = bool(suspects)
                    if len(inflight) >= (1 if alone else 2 * workers):
                        break
                    source = suspects if alone else queue
                    job = source.popleft()
                    try:
                        inflight[ex.submit(fn, job, pipeline)] = (job, alone)
                    except BrokenProcessPool:  # a worker died since the last wait
                        source.appendleft(job)
                        broken = True
                if not inflight:
                    break
                done, _ = wait(inflight, timeout=0.25, return_when=FIRST_COMPLETED)
                if stop.requested and (queue or suspects):  # finish what runs, start nothing
                    queue.clear()
                    suspects.clear()
                    for fut in list(inflight):
                        if fut not in done and fut.cancel():
                            del inflight[fut]
                for fut in done:
                    job, alone = inflight.pop(fut)
                    try:
                        rows = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        if not alone:
                            suspects.append(job)
                            continue
                        rows = _died_rows(job, "internal error: the worker process died "
                                               "while working on this image")
                    except Exception as exc:  # e.g. the pipeline could not be pickled
                        rows = _died_rows(job, _describe(exc))
                    yield job, rows
            clean = True
        finally:
            ex.shutdown(wait=clean, cancel_futures=not clean)


def _dask_run_job(job: Job, pipeline: Pipeline,
                  fn: Callable[[Any, Any], list] = run_job) -> list[dict[str, Any]]:
    _limit_threads()
    return fn(job, pipeline)


def iter_dask(jobs: Sequence[Job], pipeline: Pipeline, address: str, stop: Stop,
               fn: Callable[[Any, Any], list] = run_job) -> Iterator[tuple[Job, list]]:
    """The same jobs on a Dask distributed cluster. Its workers must see IN_DIR and OUT_DIR at
    the same paths (a shared file system) and have facegen installed."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise FaceGenError("--scheduler needs Dask distributed, an optional extra: "
                           "pip install 'facegen[dask]'") from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise FaceGenError(f"cannot reach the Dask scheduler at {address}: "
                           f"{' '.join(str(exc).split()) or type(exc).__name__}") from None
    try:
        futures = {}
        for job in jobs:
            key = f"facegen-batch-{_path_hash(job.input)}-{os.urandom(4).hex()}"
            futures[client.submit(_dask_run_job, job, pipeline, fn, key=key, pure=False)] = job
        for fut in as_completed(list(futures), loop=client.loop):
            job = futures.pop(fut)
            try:
                rows = fut.result()
            except Exception as exc:  # KilledWorker, a lost connection, an unpicklable task
                rows = _died_rows(job, f"internal error: the Dask task failed: "
                                       f"{type(exc).__name__}: {' '.join(str(exc).split())}")
            fut.release()
            yield job, rows
            if stop.requested:   # the tasks running on the cluster cannot be taken back
                client.cancel(list(futures))
                return
    finally:
        client.close()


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


def _parse_expressions(expressions: str | Sequence[str]) -> list[str]:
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


def run_batch(in_dir: str | os.PathLike, out_dir: str | os.PathLike,
              expressions: str | Sequence[str], *, intensity: float = 1.0,
              workers: int = 1, scheduler: str | None = None,
              pipeline: Pipeline | None = None, params: Any = None,
              points_dir: str | os.PathLike | None = None, exclude: Sequence[str] = (),
              progress: bool = True, faces: str = "best",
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
    exprs = _parse_expressions(expressions)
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
        pipeline = FaceGenPipeline(params=params,
                                   points_dir=str(Path(points_dir).resolve()) if points_dir
                                   else None, faces=faces)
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
    with _locked(out_root):
        _remove_stale_temporaries(out_root)
        manifest = _Manifest(out_root / MANIFEST_NAME)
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
                sig = _input_sig(src)
                meta[rel] = (settings, sig)
                todo = []
                for expr in exprs:
                    summary.total += 1
                    name = names[rel, expr]
                    prev = manifest.rows.get((rel, expr))
                    if (prev and prev["status"] == "ok" and prev["output"] == name
                            and prev["settings"] == settings and prev["input_sig"] == sig
                            and _output_readable(out_root / name)):
                        summary.resumed += 1
                        continue
                    try:
                        path = safe_output_path(out_root, name)
                    except FaceGenError as exc:
                        row = {"input": rel, "expression": expr, "output": name,
                               "status": "failed", "error": _describe(exc),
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
