"""The installed package: the wheel carries the workbench, ``facegen workbench`` serves from any
directory after ``pip install`` (not editable), and its port comes from --port, else
``STREAMLIT_SERVER_PORT``, else 8501."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import tomllib
import urllib.request
import zipfile
from pathlib import Path

import pytest

from facegen.commands.workbench import DEFAULT_PORT, app_path, resolve_port
from facegen.errors import FaceGenError

ROOT = Path(__file__).resolve().parent.parent


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _workbench_files() -> list[Path]:
    """Every file of the checkout's workbench/ (relative), without caches."""
    return sorted(p.relative_to(ROOT / "workbench") for p in (ROOT / "workbench").rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")


# ---------------------------------------------------------------- port


def test_port_flag_wins_over_environment():
    assert resolve_port(8600, {"STREAMLIT_SERVER_PORT": "8700"}) == 8600


def test_port_from_environment_then_default():
    assert resolve_port(None, {"STREAMLIT_SERVER_PORT": " 8700 "}) == 8700
    assert resolve_port(None, {"STREAMLIT_SERVER_PORT": ""}) == DEFAULT_PORT == 8501
    assert resolve_port(None, {}) == 8501


@pytest.mark.parametrize("port, env", [(0, {}), (70000, {}), (-1, {}),
                                       (None, {"STREAMLIT_SERVER_PORT": "http"}),
                                       (None, {"STREAMLIT_SERVER_PORT": "99999"})])
def test_bad_port_is_a_facegen_error(port, env):
    with pytest.raises(FaceGenError, match="port|PORT"):
        resolve_port(port, env)


def test_cli_bad_port_env_is_one_line(tmp_path):
    env = dict(os.environ, STREAMLIT_SERVER_PORT="eighty")
    out = subprocess.run([sys.executable, "-m", "facegen", "workbench"], capture_output=True,
                         text=True, env=env, cwd=tmp_path)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "STREAMLIT_SERVER_PORT" in lines[0]


def test_workbench_without_its_extra_names_the_install_command(monkeypatch, capsys):
    import importlib.util

    from facegen import cli
    from facegen.commands import workbench

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "streamlit" else real(name, *a))
    assert workbench.missing_packages() == ["streamlit"]
    assert cli.main(["workbench"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'facegen[workbench]'" in err[0], err


def test_license_is_an_spdx_expression_and_the_extras_are_named():
    proj = _pyproject()["project"]
    assert proj["license"] == "MIT"
    deps = [d.split(">")[0].split("[")[0] for d in proj["dependencies"]]
    assert len(deps) == len(set(deps)), "a dependency is listed twice"
    heavy = {"streamlit", "streamlit-image-coordinates", "numba", "plotly", "dask", "kaleido"}
    assert not heavy & set(deps), heavy & set(deps)
    extras = proj["optional-dependencies"]
    assert {"workbench", "fast", "dask", "dev", "plot"} <= set(extras)
    assert any(d.startswith("numba") for d in extras["fast"])
    assert any(d.startswith("streamlit>=") for d in extras["workbench"])


def _declared() -> set[str]:
    """The distributions pyproject.toml names (the core and every extra), normalised."""
    import re

    proj = _pyproject()["project"]
    reqs = list(proj["dependencies"]) + [r for v in proj["optional-dependencies"].values()
                                         for r in v]
    return {re.sub(r"[-_.]+", "-", re.match(r"[A-Za-z0-9._-]+", r).group()).lower()
            for r in reqs}


def test_every_package_the_tests_and_benchmarks_import_is_declared():
    """A third-party module that tests/ or benchmarks/ import and that is installed here must
    come from a distribution pyproject.toml names (psutil came in only through another
    package's dependencies until it was declared in the dev extra). Modules no installed
    distribution provides (the checkout's own, an optional anchor such as dlib) are left out."""
    import ast
    import importlib.metadata as md
    import re

    mods: set[str] = set()
    for f in sorted((ROOT / "tests").glob("*.py")) + sorted((ROOT / "benchmarks").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                mods |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods.add(node.module.split(".")[0])
    assert "psutil" in mods          # what this test is about is still imported
    by_module = md.packages_distributions()
    declared = _declared()
    missing = {m: by_module[m] for m in sorted(mods - set(sys.stdlib_module_names))
               if m in by_module and not {re.sub(r"[-_.]+", "-", d).lower()
                                          for d in by_module[m]} & declared}
    assert not missing, f"imported by tests or benchmarks but not in pyproject.toml: {missing}"


def test_checkout_app_found():
    assert app_path() == ROOT / "workbench" / "app.py"


# ---------------------------------------------------------------- packaging config


def test_every_subpackage_is_listed():
    """pyproject lists its packages (to map workbench/ into the wheel); a new facegen
    subpackage missing from that list would be left out of the wheel."""
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "facegen").rglob(
        "__init__.py") if "__pycache__" not in p.parts}
    assert found <= listed, f"add to [tool.setuptools] packages: {sorted(found - listed)}"
    assert {"facegen._workbench", "facegen._workbench.app_pages"} <= listed
    subdirs = {".".join(("facegen", "_workbench") + p.parent.parts) for p in _workbench_files()}
    assert subdirs <= listed, f"add to packages: {sorted(subdirs - listed)}"


def test_workbench_data_files_are_shipped():
    """Every non-Python file in workbench/ matches a package-data pattern of its folder."""
    data = _pyproject()["tool"]["setuptools"]["package-data"]
    for rel in _workbench_files():
        if rel.suffix == ".py":
            continue
        pkg = ".".join(("facegen", "_workbench") + rel.parent.parts)
        patterns = data.get(pkg, [])
        assert any(rel.match(pat) for pat in patterns), \
            f"workbench/{rel} is not in package-data[{pkg!r}] = {patterns}"


# ---------------------------------------------------------------- the wheel, installed


def _free_port() -> int:
    with contextlib.closing(socket.socket()) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _site_packages(python: str) -> str:
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    return subprocess.run([python, "-c", code], capture_output=True, text=True,
                          check=True).stdout.strip()


@pytest.mark.slow
def test_wheel_installs_a_working_workbench(tmp_path):
    # build from a copy, so that build/ and *.egg-info never land in the shared checkout
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for name in ("facegen", "workbench"):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    dist = tmp_path / "dist"
    # an isolated build (the backend pyproject.toml asks for, fresh from the index), so that
    # the build sees what a user's pip sees; its output must carry no deprecation of ours
    out = subprocess.run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist),
                          str(src)], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    log = out.stdout + out.stderr
    assert "Deprecat" not in log, [ln for ln in log.splitlines() if "eprecat" in ln]
    (wheel,) = dist.glob("facegen-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for rel in _workbench_files():
        assert f"facegen/_workbench/{rel.as_posix()}" in names, rel

    # a fresh venv; its dependencies come from this .venv's site-packages through a .pth
    # (a plain path: the editable facegen finder in there is not run), so no network
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    Path(_site_packages(python), "facegen_test_deps.pth").write_text(
        _site_packages(sys.executable) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", python, "install", "--quiet",
                    "--no-deps", "--no-index", str(wheel)], check=True, capture_output=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = subprocess.run([python, "-c", "import facegen; print(facegen.__file__)"],
                           capture_output=True, text=True, check=True, cwd=elsewhere)
    assert str(venv) in where.stdout, where.stdout  # the installed copy, not the checkout

    # the installed pages run (imports beside app.py resolve, the default face analyses)
    code = ("from facegen.commands.workbench import app_path\n"
            "from streamlit.testing.v1 import AppTest\n"
            "app = app_path(); assert '_workbench' in str(app), app\n"
            "for page in ('input', 'expression'):\n"
            "    at = AppTest.from_file(str(app), default_timeout=120)\n"
            "    at.switch_page(f'app_pages/{page}.py'); at.run()\n"
            "    assert not at.exception, [e.value for e in at.exception]\n"
            "print('pages ok')\n")
    out = subprocess.run([python, "-c", code], capture_output=True, text=True, cwd=elsewhere)
    assert out.returncode == 0 and "pages ok" in out.stdout, out.stderr[-3000:]

    port = _free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("STREAMLIT_")}
    env["STREAMLIT_SERVER_PORT"] = str(_free_port())  # --port wins over this
    proc = subprocess.Popen([str(venv / "bin" / "facegen"), "workbench", "--port", str(port)],
                            cwd=elsewhere, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        body = b""
        while time.monotonic() < deadline:
            assert proc.poll() is None, proc.stdout.read().decode(errors="replace")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health",
                                            timeout=2) as resp:
                    body = resp.read()
                    break
            except OSError:
                time.sleep(0.5)
        assert body.strip() == b"ok", "the workbench did not answer its health check in 90 s"
        # the app page itself is served (the script path is the installed copy)
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as resp:
            assert resp.status == 200
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        proc.stdout.close()
