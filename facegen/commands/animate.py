"""``facegen animate``: an expression from intensity 0 to 1 and back, as a GIF or an MP4."""

from __future__ import annotations

import argparse

EXAMPLE = """\
examples:
  facegen animate photo.jpg --expression happy --frames 24 -o happy.gif
  facegen animate photo.jpg -e sad --points photo.pts --fps 12 -o sad.mp4

--frames is the number of frames from intensity 0 to 1 (both included); the file plays them
forth and back (2 x frames - 2 frames in all), as the workbench's Expression page does. An
.mp4 needs imageio-ffmpeg: pip install 'facegen[video]'."""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "animate", help="an expression from intensity 0 to 1 and back (GIF, MP4)",
        description="Generate an expression at evenly spaced intensities from 0 to 1 and\n"
                    "write them, played forth and back, as an animated GIF or an MP4.",
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("image", metavar="IMG", help="a colour photo of a neutral frontal face")
    p.add_argument("--expression", "-e", required=True, metavar="NAME",
                   help="happy, sad, angry, tired, an atomic action, or an expression .json")
    p.add_argument("--frames", "-n", type=int, default=24, metavar="N",
                   help="frames from intensity 0 to 1 (default 24)")
    p.add_argument("--fps", type=float, default=12.0, help="frames per second (default 12)")
    p.add_argument("--points", metavar="P.json|P.pts",
                   help="feature points to use instead of analysing the photo")
    from facegen.commands import add_mode_arguments

    add_mode_arguments(p)
    p.add_argument("--strict", action="store_true",
                   help="fail where a displacement would fold a triangle instead of "
                        "shortening it")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.add_argument("-o", "--output", required=True, metavar="OUT.gif|OUT.mp4",
                   help="where to write the animation")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from pathlib import Path

    from facegen.commands import params_from_args
    from facegen.errors import InvalidParamsError
    from facegen.io import load_image
    from facegen.tools.animate import FORMATS, expression_frames, intensities, write_animation
    from facegen.tools.progress import progress_bar

    out = Path(args.output)
    if out.suffix.lower() not in FORMATS:
        raise InvalidParamsError(f"-o {out}: name it *.gif or *.mp4")
    if out.suffix.lower() == ".mp4":
        import importlib.util

        if importlib.util.find_spec("imageio_ffmpeg") is None:
            raise InvalidParamsError("an .mp4 needs the imageio-ffmpeg package; install it "
                                     "with: pip install 'facegen[video]' (or write a .gif)")
    if not args.fps > 0:
        raise InvalidParamsError(f"--fps must be > 0, got {args.fps}")
    intensities(args.frames)                       # refuse a bad count before any work
    if args.points and not Path(args.points).is_file():
        raise InvalidParamsError(f"no such points file: {args.points}")
    params = params_from_args(args)
    image = load_image(args.image)
    if args.points:
        from facegen.points import read_points

        points = read_points(args.points)
    else:
        from facegen.analysis.pipeline import analyze

        points = analyze(image, params).points
    with progress_bar(total=args.frames, desc="frames", unit="frame",
                      disable=args.quiet) as bar:
        frames = expression_frames(image, points, args.expression, args.frames, params=params,
                                   clamp=not args.strict, progress=lambda i, n: bar.update(1))
    write_animation(out, frames, duration=1.0 / args.fps)
    h, w = frames[0].shape[:2]
    print(f"wrote {out} ({w}x{h}, {2 * len(frames) - 2} frames at {args.fps:g} fps): "
          f"{args.expression}, intensity 0 -> 1 -> 0")
    return 0
