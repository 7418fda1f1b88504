"""``facegen evaluate``: score predicted points against references."""

from __future__ import annotations

import argparse

EPILOG = """examples:
  facegen evaluate pred.json data_synthetic/easy/easy_0000.json
  facegen evaluate photo.points.json photo.pts
  facegen evaluate --images data_synthetic/easy --refs data_synthetic/easy \
      --csv errors.csv --plot errors.png
  facegen evaluate --pred-dir out/ --refs ../shared/dev_faces

Per group it prints the normalised mean error (mean distance / distance between the
reference's outer eye corners, in %) over the points present in both sets, and the failure
rate (reference points the prediction lacks). Files are matched by name without extension
(and without .ibug68 / .points); *_mask and *_params files are ignored. Nose bridge points that
a 68-point reference only estimates are not scored."""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "evaluate", help="score predicted points against reference points",
        description="Compare predicted feature points with references (our JSON, iBUG .pts, "
                    "a JSON list of 68 [x, y] or {\"points68\": [...]}).",
        epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("pred", nargs="?", help="predicted points file (one pair mode)")
    p.add_argument("ref", nargs="?", help="reference points file (one pair mode)")
    p.add_argument("--pred-dir", help="folder of predicted point files")
    p.add_argument("--images", help="folder of images to analyse first (facegen.analyze)")
    p.add_argument("--refs", help="folder of reference point files")
    from facegen.commands import add_mode_arguments

    add_mode_arguments(p)
    p.add_argument("--csv", metavar="FILE", help="write the per-image, per-point table here")
    p.add_argument("--plot", metavar="FILE", help="write a PNG chart of the per-group errors")
    p.add_argument("--corrections", action="store_true",
                   help="also score the Table 1 correction points")
    p.add_argument("--quiet", action="store_true", help="no per-image lines")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from pathlib import Path

    from facegen.errors import InvalidParamsError
    from facegen.tools import evaluate as ev

    kwargs = {"include_corrections": args.corrections}
    pair = args.pred is not None or args.ref is not None
    many = args.pred_dir is not None or args.images is not None or args.refs is not None
    if pair and many:
        raise InvalidParamsError("give either PRED REF or --pred-dir/--images with --refs, "
                                 "not both")
    if pair:
        if args.ref is None:
            raise InvalidParamsError("give both PRED and REF point files")
        table = ev.point_table(args.pred, args.ref, image=Path(args.pred).stem, **kwargs)
    elif many:
        if args.refs is None:
            raise InvalidParamsError("--pred-dir/--images need --refs DIR")
        from facegen.commands import params_from_args

        params = params_from_args(args) if args.images else None
        table = ev.evaluate_dirs(refs=args.refs, pred_dir=args.pred_dir, images=args.images,
                                 params=params, progress=not args.quiet, **kwargs)
        if table.empty:
            raise InvalidParamsError(f"nothing to score: no usable reference in {args.refs}")
    else:
        raise InvalidParamsError("give PRED REF, or --pred-dir DIR / --images DIR with "
                                 "--refs DIR (see --help)")
    summary = ev.summarize(table)
    print(ev.format_summary(summary))
    if table["image"].nunique() > 1:
        wide = ev.by_image(table).sort_values(["fail_all", "nme_all"], ascending=False)
        print("worst images (failure %, NME %):  " + ",  ".join(
            f"{name} {row['fail_all']:.0f}/"
            + (f"{row['nme_all']:.1f}" if row["nme_all"] == row["nme_all"] else "-")
            for name, row in wide.head(5).iterrows()))
    if args.csv:
        _write_csv(table, args.csv)
        print(f"per-point table: {args.csv}")
    if args.plot:
        n = table["image"].nunique()
        ev.plot_summary(summary, args.plot, title=f"{n} image(s), {len(table)} reference points")
        print(f"chart: {args.plot}")
    return 0


def _write_csv(table, path) -> None:
    import os
    import tempfile
    from pathlib import Path

    from facegen.errors import InvalidParamsError

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
        with os.fdopen(fd, "w") as fh:
            table.to_csv(fh, index=False)
        os.replace(tmp, path)
    except OSError as exc:
        raise InvalidParamsError(f"cannot write {path}: {exc.strerror or exc}") from None
