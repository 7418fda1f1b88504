"""The executor engine: jobs run in this process, in local worker processes or on a Dask
cluster, each yielded as ``(job, rows)`` as it finishes.

Every executor takes ``fn(job, pipeline)`` (:func:`~facegen.tools.batch.work.run_job` by
default; :func:`facegen.tools.tune.tune` passes its own) and a :class:`Stop` that the first
Ctrl-C sets (:func:`graceful_ctrl_c`).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from facegen.errors import FaceGenError, describe
from facegen.tools.batch.naming import path_hash
from facegen.tools.batch.work import Job, Pipeline, run_job

#: How long to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = "10s"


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


def worker_init() -> None:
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
        ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=worker_init)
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
                        rows = _died_rows(job, describe(exc))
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
            key = f"facegen-batch-{path_hash(job.input)}-{os.urandom(4).hex()}"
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
