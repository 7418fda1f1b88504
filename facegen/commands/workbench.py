"""``facegen workbench``: the Streamlit workbench in the browser."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path

#: Streamlit's own default port, used when neither --port nor STREAMLIT_SERVER_PORT is given.
DEFAULT_PORT = 8501
#: The interface served when --host does not say otherwise: this machine only.
DEFAULT_HOST = "127.0.0.1"
#: The byte budget of the workbench's pictures in MB when neither --cache-mb nor
#: FACEGEN_CACHE_MB says otherwise (the same value as ``workbench/state.py``'s
#: ``DEFAULT_CACHE_MB``; tests/test_workbench_state.py checks that they agree).
DEFAULT_CACHE_MB = 2048
#: The smallest budget accepted (a 12 MP photo's analysis needs a few hundred MB).
MIN_CACHE_MB = 64
#: Seconds the Streamlit server is given to stop on SIGTERM before it is killed.
STOP_TIMEOUT = 10.0
#: glibc's malloc settings for the server, each kept when the environment already sets it.
#: Every session's reruns run on threads of their own, and glibc gives threads arenas of
#: their own (up to 8 per core), each keeping what it freed; and after a large block is
#: freed it raises its mmap threshold (up to 32 MB), so the next photo-sized arrays (a
#: 12 MP mask is 12 MB) come from those arenas and stay in them. Two arenas and a fixed 4 MB
#: threshold hand every picture-sized array back to the system when it is freed.
#: (Ignored by other C libraries.)
MALLOC_ENV = {"MALLOC_ARENA_MAX": "2", "MALLOC_MMAP_THRESHOLD_": str(4 << 20)}


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "workbench", help="open the browser workbench",
        description="Serve the workbench (every stage, its maps and sliders) on localhost.",
        epilog="example: facegen workbench photo.jpg --port 8502\n"
               "The port is --port, else $STREAMLIT_SERVER_PORT, else 8501. It listens on\n"
               "127.0.0.1 (this machine only) unless --host says otherwise, e.g. --host\n"
               "0.0.0.0 to serve a classroom: then anyone on that network can open it and\n"
               "see the photos uploaded to it.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("image", nargs="?", help="a photo to open first (default: the astronaut)")
    p.add_argument("--port", type=int, default=None,
                   help=f"port (default: $STREAMLIT_SERVER_PORT, else {DEFAULT_PORT})")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"interface to listen on (default: {DEFAULT_HOST}, this machine only; "
                        "0.0.0.0 serves every network the machine is on)")
    p.add_argument("--cache-mb", type=int, default=None, metavar="MB",
                   help="byte budget of the pictures kept for every session together (photos, "
                        "analyses, views, sessions kept for a reload), in MB (default: "
                        f"$FACEGEN_CACHE_MB, else {DEFAULT_CACHE_MB})")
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


def resolve_cache_mb(cache_mb: int | None, environ=None) -> int:
    """The pictures' budget in MB: ``cache_mb`` when given, else ``FACEGEN_CACHE_MB``, else
    :data:`DEFAULT_CACHE_MB`.

    Raises
    ------
    FaceGenError
        When the budget is not a whole number of at least :data:`MIN_CACHE_MB`.
    """
    from facegen.errors import FaceGenError

    environ = os.environ if environ is None else environ
    where = "--cache-mb"
    if cache_mb is None:
        text = environ.get("FACEGEN_CACHE_MB", "").strip()
        if not text:
            return DEFAULT_CACHE_MB
        where = "FACEGEN_CACHE_MB"
        try:
            cache_mb = int(text)
        except ValueError:
            raise FaceGenError(f"{where}={text!r} is not a whole number of MB") from None
    if cache_mb < MIN_CACHE_MB:
        raise FaceGenError(f"{where} {cache_mb} is too small; give at least {MIN_CACHE_MB} MB")
    return cache_mb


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


def command(args, environ=None) -> tuple[list[str], dict[str, str]]:
    """The ``streamlit run`` command line and its environment for ``args``."""
    from facegen.io import load_image

    port = resolve_port(args.port, environ)
    cache_mb = resolve_cache_mb(getattr(args, "cache_mb", None), environ)
    host = getattr(args, "host", None) or DEFAULT_HOST
    env = dict(os.environ if environ is None else environ)
    env["FACEGEN_CACHE_MB"] = str(cache_mb)
    for key, value in MALLOC_ENV.items():
        env.setdefault(key, value)
    if args.image:
        load_image(args.image)  # refuse a bad image here, with our message
        env["FACEGEN_IMAGE"] = os.path.abspath(args.image)
    app = app_path()
    # the settings of .streamlit/config.toml, which streamlit reads only from the current
    # directory (tests/test_workbench.py checks that the two agree)
    cmd = [sys.executable, "-m", "streamlit", "run", str(app), "--server.port", str(port),
           "--server.address", host, "--server.headless", "true",
           "--server.enableXsrfProtection", "true", "--browser.gatherUsageStats", "false",
           "--client.toolbarMode", "minimal", "--server.maxUploadSize", "100"]
    return cmd, env


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """On Linux, the Streamlit server gets SIGTERM when ``facegen workbench`` dies, even
    by SIGKILL (prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def serve(cmd: list[str], env: dict[str, str]) -> int:
    """Run the Streamlit server ``cmd`` until it ends; SIGTERM and SIGINT to this process
    stop it (SIGTERM, then SIGKILL after :data:`STOP_TIMEOUT` s) and return 128 + the
    signal's number."""
    got: list[int] = []
    procs: list[subprocess.Popen] = []

    def stop(signum, frame):
        got.append(signum)
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)

    old = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    proc = subprocess.Popen(cmd, env=env,
                            preexec_fn=_die_with_parent if sys.platform == "linux" else None)
    procs.append(proc)
    if got:  # a signal came while it was starting
        proc.send_signal(signal.SIGTERM)
    try:
        while True:
            try:
                code = proc.wait(timeout=STOP_TIMEOUT if got else None)
                break
            except subprocess.TimeoutExpired:
                proc.kill()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if proc.poll() is None:  # an exception of our own: the server does not outlive us
            proc.kill()
            proc.wait()
    return 128 + got[0] if got else code


def run(args) -> int:
    from facegen.errors import FaceGenError

    missing = missing_packages()
    if missing:
        raise FaceGenError(f"the workbench needs {', '.join(missing)}, which this environment "
                           f"lacks; install it with: {INSTALL_HINT}")
    cmd, env = command(args)
    host = cmd[cmd.index("--server.address") + 1]
    if host not in ("127.0.0.1", "localhost", "::1"):
        print(f"facegen workbench: serving on {host}: anyone on that network who can reach "
              "this machine can open the workbench and see the photos uploaded to it.",
              file=sys.stderr)
    return serve(cmd, env)
