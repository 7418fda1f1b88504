"""``facegen batch``: every image of a folder times every expression, resumable, parallel."""

from __future__ import annotations

import argparse
import sys

EXAMPLE = """\
examples:
  facegen batch photos/ out/ --expressions happy,sad,angry,tired --workers 2
  facegen batch photos/ out/ --expressions happy --scheduler tcp://10.0.0.5:8786
  facegen batch data_synthetic/easy out/ --expressions happy \\
      --points-dir data_synthetic/easy --exclude '*_mask.png'

Outputs are OUT_DIR/<input path, '/' as '__'>__<expression>.png, with OUT_DIR/manifest.csv
(input, expression, output, status, error, timings). Run the same command again to resume:
finished work (manifest row ok and output readable) is skipped, failed work is retried.
The exit status is 1 when any output failed."""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "batch", help="every image of a folder times every expression",
        description="Analyse every image of IN_DIR once and generate each expression from\n"
                    "it into OUT_DIR, with a progress bar, a manifest and resume. Inputs are\n"
                    "never modified; outputs are written atomically.",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("in_dir", metavar="IN_DIR", help="folder of photos (searched recursively)")
    p.add_argument("out_dir", metavar="OUT_DIR", help="folder for the outputs (created)")
    p.add_argument("--expressions", "-e", required=True, metavar="LIST",
                   help="comma-separated expression names, e.g. happy,sad")
    p.add_argument("--intensity", "-k", type=float, default=1.0, metavar="K",
                   help="expression intensity (0 = neutral, 1 = the paper's; default 1)")
    p.add_argument("--workers", "-j", type=int, default=None, metavar="N",
                   help="local worker processes (default 1; 0 = one per CPU)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://host:8786 (needs facegen[dask]; "
                        "workers must see IN_DIR and OUT_DIR at the same paths)")
    from facegen.commands import add_mode_arguments

    add_mode_arguments(p)
    p.add_argument("--faces", choices=("best", "largest", "all"), default="best",
                   help="which faces of each photo get the expression: the best candidate "
                        "(default), the largest, or all of them (in the same output)")
    p.add_argument("--clamp", action="store_true",
                   help="shorten displacements that would fold (the default; kept for old "
                        "scripts)")
    p.add_argument("--strict", action="store_true",
                   help="fail on a displacement that would fold instead of shortening it")
    p.add_argument("--points-dir", metavar="DIR",
                   help="read each image's points from DIR/<same relative path>.json or .pts "
                        "instead of analysing it")
    p.add_argument("--points-out", choices=("json", "csv", "pts"), metavar="FORMAT",
                   help="also write where every feature point went beside each output "
                        "(x__happy.png -> x__happy.json): json, csv, or pts (68-point "
                        "inputs, 1-based)")
    p.add_argument("--exclude", action="append", default=[], metavar="GLOB",
                   help="leave out files matching GLOB (path or name; repeatable)")
    p.add_argument("--no-progress", "--quiet", "-q", dest="no_progress", action="store_true",
                   help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from facegen.errors import InvalidParamsError
    from facegen.tools.batch import run_batch

    if args.scheduler is not None and args.workers is not None:
        raise InvalidParamsError("give --workers or --scheduler, not both")
    from facegen.commands import params_from_args

    params = params_from_args(args)
    if args.clamp:
        params = params.replace(warp={"clamp": True})
    if args.strict:
        params = params.replace(warp={"clamp": False})
    s = run_batch(args.in_dir, args.out_dir, args.expressions, intensity=args.intensity,
                  workers=1 if args.workers is None else args.workers,
                  scheduler=args.scheduler, params=params, points_dir=args.points_dir,
                  exclude=args.exclude, progress=not args.no_progress, faces=args.faces,
                  points_out=args.points_out)
    done = s.ok + s.resumed
    print(f"{done}/{s.total} outputs ok ({s.ok} made now, {s.resumed} done before), "
          f"{s.failed} failed, {s.skipped} non-image file(s) skipped; "
          f"{s.images} image(s) in {s.elapsed:.1f} s ({s.images_per_second:.2f} images/s)")
    print(f"manifest: {s.manifest}")
    if s.failures:
        for rel, expr, error in s.failures[:10]:
            print(f"failed: {rel} [{expr}]: {error}", file=sys.stderr)
        if len(s.failures) > 10:
            print(f"... and {len(s.failures) - 10} more failures in the manifest",
                  file=sys.stderr)
    return s.exit_status


def _as_path(value: str):
    from pathlib import Path

    from facegen.errors import InvalidParamsError

    path = Path(value)
    if not path.is_file():
        raise InvalidParamsError(f"no such parameter file: {path}")
    return path
