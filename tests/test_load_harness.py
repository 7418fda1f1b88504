"""The load benchmark's own harness (benchmarks/bench_load.py): how it knows that the app's run
an action started is over.

Issue #25's short run lost one sidebar click in three sessions ("ran no app within 120 s").
The click had run the app, in 0.2 s, and the page showed it; but the harness counted runs by
the ``data-test-script-state`` attribute of Streamlit's root, and the browser, busy with the
other sessions, took the run's messages (new_session ... script_finished) in one task: React
drew once, the attribute went from "rerunRequested" back to "notRunning" without ever being
"running", and the harness waited 120 s for a run that had come and gone. Here one browser
gets the messages of a quick run (a sidebar link to a page that has run before) late and at
once: the attribute misses the run, the harness (which counts the server's messages) must not.

Real browser, under the ``load`` and ``short_load`` markers (``make test`` and so CI, and
``make test-load``).
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import pytest
from helpers import require_browser

REPO = Path(__file__).resolve().parent.parent

pytestmark = [pytest.mark.slow, pytest.mark.browser, pytest.mark.load, pytest.mark.short_load]

#: What a busy browser does to a quick run (see the module's docstring): the page's own
#: WebSocket listener (Streamlit's) gets the run's messages late and all in one task, as when an
#: earlier message holds its queue (a cached message fetched over HTTP, a long decode) or the
#: main thread was taken. ``window.__hold(ms)``: the messages of the next ``ms`` milliseconds are
#: kept, then handed over in one loop. Installed after the harness's counter, which sees each
#: message when it arrives (the counter's listener is registered first, in its constructor).
HOLD = """
(() => {
  const Base = window.WebSocket;
  let holding = false;
  const held = [];
  window.__hold = (ms) => {
    holding = true;
    setTimeout(() => {
      holding = false;
      for (const [fn, self, e] of held.splice(0)) fn.call(self, e);
    }, ms);
  };
  window.WebSocket = class extends Base {
    constructor(...args) {
      super(...args);
      const add = this.addEventListener.bind(this);
      this.addEventListener = (type, fn, opts) => type !== 'message' ? add(type, fn, opts)
        : add(type, (e) => { if (holding) held.push([fn, this, e]); else fn.call(this, e); },
              opts);
    }
  };
})();
"""
#: Two pages the sidebar goes between (their runs are quick once each has run)
PAGES = ("skin", "input")
#: The attribute's own count (what the harness counted before): turns to "running"
ATTRIBUTE_RUNS = """() => {
  window.__attrRuns = 0;
  const app = document.querySelector('[data-testid="stApp"]');
  new MutationObserver(() => {
    if (app.getAttribute('data-test-script-state') === 'running') window.__attrRuns += 1;
  }).observe(app, {attributes: true, attributeFilter: ['data-test-script-state']});
}"""


def _bench_load():
    if str(REPO / "benchmarks") not in sys.path:
        sys.path.insert(0, str(REPO / "benchmarks"))
    import bench_load

    return bench_load


async def _walk(bl, tmp_path: Path, clicks: int) -> tuple[object, list[int], list[int]]:
    from playwright.async_api import async_playwright

    seen, by_attribute = [], []
    with bl.server(log=tmp_path / "server.log") as (url, _pid):
        async with async_playwright() as pw:
            b = await pw.chromium.launch(executable_path=bl.CHROMIUM, args=bl.CHROMIUM_ARGS)
            res = bl.Result(plan=None)
            try:
                async with bl.Session(b, url, None, res) as s:
                    s.run_timeout = 30.0
                    await s.ctx.add_init_script(HOLD)
                    await s.open()
                    for name in PAGES:      # each page's run once: the next ones are quick
                        await s.goto(name)
                    await s.page.evaluate(ATTRIBUTE_RUNS)
                    for i in range(clicks):
                        link = s.page.locator('[data-testid="stSidebarNav"] a',
                                              has_text=bl.TITLES[PAGES[i % 2]]).first
                        n, a = await s.runs(), await s.page.evaluate("window.__attrRuns")

                        async def click_late(link=link):
                            await s.page.evaluate("window.__hold(3000)")
                            await link.click()
                        await s.act(click_late)
                        seen.append(await s.runs() - n)
                        by_attribute.append(await s.page.evaluate("window.__attrRuns") - a)
            finally:
                await b.close()
    return res, seen, by_attribute


def test_a_run_whose_messages_come_at_once_is_counted(tmp_path):
    require_browser()
    bl = _bench_load()
    res, seen, by_attribute = asyncio.run(_walk(bl, tmp_path, clicks=3))
    assert not res.errors, (res.errors, seen, by_attribute)
    assert all(k >= 1 for k in seen), seen
    # the case itself: the attribute missed these runs (else this test no longer shows what
    # the harness must handle: another Streamlit, say so rather than pass for nothing)
    assert sum(by_attribute) < len(by_attribute), by_attribute


def test_time_slider_key_counts_a_run_whose_messages_come_at_once():
    """workbench/browser.py's ``time_slider_key`` (benchmarks/bench_workbench.py --browser)
    counts the run a key press starts by the server's messages too: with the run's messages
    handed to the page's own listener 3 s late and at once, the attribute never turns
    "running" (its count, what ``time_slider_key`` waited for before, stays put: it would
    wait out its timeout), and ``time_slider_key`` returns with the run counted, no sooner
    than the run's end reached the page. (When the page's own listener then takes them is
    not seen: in a real browser both listeners get each message in the same dispatch.)"""
    require_browser()
    if str(REPO / "workbench") not in sys.path:
        sys.path.insert(0, str(REPO / "workbench"))
    import browser as wb

    with wb.serve(timeout=120) as url, wb.browser(1440, 1000) as page:
        page.add_init_script(HOLD)
        wb.open_page(page, url, "skin")
        page.evaluate(ATTRIBUTE_RUNS)
        missed = 0
        for key in ("ArrowRight", "ArrowLeft"):
            page.evaluate("window.__hold(3000)")
            runs, attr = page.evaluate("[window.__runs, window.__attrRuns]")
            _first, whole = wb.time_slider_key(page, "White radius", key, timeout=30_000)
            runs2, attr2, run = page.evaluate(
                "(n) => [window.__runs, window.__attrRuns, window.__doneAt - window.__startAt[n]]",
                runs)
            assert runs2 > runs, "the key press's run was not counted"
            assert 0 < run / 1000 <= whole, (whole, run)    # no sooner than the run's end
            assert whole < 30
            missed += attr2 == attr
            page.wait_for_timeout(3500)        # the held messages handed over
            wb.wait_idle(page)
        # the case itself (as above): the attribute missed at least one of the two runs
        assert missed >= 1, "the attribute saw every run: this no longer shows the case"
