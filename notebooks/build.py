"""Build the teaching notebooks from their sources: ``notebooks/src/<name>.py`` (jupytext
percent format: ``# %%`` code cells, ``# %% [markdown]`` text cells) -> ``notebooks/<name>.ipynb``,
stored without outputs::

    .venv/bin/python notebooks/build.py            # writes every notebooks/*.ipynb
    .venv/bin/python notebooks/build.py --check    # exit 1 when one is out of date

Edit the source, then run this (or open the .ipynb in Jupyter Lab with jupytext installed: the
two are paired, ``formats: ipynb,src//py:percent``). tests/test_notebooks.py checks that the
stored notebooks are what this writes, and executes them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import jupytext
import nbformat

HERE = Path(__file__).resolve().parent
SRC = HERE / "src"


def sources() -> dict[str, Path]:
    """Notebook name -> its source file, in order."""
    return {p.stem: p for p in sorted(SRC.glob("[0-9][0-9]_*.py"))}


def build(name: str) -> nbformat.NotebookNode:
    """The notebook ``name`` as it is stored: its source's cells, numbered ids, no outputs."""
    nb = jupytext.read(SRC / f"{name}.py", fmt="py:percent")
    nb.metadata = nbformat.from_dict({
        "kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"},
        "language_info": {"name": "python"},
        "jupytext": {"formats": "ipynb,src//py:percent"}})
    nb.nbformat, nb.nbformat_minor = 4, 5
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"{name[:2]}-{i:02d}"
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    return nb


def main(argv: list[str]) -> int:
    check = "--check" in argv
    stale = []
    for name in sources():
        path = HERE / f"{name}.ipynb"
        text = nbformat.writes(build(name)) + "\n"
        if check:
            if not path.exists() or path.read_text() != text:
                stale.append(path.name)
        else:
            path.write_text(text)
    if stale:
        print("out of date (run notebooks/build.py):", ", ".join(stale))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
