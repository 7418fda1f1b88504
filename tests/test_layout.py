"""The package's layout holds: the layers of pyproject.toml's import-linter contracts, and no
module takes another module's private name (facegen, the workbench, the benchmarks)."""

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
