"""``facegen synth``: synthetic faces with exact ground truth."""

from __future__ import annotations

import argparse


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "synth", help="render synthetic faces with exact ground-truth points",
        description="Render N synthetic frontal faces (seeded, deterministic). Per face it "
                    "writes <id>.png, <id>.json (true points, face ellipse, parameters), "
                    "<id>_mask.png (true face mask) and <id>_params.json.",
        epilog="example: facegen synth --n 20 --seed 0 --preset easy --out data_synthetic/easy",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=10, help="number of faces (default 10)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the first face; face k uses seed+k (default 0)")
    p.add_argument("--out", required=True, help="output folder (created if needed)")
    p.add_argument("--preset", choices=("easy", "hard", "all"), default="easy",
                   help="easy: mid tones, good light, plain background; hard: the paper's "
                        "failure cases; all: everything (default easy)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override one generator parameter for every face, e.g. --set monk=9 "
                        "--set beard=true (repeatable; values are JSON)")
    p.add_argument("--quiet", action="store_true", help="do not print one line per face")
    p.set_defaults(func=run)
    return p


def _parse_overrides(items: list[str]) -> dict:
    import json

    from facegen.errors import InvalidParamsError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InvalidParamsError(f"--set needs KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def run(args) -> int:
    from facegen.errors import InvalidParamsError
    from facegen.tools.synthetic import render_face, write_face

    if args.n < 1:
        raise InvalidParamsError(f"--n must be at least 1, got {args.n}")
    if args.seed < 0:
        raise InvalidParamsError(f"--seed must be >= 0, got {args.seed}")
    overrides = _parse_overrides(args.overrides)
    for k in range(args.n):
        face = render_face(args.seed + k, preset=args.preset, **overrides)
        path = write_face(face, args.out)
        if not args.quiet:
            p = face.params
            extra = ",".join(p.cases) or "-"
            print(f"{path}  {p.width}x{p.height}  monk {p.monk}  {p.hair_color} hair  "
                  f"bg {p.background}  cases {extra}")
    return 0
