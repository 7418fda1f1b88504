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

Real browser, under the ``load`` marker (``make test-load``).
"""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import pytest
from helpers import require_browser

REPO = Path(__file__).resolve().parent.parent

pytestmark = [pytest.mark.slow, pytest.mark.browser, pytest.mark.load]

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
