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


#: Counts the app's runs from the messages the server sends the page (a ForwardMsg per
#: WebSocket frame): ``new_session`` (field 4) starts a run, ``script_finished`` (field 6) ends
#: it unless its status is FINISHED_EARLY_FOR_RERUN (2: another run follows at once). Not from
#: the ``data-test-script-state`` attribute Streamlit puts on its root: a browser busy with
#: other sessions may take a quick run's messages in one task, React draws once, and the
#: attribute goes from "notRunning" (or "rerunRequested") back to "notRunning" without ever
#: being "running": the harness then waited 120 s for a run that had come and gone (the "lost"
#: sidebar clicks of issue #25; tests/test_load_harness.py). ``window.__wsBytes`` adds up the
#: bytes of the messages (what a run sends the page), ``window.__mediaBytes`` those of the
#: pictures it fetched over HTTP (Streamlit's ``/media/`` files),
#: ``window.__imgAt`` is when a picture last finished loading, ``window.__drawnAt`` when the
#: frontend last drew the end of a run (its state back to "notRunning").
#: :func:`browser` installs it in every page it opens.
RUNS_SCRIPT = """
(() => {
  window.__runs = 0; window.__running = false; window.__doneAt = 0; window.__startAt = [];
  window.__wsBytes = 0; window.__mediaBytes = 0; window.__imgAt = 0; window.__drawnAt = 0;
  // the bytes of the pictures (Streamlit's /media/ files) fetched over HTTP
  new PerformanceObserver((list) => {
    for (const e of list.getEntries())
      if (e.name.includes('/media/')) window.__mediaBytes += e.transferSize || 0;
  }).observe({type: 'resource'});
  performance.addEventListener('resourcetimingbufferfull',
                               () => performance.clearResourceTimings());
  // when a picture last finished loading (load events do not bubble: caught on the way down)
  document.addEventListener('load', (e) => {
    if (e.target && e.target.tagName === 'IMG') window.__imgAt = performance.now();
  }, true);
  // when the frontend last turned its own state to "notRunning": it has drawn a run's end
  new MutationObserver((records) => {
    for (const r of records)
      if (r.target.getAttribute('data-test-script-state') === 'notRunning')
        window.__drawnAt = performance.now();
  }).observe(document, {subtree: true, attributes: true,
                        attributeFilter: ['data-test-script-state']});
  const varint = (b, at) => {
    let x = 0, s = 1, c;
    do { c = b[at.i++]; x += (c & 0x7f) * s; s *= 128; } while ((c & 0x80) && at.i < b.length);
    return x;
  };
  const seen = (data) => {
    if (!(data instanceof ArrayBuffer)) return;
    window.__wsBytes += data.byteLength;
    const b = new Uint8Array(data), at = {i: 0};
    while (at.i < b.length) {            // the message's top-level fields
      const tag = varint(b, at), f = Math.floor(tag / 8), w = tag & 7;
      let v = null;
      if (w === 0) v = varint(b, at);
      else if (w === 2) { const len = varint(b, at); at.i += len; }
      else if (w === 1) at.i += 8;
      else if (w === 5) at.i += 4;
      else return;
      if (f === 4) {
        window.__runs += 1; window.__running = true;
        window.__startAt.push(performance.now());
      }
      else if (f === 6 && v !== 2) {
        window.__running = false; window.__doneAt = performance.now();
      }
    }
  };
  const Native = window.WebSocket;
  window.WebSocket = class extends Native {
    constructor(...args) {
      super(...args);
      this.addEventListener('message', (e) => seen(e.data));
    }
  };
})();
"""
#: The page is done: a run began after the action (``n`` runs before it) and ended, the
#: frontend had 150 ms to take the last messages (its own listener gets each message in the
#: same dispatch as the counter's, and decodes and draws after it), its own state is neither
#: "running" nor "rerunRequested" (a page link or a rerun asked for and not yet taken:
#: Streamlit's status widget shows both as running), no placeholder is left and every image
#: is loaded
IDLE = """(n) => {
  const app = document.querySelector('[data-testid="stApp"]');
  if (!app || window.__runs === undefined || window.__runs <= n || window.__running) return false;
  if (performance.now() - window.__doneAt < 150) return false;
  const state = app.getAttribute('data-test-script-state');
  if (state === 'running' || state === 'rerunRequested') return false;
  if (document.querySelector('[data-testid="stSkeleton"]')) return false;
  if (document.querySelector('[data-testid="stSpinner"]')) return false;
  return Array.from(document.images).every(i => i.complete);
}"""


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
    """A Playwright page in headless chromium (sync API), with :data:`RUNS_SCRIPT` installed
    (the app's runs counted from the server's messages, for :func:`time_slider_key`)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = b.new_page(viewport={"width": width, "height": height})
            page.add_init_script(RUNS_SCRIPT)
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


_PICTURE = """([before, n]) => {
    // a picture of the page (not the sidebar's) that changed, loaded; or the run is over
    const imgs = Array.from(document.images).filter(i => !i.closest('[data-testid="stSidebar"]'));
    if (imgs.some(i => !before.includes(i.src) && i.complete && i.naturalWidth > 0))
        return "picture";
    if (window.__runs > n && !window.__running && imgs.every(i => i.complete)) return "done";
    return false;
}"""

_SRCS = """() => Array.from(document.images)
    .filter(i => !i.closest('[data-testid="stSidebar"]')).map(i => i.src)"""


def time_slider_key(page, label: str, key: str = "ArrowRight",
                    timeout: float = 120_000) -> tuple[float | None, float]:
    """Seconds from a key press on the slider labelled ``label`` to (1) the first new picture
    of the page loaded (None when no picture changed) and (2) the page shown again: the run
    it started finished and every picture loaded (figures drawn by the browser included).

    The run is counted from the server's messages (:data:`RUNS_SCRIPT`, which :func:`browser`
    installs), not from Streamlit's ``data-test-script-state``, which a busy browser can skip
    for a quick run. Raises ``RuntimeError`` on a page opened without :data:`RUNS_SCRIPT`."""
    if page.evaluate("window.__runs === undefined"):
        raise RuntimeError("time_slider_key needs the page's run counter: open the page with "
                           "browser() (or add_init_script(RUNS_SCRIPT) before it loads)")
    thumb = page.locator('[data-testid="stSlider"]').filter(
        has_text=label).locator('input[type="range"], [role="slider"]').first
    thumb.focus()
    n = page.evaluate("window.__runs")
    before = page.evaluate(_SRCS)
    t0 = time.perf_counter()
    at = page.evaluate("performance.now()")
    page.keyboard.press(key)
    what = page.wait_for_function(_PICTURE, arg=[before, n], timeout=timeout, polling=20)
    first = time.perf_counter() - t0 if what.json_value() == "picture" else None
    page.wait_for_function(IDLE, arg=n, timeout=timeout, polling=20)
    # on the page's own clock, the last of: the run's end, its end drawn, its last picture
    # loaded (not when the poll saw it, nor IDLE's 150 ms of quiet after the run)
    done = page.evaluate("Math.max(window.__doneAt, window.__drawnAt, window.__imgAt)")
    return first, max(0.0, (done - at) / 1000)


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
