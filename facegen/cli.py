"""The ``facegen`` console script.

Each subcommand lives in ``facegen/commands/<name>.py`` and exposes
``register(subparsers) -> argparse.ArgumentParser`` whose parser sets ``func(args) -> int``.
Command modules import the heavy parts of facegen inside ``func`` so that ``--help`` is fast.
Any :class:`FaceGenError` ends the program with a one-line message and exit status 1 (no
traceback unless ``--debug``); usage errors exit with 2, as argparse does.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from facegen import __version__
from facegen.errors import FaceGenError

COMMANDS = ("analyze", "generate", "animate", "batch", "evaluate", "synth", "tune",
            "workbench")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="facegen",
        description="New facial expressions from one neutral face photo by triangular "
                    "geometric deformation (Sheu, Hsieh & Shou 2014).",
        epilog="Run 'facegen COMMAND --help' for a command's options and an example.",
    )
    parser.add_argument("--version", action="version", version=f"facegen {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the full traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"facegen.commands.{name}")
        except ModuleNotFoundError as exc:  # a command not built yet
            if exc.name != f"facegen.commands.{name}":
                raise
            continue
        module.register(sub)
    return parser


class _StderrHandler(logging.StreamHandler):
    """A handler writing to whatever ``sys.stderr`` is when a record comes (a test's capture,
    a redirected stream), never to a stream closed since."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _value) -> None:
        pass


_HANDLER = _StderrHandler()


def configure_logging(*, quiet: bool = False, debug: bool = False) -> None:
    """The ``facegen`` logger to stderr: INFO (WARNING with ``--quiet``, DEBUG with
    ``--debug``). Results go to stdout, so they are never mixed with it."""
    log = logging.getLogger("facegen")
    _HANDLER.setFormatter(logging.Formatter("%(message)s"))
    if _HANDLER not in log.handlers:
        log.addHandler(_HANDLER)
    log.setLevel(logging.DEBUG if debug else logging.WARNING if quiet else logging.INFO)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    configure_logging(quiet=bool(getattr(args, "quiet", False)), debug=args.debug)
    try:
        return int(args.func(args) or 0)
    except FaceGenError as exc:
        if args.debug:
            raise
        print(f"facegen {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"facegen {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
