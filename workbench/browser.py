"""Drive the workbench in a real browser: start ``streamlit run`` on a free loopback port and
open pages in Debian's chromium through Playwright (sync API).

Used by ``tests/test_browser.py`` and to take the README screenshots::

    .venv/bin/python workbench/browser.py docs/screenshots input skin expression

Not imported by the app itself.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
APP = REPO / "workbench" / "app.py"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


#: Page errors thrown by Streamlit's own frontend while it swaps a picture during a rerun (the
#: element is gone before its image loads); the page goes on and the next run draws it. Seen
#: in about one run in two of the long browser walks, never from the app's own code.
BENIGN_PAGE_ERRORS = ("Cannot read properties of null (reading 'src')",)


def benign_page_error(exc) -> bool:
    """Whether a Playwright ``pageerror`` is one of :data:`BENIGN_PAGE_ERRORS`."""
    return any(m in str(exc) for m in BENIGN_PAGE_ERRORS)


def require_browser() -> None:
    """In a test: skip when /usr/bin/chromium or Playwright is absent, or fail instead when
    ``FACEGEN_REQUIRE_BROWSER=1`` (set by .ci/run)."""
    import pytest

    required = os.environ.get("FACEGEN_REQUIRE_BROWSER") == "1"
    if Path(CHROMIUM).exists():
        try:
            import playwright.sync_api  # noqa: F401
        except ImportError:
            if required:
                pytest.fail("FACEGEN_REQUIRE_BROWSER=1 but playwright is not installed")
            pytest.skip("playwright is not installed")
        return
    if required:
        pytest.fail(f"FACEGEN_REQUIRE_BROWSER=1 but {CHROMIUM} is missing; "
                    "install Debian's chromium (apt-get install chromium)")
    pytest.skip(f"{CHROMIUM} is absent (set FACEGEN_REQUIRE_BROWSER=1 to fail instead)")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serve(env: dict[str, str] | None = None, timeout: float = 60.0) -> Iterator[str]:
    """Run the workbench with ``streamlit run`` on a free port; yield its base URL."""
    port = free_port()
    # run from the repository root, as `make workbench` does, so that .streamlit/config.toml
    # (toolbar, upload limit, no usage statistics) is the configuration under test
    cmd = [sys.executable, "-m", "streamlit", "run", str(APP), "--server.port", str(port),
           "--server.address", "127.0.0.1", "--server.fileWatcherType", "none"]
    full_env = {**os.environ, **(env or {})}
    proc = subprocess.Popen(cmd, cwd=REPO, env=full_env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout
        while True:
            if proc.poll() is not None:
                out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
                raise RuntimeError(f"streamlit exited with {proc.returncode}:\n{out[-2000:]}")
            try:
                with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"streamlit did not answer on {url} within {timeout:.0f} s")
            time.sleep(0.3)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout:
            proc.stdout.close()


@contextlib.contextmanager
def browser(width: int = 1500, height: int = 1000):
    """A Playwright page in headless chromium (sync API)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = b.new_page(viewport={"width": width, "height": height})
            yield page
        finally:
            b.close()


def wait_idle(page, timeout: float = 90_000) -> None:
    """Wait until the app finished its run: no running indicator, no skeleton placeholders,
    and every image loaded."""
    page.wait_for_selector('[data-testid="stApp"]', timeout=timeout)
    page.wait_for_timeout(800)
    page.wait_for_function(
        """() => {
            const app = document.querySelector('[data-testid="stApp"]');
            if (!app || app.getAttribute('data-test-script-state') === 'running') return false;
            if (document.querySelector('[data-testid="stSkeleton"]')) return false;
            if (document.querySelector('[data-testid="stSpinner"]')) return false;
            return Array.from(document.images).every(i => i.complete);
        }""", timeout=timeout)
    page.wait_for_timeout(500)


def open_page(page, url: str, name: str) -> None:
    page.goto(f"{url}/{name}" if name != "input" else url)
    wait_idle(page)


TITLES = {"input": "Input", "skin": "Skin", "cleanup": "Noise filtering",
          "face": "Face region", "eyes": "Eyes and brows", "mouth": "Mouth and nose",
          "points": "Points", "triangles": "Triangles", "expression": "Expression",
          "export": "Export"}


def goto(page, name: str) -> None:
    """Switch page through the sidebar (the session, and so the chosen face, is kept)."""
    page.locator('[data-testid="stSidebarNav"] a', has_text=TITLES[name]).first.click()
    wait_idle(page)


def use_synthetic(page, name: str = "easy/easy_0003") -> None:
    """On the Input page: choose a bundled synthetic face and deform it with its true points."""
    goto(page, "input")
    column = page.locator('[data-testid="stColumn"]').filter(
        has=page.get_by_text(name.replace("/", "/\u200b"), exact=True)).last
    column.get_by_role("button", name="Use").click()
    wait_idle(page)
    page.get_by_text("Deform with this synthetic face's true points").click()
    wait_idle(page)


CLICK_FRAME = 'iframe[title="streamlit_image_coordinates.streamlit_image_coordinates"]'


def click_image(page, index: int = 0):
    """The picture of the points a click places a point on (``ui.point_picker``)."""
    img = page.frame_locator(CLICK_FRAME).nth(index).locator("img")
    img.wait_for(timeout=60_000)
    return img


def set_slider(page, label: str, key: str = "End") -> None:
    thumb = page.locator('[data-testid="stSlider"]').filter(
        has_text=label).locator('input[type="range"]').first
    thumb.focus()
    page.keyboard.press(key)
    wait_idle(page)


_WATCH = """() => {
    // count the reruns from now on: the app's script state turns "running" for each
    window.__facegenRuns = 0;
    const app = document.querySelector('[data-testid="stApp"]');
    if (window.__facegenObserver) window.__facegenObserver.disconnect();
    window.__facegenObserver = new MutationObserver(() => {
        if (app.getAttribute('data-test-script-state') === 'running') window.__facegenRuns++;
    });
    window.__facegenObserver.observe(app, {attributes: true,
                                           attributeFilter: ['data-test-script-state']});
}"""

_PICTURE = """(before) => {
    // a picture of the page (not the sidebar's) that changed, loaded; or the rerun is over
    const imgs = Array.from(document.images).filter(i => !i.closest('[data-testid="stSidebar"]'));
    if (imgs.some(i => !before.includes(i.src) && i.complete && i.naturalWidth > 0))
        return "picture";
    const app = document.querySelector('[data-testid="stApp"]');
    if (window.__facegenRuns && app.getAttribute('data-test-script-state') !== 'running'
        && imgs.every(i => i.complete)) return "done";
    return false;
}"""

_SRCS = """() => Array.from(document.images)
    .filter(i => !i.closest('[data-testid="stSidebar"]')).map(i => i.src)"""

_SHOWN = """() => {
    const app = document.querySelector('[data-testid="stApp"]');
    if (!window.__facegenRuns || app.getAttribute('data-test-script-state') === 'running')
        return false;
    if (document.querySelector('[data-testid="stSkeleton"]')) return false;
    return Array.from(document.images).every(i => i.complete);
}"""


def time_slider_key(page, label: str, key: str = "ArrowRight",
                    timeout: float = 120_000) -> tuple[float | None, float]:
    """Seconds from a key press on the slider labelled ``label`` to (1) the first new picture
    of the page loaded (None when no picture changed) and (2) the page shown again: the rerun
    it started finished and every picture loaded (figures drawn by the browser included)."""
    thumb = page.locator('[data-testid="stSlider"]').filter(
        has_text=label).locator('input[type="range"], [role="slider"]').first
    thumb.focus()
    page.evaluate(_WATCH)
    before = page.evaluate(_SRCS)
    t0 = time.perf_counter()
    page.keyboard.press(key)
    what = page.wait_for_function(_PICTURE, arg=before, timeout=timeout, polling="raf")
    first = time.perf_counter() - t0 if what.json_value() == "picture" else None
    page.wait_for_function(_SHOWN, timeout=timeout, polling="raf")
    return first, time.perf_counter() - t0


def main(argv: list[str]) -> int:
    """``browser.py OUT_DIR [PAGE ...]``: screenshots of the pages on the default face with its
    detected points (the expression at intensity 1); ``SHOT_SYNTHETIC=1`` deforms a synthetic
    face with its true points instead; ``SHOT_IMAGE=photo.jpg`` opens that photo instead of
    the astronaut, ``SHOT_PREFIX`` goes before each file name and ``SHOT_SCROLL_TO=TEXT``
    scrolls to that text first."""
    out = Path(argv[0]) if argv else REPO / "docs" / "screenshots"
    names = argv[1:] or ["input", "skin", "expression"]
    out.mkdir(parents=True, exist_ok=True)
    height = int(os.environ.get("SHOT_HEIGHT", "1800"))
    prefix = os.environ.get("SHOT_PREFIX", "")
    env = {"FACEGEN_IMAGE": os.environ["SHOT_IMAGE"]} if os.environ.get("SHOT_IMAGE") else None
    with serve(env) as url, browser(1440, height) as page:
        open_page(page, url, "input")
        synthetic = os.environ.get("SHOT_SYNTHETIC") != "1"  # True: no switch needed
        for name in names:
            if name in ("triangles", "expression", "export") and not synthetic:
                use_synthetic(page)
                synthetic = True
            goto(page, name)
            if name == "expression":  # the first warp sets itself up: show the second
                set_slider(page, "Intensity", "ArrowLeft")
                set_slider(page, "Intensity", "End")
            if os.environ.get("SHOT_SCROLL_TO"):  # e.g. a heading further down the page
                page.get_by_text(os.environ["SHOT_SCROLL_TO"], exact=True).first \
                    .scroll_into_view_if_needed()
                page.wait_for_timeout(500)
            path = out / f"{prefix}{name}.png"
            page.screenshot(path=str(path))
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
