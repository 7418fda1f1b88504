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

from facegen.tools.batch.discovery import IMAGE_EXTENSIONS, discover_inputs
from facegen.tools.batch.driver import BatchSummary, run_batch
from facegen.tools.batch.engine import (
    DASK_CONNECT_TIMEOUT,
    Stop,
    graceful_ctrl_c,
    iter_dask,
    iter_inprocess,
    iter_pool,
)
from facegen.tools.batch.manifest import MANIFEST_FIELDS, MANIFEST_NAME, read_manifest
from facegen.tools.batch.naming import output_name, plan_output_names, safe_output_path
from facegen.tools.batch.work import FaceGenPipeline, Job, Pipeline, run_job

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
    "Stop",
    "graceful_ctrl_c",
    "iter_inprocess",
    "iter_pool",
    "iter_dask",
    "DASK_CONNECT_TIMEOUT",
]
