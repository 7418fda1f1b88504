"""The path a newcomer takes through the workbench, in a real browser (``streamlit run`` driven
by Playwright in Debian's chromium), with the points of issue 26 asserted on the way:

upload a two-person photo (two astronauts side by side) and leave the Input page while it is
applied; the face chooser comes first and lists only the plausible faces (the rest behind
"Show every candidate"); pick the second face; every page opens without an exception; the
Mouth and nose page says which of its points a later step replaced, by which step and how far;
the Expression page opens on "happy" at intensity 1 with a summary line that agrees with the
picture, and a change of preset changes it; the exported image is the new expression; a new
photo keeps the tuned thresholds or resets them, and says which; and at 1280 and 1920 px no
widget label, button or checkbox is clipped and no label breaks inside a word.

Screenshots of every page go to test-artifacts/newcomer/ for a person to look at. Skips when
/usr/bin/chromium or Playwright is absent, unless FACEGEN_REQUIRE_BROWSER=1 (CI), in which case
it fails.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "workbench"))

pytestmark = [pytest.mark.slow, pytest.mark.browser]

PAGES = ["skin", "cleanup", "face", "eyes", "mouth", "points", "triangles", "expression",
         "export"]

#: Widget labels, buttons and checkboxes whose text is cut off (wider than their box) or whose
#: words break across lines ("mouth_r_corne / r dx"), and equations wider than their box.
_CLIPPED = """() => {
    const out = [];
    const sel = ['[data-testid="stWidgetLabel"] p', '[data-testid="stButton"] button p',
                 '[data-testid="stDownloadButton"] button p', '[data-testid="stCheckbox"] label',
                 '[data-testid="stRadio"] label p', '[data-testid="stMetricLabel"] p',
                 '[data-testid="stExpander"] summary p'];
    for (const el of document.querySelectorAll(sel.join(','))) {
        if (el.closest('[data-testid="stSidebar"]')) continue;
        const r = el.getBoundingClientRect();
        if (!r.width || !r.height) continue;                 // not shown (a closed expander)
        const text = el.innerText.trim();
        if (!text) continue;
        if (el.scrollWidth > el.clientWidth + 1) { out.push('cut: ' + text); continue; }
        // a word drawn on two lines: its range has rectangles on two rows
        const walker = document.createTreeWalker(el, NodeFilter.SHOW_TEXT);
        let node;
        while ((node = walker.nextNode())) {
            const re = /\\S+/g;
            let m;
            while ((m = re.exec(node.textContent))) {
                const range = document.createRange();
                range.setStart(node, m.index);
                range.setEnd(node, m.index + m[0].length);
                const tops = new Set(Array.from(range.getClientRects())
                    .filter(q => q.width > 0).map(q => Math.round(q.top)));
                if (tops.size > 1) out.push('broken word: ' + m[0] + ' in ' + text);
            }
        }
    }
    // an equation wider than its box (KaTeX cuts it at the box's edge)
    for (const el of document.querySelectorAll('.katex-display')) {
        if (!el.clientWidth) continue;                       // not shown (a closed expander)
        if (el.scrollWidth > el.clientWidth + 4) {
            const tex = el.querySelector('annotation');
            out.push('cut equation: ' + (tex ? tex.textContent.slice(0, 60) : ''));
        }
    }
    return out;
}"""


def _pair_png(path: Path) -> Path:
    """Two faces: the astronaut beside her mirror image (1024 x 512)."""
    from PIL import Image

    import facegen

    a = facegen.default_face()
    Image.fromarray(np.concatenate([a, a[:, ::-1]], axis=1)).save(path)
    return path


def _sidebar_text(page) -> str:
    return page.locator('[data-testid="stSidebar"]').inner_text()


def _main_text(page) -> str:
    return page.locator('[data-testid="stMain"]').inner_text()


def _no_exception(page, where: str) -> None:
    exc = page.locator('[data-testid="stException"]')
    assert exc.count() == 0, (where, exc.first.inner_text() if exc.count() else "")


def _clipped(page) -> list[str]:
    return page.evaluate(_CLIPPED)


def _after_src(page) -> str:
    img = page.locator('[data-testid="stImage"]').filter(has_text="After:").locator("img")
    img.first.wait_for(timeout=60_000)
    return img.first.get_attribute("src")


def _upload(page, wb, path: Path) -> None:
    page.locator('[data-testid="stFileUploader"]').filter(has_text="Upload a photo") \
        .locator('input[type="file"]').set_input_files(str(path))


def test_a_newcomer_walks_the_workbench_with_a_two_face_photo(artifacts, tmp_path):
    import browser as wb

    wb.require_browser()

    out = artifacts / "newcomer"
    out.mkdir(exist_ok=True)
    pair = _pair_png(tmp_path / "pair.png")
    with wb.serve() as url, wb.browser(1280, 1000) as page:
        errors: list[str] = []
        where = ["start"]
        page.on("pageerror", lambda exc: None if wb.benign_page_error(exc)
                else errors.append(f"{where[0]}: {exc}"))
        wb.open_page(page, url, "input")

        # upload, and leave the page at once: the upload is applied on the page we go to
        _upload(page, wb, pair)
        # the file is on the server (its chip is shown): leave while it is being applied
        page.locator('[data-testid="stFileUploader"]').get_by_text("pair.png").first \
            .wait_for(timeout=60_000)
        page.locator('[data-testid="stSidebarNav"] a', has_text="Skin").first.click()
        wb.wait_idle(page)
        side = _sidebar_text(page)
        assert "pair" in side and "1024 x 512" in side, side     # applied, not dropped

        # the chooser comes first, with the plausible faces only
        wb.goto(page, "input")
        page.screenshot(path=str(out / "1280_input.png"))
        chooser = page.get_by_role("heading", name="The photo, and the faces in it")
        gallery = page.get_by_role("heading", name="Bundled faces")
        assert chooser.bounding_box()["y"] < gallery.bounding_box()["y"]
        main = _main_text(page)
        assert "2 plausible faces" in main
        assert "Using your upload pair (1024 x 512 px)" in main
        assert "scoring at least 1" in main
        analyse = page.get_by_role("button", name="Analyse", exact=True)
        analysed = page.get_by_role("button", name="Analysed", exact=True)
        assert analyse.count() + analysed.count() == 2
        page.get_by_text("Show every candidate (").click()
        wb.wait_idle(page)
        n_all = page.get_by_role("button", name="Analyse", exact=True).count() + \
            page.get_by_role("button", name="Analysed", exact=True).count()
        assert n_all > 2
        page.get_by_text("Show every candidate (").click()
        wb.wait_idle(page)

        # pick the second face
        page.get_by_role("button", name="Analyse", exact=True).first.click()
        wb.wait_idle(page)
        assert "face 2" in _sidebar_text(page)

        # every page, at 1280 px
        problems: dict[str, list[str]] = {}
        for name in PAGES:
            where[0] = name
            wb.goto(page, name)
            _no_exception(page, name)
            assert page.get_by_role("heading", name=wb.TITLES[name]).count() >= 1 or \
                name == "points"
            if name == "mouth":
                later = page.get_by_role("heading", name="What the later steps did with")
                assert later.count() == 1
                text = _main_text(page)
                # the face-shape fit replaces some of the mouth and nose points on this face
                assert "consistency / face shape" in text
                assert "% of the eye distance" in text
                page.get_by_text("Show what this stage found beside").click()
                wb.wait_idle(page)
                assert page.get_by_text("As the mouth and nose stage found them").count() == 1
            if name == "expression":
                slider = page.locator('[data-testid="stSlider"]').filter(
                    has_text="Intensity").locator('input[type="range"]').first
                assert float(slider.input_value()) == 1.0
                text = _main_text(page)
                assert "Applied: happy at intensity 1.00" in text
                assert "identical to the original" not in text
                assert "outline of the changed region" in text
            page.screenshot(path=str(out / f"1280_{name}.png"))
            problems[name] = _clipped(page)
        assert not any(problems.values()), problems

        where[0] = "change the expression"
        # change the expression: the picture follows, the summary says so
        wb.goto(page, "expression")
        before = _after_src(page)
        box = page.locator('[data-testid="stSelectbox"]').filter(has_text="Expression preset")
        box.click()
        page.keyboard.type("sad")
        page.keyboard.press("Enter")
        wb.wait_idle(page)
        assert _after_src(page) != before
        assert "Applied: sad at intensity 1.00" in _main_text(page)
        page.screenshot(path=str(out / "1280_expression_sad.png"))

        where[0] = "export"
        # the export is the new expression, not the photo
        wb.goto(page, "export")
        with page.expect_download() as dl:
            page.get_by_role("button", name="Result image (PNG)").click()
        assert dl.value.suggested_filename.endswith("_sad.png")
        from PIL import Image

        got = np.asarray(Image.open(io.BytesIO(Path(dl.value.path()).read_bytes()))
                         .convert("RGB"))
        photo = np.asarray(Image.open(pair).convert("RGB"))
        assert got.shape == photo.shape
        assert np.count_nonzero(np.any(got != photo, axis=2)) > 500

        where[0] = "new photo"
        # a tuned threshold, then a new photo: kept, and said so
        wb.goto(page, "skin")
        wb.set_slider(page, "R - G at least (Eq. 4)", "ArrowRight")
        wb.goto(page, "input")
        column = page.locator('[data-testid="stColumn"]').filter(
            has=page.get_by_text("astronaut", exact=True)).last
        column.get_by_role("button", name="Use").click()
        wb.wait_idle(page)
        main = _main_text(page)
        assert "Now analysing astronaut." in main and "kept for it" in main, main[:600]
        assert page.get_by_role("button", name="Reset them to the Robust mode's values") \
            .count() == 1
        # ... and the expression chosen stays
        wb.goto(page, "expression")
        assert "Applied: sad at intensity 1.00" in _main_text(page)
        # reset on the next photo: said so too
        wb.goto(page, "input")
        page.get_by_text("Reset them to the mode's values").click()
        wb.wait_idle(page)
        _upload(page, wb, pair)
        wb.wait_idle(page)
        page.wait_for_function(
            "() => document.querySelector('[data-testid=\"stMain\"]').innerText"
            ".includes('went back to the Robust mode')", timeout=60_000)
        wb.wait_idle(page)

        where[0] = "1920"
        # the same pages at 1920 px: nothing clipped either
        page.set_viewport_size({"width": 1920, "height": 1100})
        wide: dict[str, list[str]] = {}
        for name in ("input", "eyes", "mouth", "points", "expression", "export"):
            wb.goto(page, name)
            _no_exception(page, name)
            page.screenshot(path=str(out / f"1920_{name}.png"))
            wide[name] = _clipped(page)
        assert not any(wide.values()), wide
        assert not errors, errors
