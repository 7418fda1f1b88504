"""The package's layout holds: the layers of pyproject.toml's import-linter contracts, no
module takes another module's private name (facegen, the workbench, the benchmarks), and no
test file imports another (or conftest): shared fixtures are in tests/conftest.py, shared
builders in tests/helpers.py and the case modules."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _lint_imports() -> str:
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    out = subprocess.run([exe, "--config", str(REPO / "pyproject.toml")], cwd=REPO,
                         capture_output=True, text=True)
    return out.returncode, out.stdout + out.stderr


def test_import_contracts_are_kept():
    code, out = _lint_imports()
    assert code == 0, out[-3000:]
    assert "0 broken" in out and "kept" in out


def _module_names(tree: ast.AST) -> set[str]:
    """Names bound to a facegen module (``from facegen.tools import batch``, ``import
    facegen.deformation.warp as warp``)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("facegen"):
            for alias in node.names:
                sub = REPO.joinpath(*node.module.split("."), alias.name)
                if sub.with_suffix(".py").exists() or (sub / "__init__.py").exists():
                    out.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            out.update(a.asname for a in node.names if a.asname and a.name.startswith("facegen"))
    return out


def private_imports(root: Path) -> list[str]:
    """``from M import _name`` (or ``M._name``) where M is another module of the project."""
    found = []
    for path in sorted(root.rglob("*.py")):
        if ".venv" in path.parts:
            continue
        tree = ast.parse(path.read_text(), str(path))
        modules = _module_names(tree)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in modules and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                found.append(f"{path.relative_to(REPO)}:{node.lineno}: "
                             f"{node.value.id}.{node.attr}")
            if isinstance(node, ast.ImportFrom) and node.module and (
                    node.module.startswith("facegen") or node.level or root.name == "workbench"):
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        found.append(f"{path.relative_to(REPO)}:{node.lineno}: "
                                     f"from {node.module} import {alias.name}")
    return found


def test_no_module_takes_another_modules_private_name():
    found = private_imports(REPO / "facegen") + private_imports(REPO / "workbench")
    assert not found, "\n".join(found)


def test_the_private_name_check_sees_a_private_import(tmp_path):
    """The check itself: a planted private import is found."""
    pkg = tmp_path / "workbench"
    pkg.mkdir()
    (pkg / "page.py").write_text("from facegen.deformation.warp import _backend\n"
                                 "import facegen.tools.batch as batch\nbatch._stop\n")
    global REPO
    saved, REPO = REPO, tmp_path
    try:
        assert private_imports(pkg) == ["workbench/page.py:1: from facegen.deformation.warp "
                                        "import _backend", "workbench/page.py:3: batch._stop"]
    finally:
        REPO = saved


def cross_test_imports(root: Path) -> list[str]:
    """Where a ``tests/test_*.py`` imports another test module, or ``conftest`` (shared
    fixtures belong in conftest.py, shared builders in helpers.py or the case modules)."""
    tests = {p.stem for p in root.glob("test_*.py")} | {"conftest"}
    found = []
    for path in sorted(root.glob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [("." * node.level) + node.module]
            elif isinstance(node, ast.ImportFrom):       # from . import test_x
                names = ["." + a.name for a in node.names]
            else:
                continue
            for name in names:
                top = name.lstrip(".").split(".")
                if top[0] in tests or (top[0] == "tests" and len(top) > 1 and top[1] in tests):
                    found.append(f"{path.name}:{node.lineno}: imports {name}")
    return found



def test_no_test_file_imports_another():
    found = cross_test_imports(REPO / "tests")
    assert not found, "\n".join(found)


def test_the_test_import_check_sees_a_test_importing_another(tmp_path):
    """The check itself: planted imports of another test file and of conftest are found,
    a helper module's is not."""
    (tmp_path / "test_a.py").write_text("def face():\n    return 1\n")
    (tmp_path / "test_b.py").write_text(
        "import numpy\nfrom helpers import face_points\n\n\ndef test_b():\n"
        "    from test_a import face\n    import tests.test_a\n    from conftest import X\n")
    assert cross_test_imports(tmp_path) == ["test_b.py:6: imports test_a",
                                      "test_b.py:7: imports tests.test_a",
                                      "test_b.py:8: imports conftest"]
