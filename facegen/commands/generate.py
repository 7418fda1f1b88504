"""``facegen generate``: one new expression from one neutral photo."""

from __future__ import annotations

import argparse

EXAMPLE = """\
examples:
  facegen generate photo.jpg --expression happy -o happy.png
  facegen generate photo.jpg --expression sad --intensity 0.6 --points photo.points.json -o sad.png
  facegen generate photo.jpg --expression happy --displace mouth_r_corner=-2,-3 \\
      mouth_l_corner=2,-3 -o big_smile.png
  facegen generate photo.jpg --expression happy --intensity 0 --transfer eye_r:forehead \\
      -o third_eye.png

Points come from --points (a JSON written by 'facegen analyze --json', a 68-point .pts or
.json, or a points .csv), else from analysing the photo. --displace moves named points by
DX,DY pixels (x right, y down) on top of the expression; point names are in
FEATURE_POINTS.md (brow_r_inner, eye_l_top, mouth_r_corner, ...)."""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "generate", help="make a new expression from a neutral photo",
        description="Deform the organ triangles of a neutral face photo into an expression\n"
                    "(the paper's Tables 2-5) and write the new image.",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("image", metavar="IMG", help="a colour photo of a neutral frontal face")
    p.add_argument("--expression", "-e", required=True, metavar="NAME",
                   help="happy, sad, angry, tired, or an atomic action (frown, brow_raise, "
                        "corners_up, corners_down, eye_close, lower_lid_raise), or an "
                        "expression .json file")
    p.add_argument("--intensity", "-k", type=float, default=1.0, metavar="K",
                   help="0 = unchanged, 1 = the paper's amounts (default), up to 1.5")
    p.add_argument("--points", metavar="P.json|P.pts",
                   help="feature points to use instead of analysing the photo")
    p.add_argument("--displace", nargs="+", action="extend", default=[], metavar="NAME=DX,DY",
                   help="extra per-point displacement in pixels (repeatable)")
    p.add_argument("--params", metavar="P.json", help="parameters (exported by the workbench)")
    p.add_argument("--clamp", action="store_true",
                   help="shorten a displacement that would fold a triangle to the largest "
                        "safe step (the default; the share applied is printed)")
    p.add_argument("--strict", action="store_true",
                   help="fail (exit status 1, naming the point) where the full displacement "
                        "would fold a triangle, instead of shortening it")
    p.add_argument("--transfer", action="append", default=[], metavar="ORGAN:PLACE",
                   help="then draw an organ's triangles at another place (the paper's "
                        "Conclusions): ORGAN eye_r, eye_l, brow_r, brow_l or mouth, PLACE "
                        "forehead, an organ's name or X,Y, optionally :SCALE (eye_r:forehead, "
                        "eye_l:mouth, mouth:250,90:0.8); repeatable")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png",
                   help="where to write the new image (.png, .jpg, .webp, .tif)")
    p.add_argument("--points-out", metavar="FILE",
                   help="also write where every feature point went (.json with the 68-point "
                        "set when 68 came in, .csv, or .pts for a 68-point input, 1-based)")
    p.set_defaults(func=run)
    return p


def parse_displacements(items: list[str]) -> dict[str, tuple[float, float]]:
    """``["mouth_r_corner=-2,3", ...]`` -> ``{"mouth_r_corner": (-2.0, 3.0)}``.

    Raises
    ------
    InvalidParamsError
        Not ``NAME=DX,DY``, an unknown point name, a non-finite number, or a point twice.
    """
    import math

    from facegen.errors import InvalidParamsError
    from facegen.points import POINT_SPECS

    out: dict[str, tuple[float, float]] = {}
    for item in items:
        name, sep, rest = item.partition("=")
        name = name.strip()
        try:
            if not sep:
                raise ValueError
            dx, dy = (float(v) for v in rest.split(","))
        except ValueError:
            raise InvalidParamsError(
                f"--displace {item!r} is not NAME=DX,DY (e.g. mouth_r_corner=-2,3)") from None
        if name not in POINT_SPECS:
            raise InvalidParamsError(
                f"--displace: unknown point {name!r}; names are in FEATURE_POINTS.md "
                "(e.g. mouth_r_corner, brow_l_inner, eye_r_top)")
        if not (math.isfinite(dx) and math.isfinite(dy)):
            raise InvalidParamsError(f"--displace {item!r}: DX and DY must be finite numbers")
        if name in out:
            raise InvalidParamsError(f"--displace: point {name!r} is given twice")
        out[name] = (dx, dy)
    return out


def run(args) -> int:
    import time
    from pathlib import Path

    from facegen.errors import InvalidParamsError
    from facegen.io import load_image, save_image
    from facegen.params import Params
    from facegen.points import read_points

    displacements = parse_displacements(args.displace)
    out = Path(args.output)
    if args.points_out and Path(args.points_out).suffix.lower() not in (".json", ".csv", ".pts"):
        raise InvalidParamsError(f"--points-out {args.points_out}: name it *.json, *.csv or "
                                 "*.pts")
    src = Path(args.image)
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise InvalidParamsError(f"-o {out} is the input photo; write the result elsewhere")
    params = None
    if args.params:
        if not Path(args.params).is_file():
            raise InvalidParamsError(f"no such parameter file: {args.params}")
        params = Params.from_json(Path(args.params))

    if args.points and not Path(args.points).is_file():
        raise InvalidParamsError(f"no such points file: {args.points}")
    image = load_image(src)

    from facegen.deformation.generate import generate  # the deformation module loads only now

    t0 = time.perf_counter()
    if args.points:
        points, how = read_points(args.points), f"points from {Path(args.points).name}"
    else:
        from facegen.analysis.pipeline import analyze

        points = analyze(image, params).points
        how = f"points by analysis in {(time.perf_counter() - t0) * 1e3:.0f} ms"
    t1 = time.perf_counter()
    result = generate(image, points, expression=args.expression, intensity=args.intensity,
                      displacements=displacements or None, params=params,
                      clamp=not args.strict)
    for item in args.transfer:  # the Conclusions' region transfer, over the expression
        from facegen.deformation.transfer import parse_transfer, transfer

        organ, to, scale = parse_transfer(item)
        result.image = transfer(image, points, organ, to, scale, params=params,
                                into=result.image).image
    t2 = time.perf_counter()
    save_image(out, result.image)
    if args.points_out:
        from facegen.points import write_points

        write_points(args.points_out, result.target_points)
    h, w = result.image.shape[:2]
    extra = f", {len(displacements)} point(s) displaced" if displacements else ""
    print(f"wrote {out} ({w}x{h}): {args.expression} at intensity {args.intensity:g}{extra}; "
          f"{how}, generated in {(t2 - t1) * 1e3:.0f} ms; {result.summary()}")
    if args.points_out:
        print(f"moved points: {args.points_out}")
    return 0
