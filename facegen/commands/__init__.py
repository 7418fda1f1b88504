"""Subcommands of the ``facegen`` console script (see facegen/cli.py)."""


def add_mode_arguments(p) -> None:
    """``--mode`` and ``--params``: the parameters a command analyses with."""
    p.add_argument("--mode", choices=("paper", "default", "robust"), default=None,
                   help="the method: 'paper' (as published), 'default' (with our named "
                        "departures) or 'robust' (plus the face prior, colour constancy, "
                        "skin model and consistency; the default unless --params is given)")
    p.add_argument("--params", metavar="P.json",
                   help="parameters (exported by the workbench); a stage left out of the "
                        "file keeps the values of --mode")


def params_from_args(args):
    """The Params of ``--mode``/``--params`` (robust when neither is given)."""
    from pathlib import Path

    from facegen._jsonio import load_json
    from facegen.errors import InvalidParamsError
    from facegen.params import Params, params_for_mode

    mode = getattr(args, "mode", None)
    path = getattr(args, "params", None)
    base = params_for_mode(mode or ("default" if path else "robust"))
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
