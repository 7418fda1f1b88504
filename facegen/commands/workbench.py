"""``facegen workbench``: the Streamlit workbench in the browser."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

#: Streamlit's own default port, used when neither --port nor STREAMLIT_SERVER_PORT is given.
DEFAULT_PORT = 8501


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "workbench", help="open the browser workbench",
        description="Serve the workbench (every stage, its maps and sliders) on localhost.",
        epilog="example: facegen workbench photo.jpg --port 8502\n"
               "The port is --port, else $STREAMLIT_SERVER_PORT, else 8501.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("image", nargs="?", help="a photo to open first (default: the astronaut)")
    p.add_argument("--port", type=int, default=None,
                   help=f"port on localhost (default: $STREAMLIT_SERVER_PORT, else {DEFAULT_PORT})")
    p.set_defaults(func=run)
    return p


def resolve_port(port: int | None, environ=None) -> int:
    """The port to serve on: ``port`` when given, else ``STREAMLIT_SERVER_PORT``, else 8501.

    Raises
    ------
    FaceGenError
        When the port (given or from the environment) is not a whole number in 1-65535.
    """
    from facegen.errors import FaceGenError

    environ = os.environ if environ is None else environ
    where = "--port"
    if port is None:
        text = environ.get("STREAMLIT_SERVER_PORT", "").strip()
        if not text:
            return DEFAULT_PORT
        where = "STREAMLIT_SERVER_PORT"
        try:
            port = int(text)
        except ValueError:
            raise FaceGenError(f"{where}={text!r} is not a port number; set it to a whole "
                               "number in 1-65535 or pass --port") from None
    if not 1 <= port <= 65535:
        raise FaceGenError(f"{where} {port} is out of range; use a port in 1-65535")
    return port


def app_path() -> Path:
    """The workbench's ``app.py``: the copy installed with the package
    (``facegen/_workbench``, see pyproject.toml) or, in a checkout, ``workbench/app.py``."""
    from facegen.data import REPO_ROOT
    from facegen.errors import FaceGenError

    here = Path(__file__).resolve().parent.parent
    for app in (here / "_workbench" / "app.py", REPO_ROOT / "workbench" / "app.py"):
        if app.is_file():
            return app
    raise FaceGenError(f"the workbench is missing from this installation (no {here / '_workbench'}"
                       "); reinstall it with `pip install .` from the project's checkout")


#: The one command that installs what the workbench needs beyond the core.
INSTALL_HINT = "pip install 'facegen[workbench]'"


def missing_packages() -> list[str]:
    """The workbench's packages (the ``[workbench]`` extra) that are not installed."""
    import importlib.util

    mods = {"streamlit": "streamlit",
            "streamlit_image_coordinates": "streamlit-image-coordinates", "plotly": "plotly"}
    return [pkg for mod, pkg in mods.items() if importlib.util.find_spec(mod) is None]


def run(args) -> int:
    from facegen.errors import FaceGenError
    from facegen.io import load_image

    missing = missing_packages()
    if missing:
        raise FaceGenError(f"the workbench needs {', '.join(missing)}, which this environment "
                           f"lacks; install it with: {INSTALL_HINT}")
    port = resolve_port(args.port)
    env = dict(os.environ)
    if args.image:
        load_image(args.image)  # refuse a bad image here, with our message
        env["FACEGEN_IMAGE"] = os.path.abspath(args.image)
    app = app_path()
    # the settings of .streamlit/config.toml, which streamlit reads only from the current
    # directory (tests/test_workbench.py checks that the two agree)
    cmd = [sys.executable, "-m", "streamlit", "run", str(app), "--server.port", str(port),
           "--server.headless", "true", "--browser.gatherUsageStats", "false",
           "--client.toolbarMode", "minimal", "--server.maxUploadSize", "100"]
    return subprocess.call(cmd, env=env)
