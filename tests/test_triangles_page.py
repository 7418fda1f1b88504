"""The workbench's Triangles page under Streamlit's AppTest: one table row per organ, the
"paper's triangles only" toggle, and one pixel of the warp step by step."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("streamlit")
from helpers import open_page
from streamlit.testing.v1 import AppTest


def open_triangles(**session) -> AppTest:
    """The Triangles page on a synthetic face with its true points."""
    return open_page("triangles", **session)


def images(at: AppTest) -> list[str]:
    side = {u for kind in ("imgs", "image") for im in at.sidebar.get(kind) for u in im.value}
    return [u for kind in ("imgs", "image") for im in at.get(kind) for u in im.value
            if u not in side]


def test_one_row_per_organ_and_the_papers_toggle():
    at = open_triangles(intensity=0.0)   # the session opens at 1; here nothing moves
    table = at.dataframe[0].value
    assert list(table["organ"]) == ["brows", "eyes and eyelids", "mouth", "above the brows",
                                    "nose", "cheeks", "anchor ring"]
    assert list(table["figure"][:3]) == ["Figure 6", "Figure 9", "Figure 4b"]
    assert table["moved"].sum() == 0                    # intensity 0: nothing moves
    assert any("No triangle moves" in i.value for i in at.info)
    before = images(at)
    at.toggle(key="tri_paper").set_value(True).run()
    assert not at.exception
    paper = at.dataframe[0].value
    assert list(paper["organ"]) == ["brows", "eyes and eyelids", "mouth"]
    assert paper["paper"].all()
    assert images(at) != before


def test_a_pixel_step_by_step_equals_the_output():
    at = open_triangles(expression="happy", intensity=1.0)
    table = at.dataframe[0].value.set_index("organ")
    assert table.loc["mouth", "moved"] > 0
    assert any("exactly" in s.value for s in at.success), [m.value for m in at.markdown][-3:]
    metrics = {m.label: m.value for m in at.metric}
    assert metrics["Rounded"] == metrics["generate wrote"]
    taps = next(d.value for d in at.dataframe if "weight" in d.value.columns)
    assert len(taps) == 16 and abs(taps["weight"].sum() - 1) < 1e-4
    # another pixel: type it; the explanation follows
    x = int(at.number_input(key="px_x").value)
    steps = [m.value for m in at.markdown if "is in triangle" in m.value]
    assert steps, "no step-by-step explanation of the chosen pixel"
    at.number_input(key="px_x").set_value(x + 3).run()
    assert not at.exception
    assert int(at.number_input(key="px_x").value) == x + 3
    new_steps = [m.value for m in at.markdown if "is in triangle" in m.value]
    if new_steps:
        assert new_steps != steps
        m2 = {m.label: m.value for m in at.metric}
        assert m2["Rounded"] == m2["generate wrote"]
    else:                                    # (x + 3, y) left the moved triangles
        assert any("no moved triangle" in w.value for w in at.warning)
    # a pixel outside every moved triangle is a message, not a traceback
    at.number_input(key="px_x").set_value(1).run()
    at.number_input(key="px_y").set_value(1).run()
    assert not at.exception
    assert any("no moved triangle" in w.value for w in at.warning)
    np.testing.assert_equal(int(at.number_input(key="px_y").value), 1)
    assert not [m.value for m in at.markdown if "is in triangle" in m.value]


def test_the_smooth_mode_is_explained_on_the_page():
    import dataclasses

    import facegen

    if "mode" not in {f.name for f in dataclasses.fields(facegen.Params().warp)}:
        pytest.skip("WarpParams has no mode in this build")
    at = open_triangles(expression="happy", intensity=0.6)
    at.session_state["params"] = at.session_state["params"].replace(warp={"mode": "smooth"})
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    steps = [m.value for m in at.markdown if "is in triangle" in m.value]
    assert steps and "**smooth** mode" in steps[0]
    m = {x.label: x.value for x in at.metric}
    assert m["Rounded"] == m["generate wrote"]
