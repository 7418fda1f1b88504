"""One real-browser test: the workbench under ``streamlit run``, driven by Playwright in
Debian's chromium. It picks a synthetic face with its true points, opens the Expression page,
moves the intensity slider and checks that the picture shown changed (the newcomer's whole
path is tests/test_browser_newcomer.py).

Skips when /usr/bin/chromium is absent, unless FACEGEN_REQUIRE_BROWSER=1 (set by .ci/run),
in which case it fails.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from helpers import require_browser

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "workbench"))

pytestmark = [pytest.mark.slow, pytest.mark.browser]

SYNTHETIC = "easy/easy_0003"


def _after_src(page) -> str:
    img = page.locator('[data-testid="stImage"]').filter(has_text="After:").locator("img")
    img.first.wait_for(timeout=60_000)
    return img.first.get_attribute("src")


def test_expression_slider_changes_the_image_in_a_real_browser(artifacts):
    require_browser()
    if not (REPO / "data_synthetic" / f"{SYNTHETIC}.png").exists():
        pytest.skip(f"data_synthetic/{SYNTHETIC}.png is not in this checkout")
    import browser as wb

    out = artifacts / "browser"
    out.mkdir(exist_ok=True)
    with wb.serve() as url, wb.browser(1440, 1400) as page:
        errors: list[str] = []
        page.on("pageerror", lambda exc: None if wb.benign_page_error(exc)
                else errors.append(str(exc)))
        wb.open_page(page, url, "input")
        page.screenshot(path=str(out / "1_input.png"))

        # a synthetic face, deformed with its true points
        column = page.locator('[data-testid="stColumn"]').filter(
            has=page.get_by_text(SYNTHETIC.replace("/", "/\u200b"), exact=True)).last
        column.get_by_role("button", name="Use").click()
        wb.wait_idle(page)
        page.get_by_text("Deform with this synthetic face's true points").click()
        wb.wait_idle(page)

        page.locator('[data-testid="stSidebarNav"] a', has_text="Expression").click()
        wb.wait_idle(page)
        assert page.get_by_role("heading", name="Expression").count() >= 1
        assert page.locator('[data-testid="stException"]').count() == 0
        before = _after_src(page)
        page.screenshot(path=str(out / "2_expression_before.png"))

        slider = page.locator('[data-testid="stSlider"]').filter(
            has_text="Intensity").locator('input[type="range"]').first
        assert float(slider.input_value()) == 1.0   # the page opens on the preset at 1
        slider.focus()
        page.keyboard.press("Home")
        page.wait_for_function(
            """(before) => {
                const imgs = Array.from(document.querySelectorAll('[data-testid="stImage"]'))
                    .filter(e => e.innerText.includes('After:'));
                return imgs.length && imgs[0].querySelector('img').src !== before;
            }""", arg=before, timeout=60_000)
        wb.wait_idle(page)
        after = _after_src(page)
        page.screenshot(path=str(out / "3_expression_after.png"))
        assert float(slider.input_value()) == 0.0
        assert after != before
        assert page.locator('[data-testid="stException"]').count() == 0
        assert not errors, errors


def _pick_point(page, wb, name: str) -> None:
    box = page.locator('[data-testid="stSelectbox"]').filter(has_text="Point to place")
    box.click()
    page.keyboard.type(name)
    page.keyboard.press("Enter")
    wb.wait_idle(page)


def _points_json(page, wb) -> dict:
    import json

    wb.goto(page, "export")
    with page.expect_download() as dl:
        page.get_by_role("button", name="Points (JSON)").click()
    data = json.loads(Path(dl.value.path()).read_text())
    return data


def test_a_click_places_a_point_and_the_points_json_says_manual(artifacts):
    """On the Points page: choose a point, click its new place on the photo; zoom in 8x and
    click the centre of the picture (the point must stay within a pixel: the click is read at
    full-image precision); the exported points JSON has it there with source "manual"."""
    require_browser()
    import browser as wb

    out = artifacts / "browser"
    out.mkdir(exist_ok=True)
    with wb.serve() as url, wb.browser(1440, 1400) as page:
        errors: list[str] = []
        page.on("pageerror", lambda exc: None if wb.benign_page_error(exc)
                else errors.append(str(exc)))
        wb.open_page(page, url, "input")
        assert page.get_by_text("Deploy", exact=True).count() == 0   # config: toolbar minimal
        detected = _points_json(page, wb)
        x0, y0 = detected["points"]["mouth_r_corner"]
        assert detected["meta"]["mouth_r_corner"]["source"] != "manual"

        wb.goto(page, "points")
        _pick_point(page, wb, "mouth_r_corner")
        img = wb.click_image(page)
        box = img.bounding_box()
        img.click(position={"x": box["width"] * 0.3, "y": box["height"] * 0.8})
        wb.wait_idle(page)
        page.screenshot(path=str(out / "4_points_clicked.png"))
        moved = _points_json(page, wb)
        x1, y1 = moved["points"]["mouth_r_corner"]
        assert moved["meta"]["mouth_r_corner"]["source"] == "manual"
        assert (x1, y1) != (x0, y0)
        assert moved["meta"]["mouth_l_corner"]["source"] != "manual"

        wb.goto(page, "points")
        page.locator('[data-testid="stButtonGroup"]').get_by_text("8x", exact=True).click()
        wb.wait_idle(page)
        img = wb.click_image(page)
        box = img.bounding_box()
        img.click(position={"x": box["width"] / 2, "y": box["height"] / 2})
        wb.wait_idle(page)
        page.screenshot(path=str(out / "5_points_zoomed.png"))
        fine = _points_json(page, wb)
        x2, y2 = fine["points"]["mouth_r_corner"]
        # the 8x view is centred on the point (to the pixel): its centre is within a pixel
        assert abs(x2 - x1) < 1.0 and abs(y2 - y1) < 1.0
        assert (x2, y2) != (x1, y1)
        assert fine["meta"]["mouth_r_corner"]["source"] == "manual"
        assert page.locator('[data-testid="stException"]').count() == 0
        assert not errors, errors


@pytest.mark.load
@pytest.mark.short_load
def test_three_sessions_at_once_see_no_error_and_no_cross_talk(tmp_path):
    """The short version of benchmarks/bench_load.py, run by ``make test`` (and so CI): three
    real browsers at once on one ``facegen workbench`` server, each with its own 640x480
    photo (upload, modes, a threshold slider, the expression, a point placed by a click, the
    exports), against the same actions done by each alone: no error in any page, every
    export bit-identical, the server's memory within the 4 GB target. The alone runs are the
    workbench's pages in AppTest, with the slider values and the click each browser sent
    (``--reference apptest``: each photo's own exports, so swapped or mixed results differ;
    the full run does them in a browser on a fresh server, for the alone times, and
    ``--reference both`` says that the two agree). No waits for the memory after the
    sessions (``--after 0 --settle 0``): the full run measures it."""
    require_browser()
    sys.path.insert(0, str(REPO / "benchmarks"))
    import bench_load

    out = tmp_path / "load.json"
    code = bench_load.main(["--sessions", "3", "--seconds", "0", "--sizes", "small",
                            "--soak", "0", "--settle", "0", "--after", "0",
                            "--reference", "apptest", "--json", str(out)])
    import json

    figures = json.loads(out.read_text())
    assert figures["errors"] == 0, figures
    assert figures["identical"] == 3, figures
    assert figures["peak_gb"] < 4.0, figures
    assert code == 0
