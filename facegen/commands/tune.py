"""``facegen tune``: sweep one parameter (or a grid over two) over a set of faces."""

from __future__ import annotations

import argparse
import sys

from facegen.commands import MODE_CHOICES

EPILOG = """examples:
  facegen tune --images data_synthetic/hard --refs data_synthetic/hard \\
      --param eyes.canny_low --range 10 120 --count 12 --csv canny.csv --plot canny.png
  facegen tune --images faces/ --refs faces/ --param brows.threshold --values 0.6 0.8 1.0 \\
      --mode paper --criterion missing_first --save-params best.json --workers 2
  facegen tune --images faces/ --refs faces/ --param eyes.canny_low --values 30 50 80 \\
      --param2 eyes.canny_high --values2 100 150 200 --html grid.html

Every face is analysed once per value (the stages before the parameter's first stage run
once per face) and scored as 'facegen evaluate' scores it: per group the normalised mean error
(% of the reference's outer-eye distance) over the points found, and the missing rate. The
best value is the one with the lowest criterion: mean_nme (the NME over every point) or
missing_first (the missing rate, ties broken by the NME). A range gives COUNT evenly spaced
values, both ends included; skin.cb_range[0] names one bound of a range parameter."""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "tune", help="sweep a parameter over a set of faces, keep the best value",
        description="Sweep one analysis parameter (or a grid over two) over images with "
                    "reference points; write the error table, curves and the best parameters.",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--images", required=True, metavar="DIR", help="folder of images")
    p.add_argument("--refs", metavar="DIR",
                   help="folder of reference point files (default: --images)")
    p.add_argument("--param", required=True, metavar="STAGE.FIELD",
                   help="the parameter to sweep, e.g. eyes.canny_low")
    p.add_argument("--range", nargs=2, type=float, metavar=("LO", "HI"),
                   help="sweep from LO to HI (with --count)")
    p.add_argument("--count", type=int, metavar="N", help="number of values of --range")
    p.add_argument("--values", nargs="+", metavar="V", help="the values to try")
    p.add_argument("--param2", metavar="STAGE.FIELD", help="a second parameter (a grid)")
    p.add_argument("--range2", nargs=2, type=float, metavar=("LO", "HI"))
    p.add_argument("--count2", type=int, metavar="N")
    p.add_argument("--values2", nargs="+", metavar="V")
    start = p.add_mutually_exclusive_group()
    start.add_argument("--params", metavar="P.json",
                       help="start from these parameters (exported by the workbench)")
    start.add_argument("--mode", choices=MODE_CHOICES,
                       help="start from the robust mode (the default), the classic or the "
                            "paper's parameters")
    p.add_argument("--criterion", default="mean_nme", choices=("mean_nme", "missing_first"),
                   help="how the best value is chosen (default mean_nme)")
    p.add_argument("--csv", metavar="FILE", help="write the table (one row per value)")
    p.add_argument("--faces-csv", metavar="FILE", help="write the per-face, per-value table")
    p.add_argument("--plot", metavar="FILE.png", help="write the error curves as a PNG")
    p.add_argument("--html", metavar="FILE.html", help="write the interactive plotly curves")
    p.add_argument("--save-params", metavar="FILE.json",
                   help="write the parameters with the best value(s)")
    p.add_argument("--corrections", action="store_true",
                   help="also score the Table 1 correction points")
    p.add_argument("--workers", "-j", type=int, default=None, metavar="N",
                   help="local worker processes (default 1; 0 = one per CPU)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://host:8786 (needs facegen[dask])")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _values(name: str, raw, rng, count, flag: str):
    """The values of one axis from the command line (strings parsed by the field's type)."""
    from facegen.errors import InvalidParamsError

    if raw is not None and (rng is not None or count is not None):
        raise InvalidParamsError(f"{name}: give --values{flag} or --range{flag} with "
                                 f"--count{flag}, not both")
    if raw is None:
        if rng is None or count is None:
            raise InvalidParamsError(f"{name}: give --values{flag}, or --range{flag} LO HI "
                                     f"with --count{flag} N")
        return None, tuple(rng), count
    return [_parse(name, v) for v in raw], None, None


def _parse(name: str, text: str):
    """A command-line value as the parameter's type: numbers, true/false, strings, or a
    comma-separated list for a list parameter (``90,120``)."""
    import json

    from facegen.errors import InvalidParamsError

    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if "," in text:
        try:
            return tuple(json.loads(f"[{text}]"))
        except ValueError:
            raise InvalidParamsError(f"{name}: cannot read the value {text!r} (a list is "
                                     "numbers separated by commas)") from None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def run(args) -> int:
    from facegen.commands import mode_params
    from facegen.errors import InvalidParamsError
    from facegen.params import Params
    from facegen.tools.tune import tune

    if args.scheduler is not None and args.workers is not None:
        raise InvalidParamsError("give --workers or --scheduler, not both")
    if args.params:
        from pathlib import Path

        path = Path(args.params)
        if not path.is_file():
            raise InvalidParamsError(f"no such parameter file: {path}")
        base = Params.from_json(path)
    else:
        base = mode_params(args.mode)
    values, rng, count = _values(args.param, args.values, args.range, args.count, "")
    kw = dict(params=base, criterion=args.criterion,
              workers=1 if args.workers is None else args.workers, scheduler=args.scheduler,
              progress=not args.no_progress, include_corrections=args.corrections)
    refs = args.refs or args.images
    if args.param2 is None:
        if any(v is not None for v in (args.values2, args.range2, args.count2)):
            raise InvalidParamsError("--values2/--range2/--count2 need --param2")
        r = tune(args.images, refs, args.param, values, range=rng, count=count, **kw)
    else:
        from facegen.tools.tune import sweep_values

        v2, rng2, count2 = _values(args.param2, args.values2, args.range2, args.count2, "2")
        if values is None:
            values = sweep_values(args.param, rng[0], rng[1], count, base)
        if v2 is None:
            v2 = sweep_values(args.param2, rng2[0], rng2[1], count2, base)
        r = tune(args.images, refs, {args.param: values, args.param2: v2}, **kw)

    cols = [*r.names, "nme", "median", "missing_rate", "faces_found", "seconds"]
    print(r.table[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print(r.summary())
    for stem, why in r.skipped:
        print(f"skipped {stem}: {why}", file=sys.stderr)
    if args.csv:
        r.to_csv(args.csv)
        print(f"table: {args.csv}")
    if args.faces_csv:
        from facegen.tools.tune import write_text

        write_text(args.faces_csv, r.per_face.to_csv(index=False))
        print(f"per-face table: {args.faces_csv}")
    if args.plot:
        r.plot(args.plot)
        print(f"chart: {args.plot}")
    if args.html:
        r.to_html(args.html)
        print(f"interactive chart: {args.html}")
    if args.save_params:
        r.best_params.to_json(args.save_params)
        print(f"best parameters: {args.save_params}")
    return 0
