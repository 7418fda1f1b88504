"""The teaching notebooks: stored without outputs, in step with their sources notebooks/src/*.py
(built by notebooks/build.py), each with
its equation, a parameter to change and exercises, and each one executing from top to bottom
(nbclient, the python3 kernel of this environment, working directory notebooks/)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

NB_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NAMES = ["00_overview", "01_skin_colour", "02_noise_filtering", "03_face_region",
         "04_eyes_and_brows", "05_mouth_and_nose", "06_triangles_and_warp", "07_expressions",
         "08_where_it_fails", "09_tuning"]
CELL_TIMEOUT = 120  # seconds per cell


def _read(name: str):
    return nbformat.read(NB_DIR / f"{name}.ipynb", as_version=4)


def _build_module():
    spec = importlib.util.spec_from_file_location("_nb_build", NB_DIR / "build.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("_nb_build", mod)
    spec.loader.exec_module(mod)
    return mod


def test_every_notebook_is_there():
    assert sorted(p.stem for p in NB_DIR.glob("*.ipynb")) == NAMES
    assert sorted(_build_module().sources()) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_stored_without_outputs(name):
    nb = _read(name)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "a notebook without code"
    for cell in code:
        assert cell.outputs == [], f"{name}: a cell was committed with its outputs"
        assert cell.execution_count is None, f"{name}: a cell was committed with a count"
    assert nb.metadata["kernelspec"]["name"] == "python3"


@pytest.mark.parametrize("name", NAMES)
def test_matches_its_source(name):
    """The committed .ipynb is exactly what notebooks/build.py writes from notebooks/src/
    (edit the source, then build)."""
    pytest.importorskip("jupytext")
    mod = _build_module()
    assert nbformat.writes(mod.build(name)) + "\n" == (NB_DIR / f"{name}.ipynb").read_text(), \
        "out of date: run .venv/bin/python notebooks/build.py"


@pytest.mark.parametrize("name", NAMES)
def test_pictures_come_from_facegen_draw(name):
    """No drawing helper pasted into a notebook: the pictures are facegen.draw's."""
    src = (NB_DIR / "src" / f"{name}.py").read_text()
    assert "from facegen import draw" in src
    assert "ImageDraw" not in src and "def draw_" not in src and "def overlay" not in src


@pytest.mark.parametrize("name", NAMES)
def test_teaching_structure(name):
    """An equation (except the overview), a marked parameter cell, exercises, and facegen
    called rather than re-implemented (no formula-bearing imports of cv2/skimage)."""
    nb = _read(name)
    md = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    src = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    if name != "00_overview":
        assert "$$" in md, "no display equation"
    assert "▶ Try it" in md
    assert "## Exercises" in nb.cells[-1].source
    assert "import facegen" in src
    assert "import cv2" not in src and "skimage" not in src
    try_cells = [i for i, c in enumerate(nb.cells)
                 if c.cell_type == "markdown" and c.source.startswith("#")
                 and "▶ Try it" in c.source.splitlines()[0]]
    assert try_cells, "no '## ▶ Try it' heading"
    for i in try_cells:
        nxt = nb.cells[i + 1]
        first = nxt.source.splitlines()[0]
        assert nxt.cell_type == "code" and first.split("=")[0].strip().isupper(), \
            f"the cell after a 'Try it' must start with an UPPER_CASE parameter, got {first!r}"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_notebook_executes(name, tmp_path, monkeypatch):
    pytest.importorskip("ipykernel")
    nbclient = pytest.importorskip("nbclient")
    if not (Path(__file__).resolve().parent.parent / "data_synthetic" / "easy").is_dir():
        pytest.skip("data_synthetic/ is absent")
    monkeypatch.setenv("FACEGEN_NB_FIGS", str(tmp_path))
    nb = _read(name)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(NB_DIR)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    # every notebook shows pictures (PIL sheets through IPython.display)
    assert any("image/png" in o.get("data", {}) for o in outputs), "no picture shown"
    assert list(tmp_path.glob("*.png")), "no picture saved with FACEGEN_NB_FIGS"
