"""The Expression page's Transfer section (workbench/transfer_ui.py) under AppTest."""

from __future__ import annotations

import pytest

pytest.importorskip("streamlit")
from helpers import open_page
from streamlit.testing.v1 import AppTest


def open_expression() -> AppTest:
    return open_page("expression")


def drawn(at: AppTest) -> list[str]:
    return [m.value for m in at.metric if m.label == "Pixels drawn"]


@pytest.mark.slow
def test_transfer_section_is_off_until_its_toggle_and_then_draws():
    at = open_expression()
    assert at.toggle(key="tr_on").value is False
    assert drawn(at) == []
    at.toggle(key="tr_on").set_value(True).run()
    assert not at.exception, [e.value for e in at.exception]
    assert at.selectbox(key="tr_place").value == "forehead"
    n = drawn(at)
    assert n and int(n[0].replace(",", "")) > 50
    # the paper's other example: the eye on the mouth
    at.selectbox(key="tr_place").set_value("mouth").run()
    assert not at.exception
    assert drawn(at) and drawn(at) != n
    # a target over the organ itself: a message naming organ and target, no traceback
    at.selectbox(key="tr_organ").set_value("mouth").run()
    assert not at.exception
    assert any("mouth to 'mouth' overlaps mouth itself" in w.value for w in at.warning)
    assert drawn(at) == []
    # a point: the default target above the organ, then moved by the session (as a click)
    at.selectbox(key="tr_organ").set_value("eye_r").run()
    at.selectbox(key="tr_place").set_value("click").run()
    assert not at.exception
    x, y = at.session_state["tr_xy"]
    at.session_state["tr_xy"] = (x + 40.0, y)
    at.run()
    assert not at.exception
    assert drawn(at)
