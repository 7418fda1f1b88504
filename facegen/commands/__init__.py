"""Subcommands of the ``facegen`` console script (see facegen/cli.py)."""

#: the choices of every ``--mode``: the modes, then the deprecated names still accepted
MODE_CHOICES = ("robust", "classic", "paper", "default")


def add_mode_arguments(p) -> None:
    """``--mode`` and ``--params``: the parameters a command analyses with."""
    p.add_argument("--mode", choices=MODE_CHOICES, default=None,
                   help="the method: 'robust' (the default: the paper's rules plus a face "
                        "detector, colour constancy, skin model and consistency), 'classic' "
                        "(the paper's rules with our corrections and named departures, no "
                        "detector) or 'paper' (as published); 'default' is classic's old "
                        "name (deprecated)")
    p.add_argument("--params", metavar="P.json",
                   help="parameters (exported by the workbench); a stage left out of the "
                        "file keeps the values of --mode")


def mode_params(mode):
    """The Params of a ``--mode`` value (None: the default mode), with a note on stderr for a
    deprecated name."""
    import sys
    import warnings

    from facegen.params import DEPRECATED_MODES, params_for_mode

    if mode in DEPRECATED_MODES:
        print(f"facegen: --mode {mode} is deprecated; it is now --mode "
              f"{DEPRECATED_MODES[mode]}", file=sys.stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return params_for_mode(mode)


def params_from_args(args):
    """The Params of ``--mode``/``--params`` (the default mode, robust, when neither is
    given; a file's missing values keep the values of ``--mode``)."""
    from pathlib import Path

    from facegen._jsonio import load_json
    from facegen.errors import InvalidParamsError
    from facegen.params import Params

    mode = getattr(args, "mode", None)
    path = getattr(args, "params", None)
    base = mode_params(mode)
    if not path:
        return base
    if not Path(path).is_file():
        raise InvalidParamsError(f"no such parameter file: {path}")
    data = load_json(Path(path), what="parameters")
    if not isinstance(data, dict):
        raise InvalidParamsError(f"{path}: parameters must be a JSON object")
    merged = base.to_dict()
    for stage, values in data.items():
        if isinstance(values, dict) and isinstance(merged.get(stage), dict):
            merged[stage].update(values)
        else:
            merged[stage] = values
    return Params.from_dict(merged)
