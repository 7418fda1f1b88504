"""``facegen evaluate``: score predicted points against references."""

from __future__ import annotations

import argparse

EPILOG = """examples:
  facegen evaluate pred.json data_synthetic/easy/easy_0000.json
  facegen evaluate photo.points.json photo.pts
  facegen evaluate --images data_synthetic/easy --refs data_synthetic/easy \
      --csv errors.csv --plot errors.png --ced ced.csv --ced ced.png
  facegen evaluate --images ../shared/dev_faces --refs ../shared/dev_faces \
      --modes paper,default,robust --ced ced.html
  facegen evaluate --pred-dir out/ --refs ../shared/dev_faces

Per group it prints the normalised mean error (mean distance / distance between the
reference's outer eye corners, in %) over the points present in both sets, and the missing
rate (reference points the prediction lacks). Per face: FR@10% (the share of faces whose NME
is over 10 %; a face with no point found counts as over), AUC@10% (the area under the
cumulative error distribution from 0 to 10 %, over 10: 1 is perfect) and the CED curve
itself (--ced: .csv, .png or .html). --modes analyses the images once per mode and reports
each, with one CED curve per mode. Files are matched by name without extension (and without
.ibug68 / .points); *_mask and *_params files are ignored. Nose bridge points that a
68-point reference only estimates are not scored. Results go to stdout; the progress bar
and the per-image lines to stderr (--quiet: neither)."""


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
    p.add_argument("--modes", metavar="LIST",
                   help="with --images: analyse with each of these modes (comma-separated, "
                        "e.g. paper,default,robust) and compare them")
    p.add_argument("--threshold", type=float, default=10.0, metavar="PCT",
                   help="NME (%% of the outer-eye distance) over which a face fails, for FR "
                        "and AUC (default 10)")
    p.add_argument("--csv", metavar="FILE", help="write the per-image, per-point table here")
    p.add_argument("--plot", metavar="FILE",
                   help="write the per-group errors as a chart (.png, .svg, .pdf, .html)")
    p.add_argument("--ced", metavar="FILE", action="append", default=[],
                   help="write the cumulative error distribution, one curve per mode: .csv "
                        "(label, error_pct, fraction), .png, .svg, .pdf or .html (repeatable)")
    p.add_argument("--corrections", action="store_true",
                   help="also score the Table 1 correction points")
    p.add_argument("--quiet", "-q", action="store_true",
                   help="no progress bar and no per-image lines")
    p.set_defaults(func=run)
    return p


def _modes(args) -> list[str]:
    from facegen.errors import InvalidParamsError
    from facegen.params import MODES

    if not args.modes:
        return []
    if not args.images:
        raise InvalidParamsError("--modes needs --images (the analysis runs once per mode)")
    if args.mode or args.params:
        raise InvalidParamsError("give --modes or --mode/--params, not both")
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise InvalidParamsError(f"--modes: unknown mode(s) {', '.join(bad) or '(none)'}; "
                                 f"choose from {', '.join(MODES)}")
    return list(dict.fromkeys(modes))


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
    if not args.threshold > 0:
        raise InvalidParamsError(f"--threshold must be > 0, got {args.threshold}")
    for f in args.ced:
        if Path(f).suffix.lower() not in (".csv", ".png", ".svg", ".pdf", ".html"):
            raise InvalidParamsError(f"--ced {f}: name it *.csv, *.png, *.svg, *.pdf or *.html")
    modes = _modes(args)
    tables: dict[str, object] = {}
    if pair:
        if args.ref is None:
            raise InvalidParamsError("give both PRED and REF point files")
        tables["prediction"] = ev.point_table(args.pred, args.ref, image=Path(args.pred).stem,
                                              **kwargs)
    elif many:
        if args.refs is None:
            raise InvalidParamsError("--pred-dir/--images need --refs DIR")
        from facegen.commands import params_from_args
        from facegen.params import params_for_mode

        if modes:
            runs = {m: params_for_mode(m) for m in modes}
        elif args.images:
            runs = {args.mode or ("params" if args.params else "robust"): params_from_args(args)}
        else:
            runs = {Path(args.pred_dir).name or "prediction": None}
        for label, params in runs.items():
            table = ev.evaluate_dirs(refs=args.refs, pred_dir=args.pred_dir,
                                     images=args.images, params=params,
                                     progress=not args.quiet, **kwargs)
            if table.empty:
                raise InvalidParamsError(f"nothing to score: no usable reference in {args.refs}")
            tables[label] = table
    else:
        raise InvalidParamsError("give PRED REF, or --pred-dir DIR / --images DIR with "
                                 "--refs DIR (see --help)")
    errors = {}
    for label, table in tables.items():
        if len(tables) > 1:
            print(f"== {label}")
        summary = ev.summarize(table)
        print(ev.format_summary(summary))
        errors[label] = ev.face_errors(table)
        print(ev.format_face_metrics(ev.face_metrics(table, args.threshold)))
        if table["image"].nunique() > 1:
            wide = ev.by_image(table).sort_values(["miss_all", "nme_all"], ascending=False)
            print("worst images (missing %, NME %):  " + ",  ".join(
                f"{name} {row['miss_all']:.0f}/"
                + (f"{row['nme_all']:.1f}" if row["nme_all"] == row["nme_all"] else "-")
                for name, row in wide.head(5).iterrows()))
    if len(tables) > 1:
        t = args.threshold
        print(f"{'mode':<12}{'NME %':>8}{'missing %':>11}{f'FR@{t:g}% ':>10}{f'AUC@{t:g}%':>10}")
        for label, table in tables.items():
            s = ev.summarize(table).loc["all"]
            m = ev.face_metrics(table, t)
            print(f"{label:<12}{s['nme']:8.2f}{s['missing_rate']:11.2f}{m['fr']:10.1f}"
                  f"{m['auc']:10.3f}")
    if args.csv:
        import pandas as pd

        both = pd.concat([t.assign(mode=label) for label, t in tables.items()],
                         ignore_index=True) if len(tables) > 1 else next(iter(tables.values()))
        _write_csv(both, args.csv)
        print(f"per-point table: {args.csv}")
    if args.plot:
        from facegen.tools.figures import save_figure

        label, table = next(reversed(tables.items()))
        n = table["image"].nunique()
        fig = ev.summary_figure(ev.summarize(table), title=f"{label}: {n} image(s), "
                                f"{len(table)} reference points")
        save_figure(fig, args.plot)
        print(f"chart: {args.plot}")
    for f in args.ced:
        if Path(f).suffix.lower() == ".csv":
            _write_csv(ev.ced_table(errors, args.threshold), f)
        else:
            from facegen.tools.figures import save_figure

            save_figure(ev.ced_figure(errors, args.threshold), f)
        print(f"CED: {f}")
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
