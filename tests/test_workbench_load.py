"""Many sessions' reruns at once against the workbench's shared state (workbench/state.py),
without a browser: threads, each with its own photo, run the cached analysis and deformation
at the same time under a byte budget small enough that entries are evicted while others use
them. Every thread must get exactly what it gets alone, with no exception, and the cache must
stay within its budget. (The real-browser version is benchmarks/bench_load.py and the load
test in tests/test_browser.py.)"""

from __future__ import annotations

import sys
import threading
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "workbench"))

pytest.importorskip("streamlit")

import state  # noqa: E402

import facegen  # noqa: E402


def _photos(n: int) -> list[np.ndarray]:
    """``n`` different photos of the astronaut: shifted crops, some mirrored."""
    a = facegen.default_face()
    out = []
    for i in range(n):
        crop = a[8 * i: 8 * i + 440, 4 * i: 4 * i + 440]
        out.append(np.ascontiguousarray(crop[:, ::-1] if i % 2 else crop))
    return out


class _PerThreadState:
    """Each thread's own ``st.session_state`` (Streamlit gives each session's script thread
    its own; the bare threads here get a dict each)."""

    def __init__(self):
        self._local = threading.local()

    def _d(self) -> dict:
        if not hasattr(self._local, "d"):
            self._local.d = {}
        return self._local.d

    def get(self, k, default=None):
        return self._d().get(k, default)

    def __getitem__(self, k):
        return self._d()[k]

    def __setitem__(self, k, v):
        self._d()[k] = v

    def __contains__(self, k):
        return k in self._d()


def _session_work(rgb: np.ndarray, p) -> tuple:
    """What a session's rerun asks of the shared state: the photo in the store, every stage
    up to the points, a view of the photo, a deformation on it."""
    key = state.register_image(rgb)
    state.st.session_state["image"], state.st.session_state["image_key"] = rgb, key
    o = state._stage(key, "corrections", state.logic.stage_params(p, "corrections"), None)
    pts = o.a.points
    view = state._view_rgb(key, (0, 0, rgb.shape[1], rgb.shape[0]), 0.5, False)
    r, _ = state._generate(key, state.points_json(pts), "happy", 1.0, (), p.warp, None)
    img = None if isinstance(r, BaseException) else r.image
    return pts.to_json(indent=None), tuple(o.status.items()), view.tobytes(), \
        None if img is None else img.tobytes()


@pytest.mark.slow
def test_sessions_rerunning_at_once_get_what_they_get_alone_within_the_budget(monkeypatch):
    monkeypatch.setattr(state.st, "session_state", _PerThreadState())
    photos = _photos(6)
    p = state.mode_params("robust")
    cache = state.pictures()
    cache.clear()
    alone = [_session_work(rgb, p) for rgb in photos]
    assert len({a[0] for a in alone}) == len(photos)      # the photos' points differ
    one = max(cache.nbytes, 1)
    cache.clear()
    # room for about two photos' pictures: the six threads evict each other's entries
    cache.resize(int(2.2 * one / len(photos)))
    errors: list[BaseException] = []
    got: dict[int, list] = {i: [] for i in range(len(photos))}
    over: list[int] = []
    start = threading.Barrier(len(photos) * 2)

    def session(i: int):
        try:
            start.wait(30)
            for _ in range(3):
                got[i % len(photos)].append(_session_work(photos[i % len(photos)], p))
                if cache.nbytes > cache.max_bytes:
                    over.append(cache.nbytes)
        except BaseException as exc:  # reported below
            errors.append(exc)

    # two threads per photo (two browsers on the same photo share its entries)
    threads = [threading.Thread(target=session, args=(i,)) for i in range(len(photos) * 2)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join(600)
    finally:
        cache.resize(state.cache_budget_mb() * 2**20)
    assert not errors, errors[:3]
    assert not over
    assert cache.evictions > 0                    # the budget did bite
    for i, runs in got.items():
        assert len(runs) == 6
        for r in runs:
            assert r == alone[i], f"photo {i}: a rerun under load differs from the one alone"
    assert not cache._inflight                    # nothing left behind


# --- a real browser: a reload keeps the session, a restart falls back with one line ------------
def _serve(port: int):
    import os
    import subprocess
    import time
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-m", "facegen.cli", "workbench", "--port",
                             str(port)], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL,
                            env={**os.environ, "STREAMLIT_SERVER_FILE_WATCHER_TYPE": "none"})
    deadline = time.monotonic() + 120
    while True:
        assert proc.poll() is None, "facegen workbench exited"
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health",
                                        timeout=2) as r:
                if r.status == 200:
                    return proc
        except OSError:
            pass
        assert time.monotonic() < deadline, "the workbench did not start"
        time.sleep(0.3)


def _stop(proc) -> None:
    import signal
    import subprocess

    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.load
@pytest.mark.short_load
def test_a_reload_keeps_the_session_and_a_server_restart_falls_back_with_one_line():
    """A reload brings the session back (its key is in the URL); after the server restarts,
    the browser's next click opens the Input page with the one line that says the session is
    gone, under a new key, with no exception."""
    from helpers import require_browser

    require_browser()
    import contextlib
    import time

    import browser as wb
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    port = wb.free_port()
    url = f"http://127.0.0.1:{port}"
    proc = _serve(port)
    try:
        with wb.browser(1440, 1000) as page:
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            wb.open_page(page, url, "input")
            assert f"{state.SESSION_PARAM}=" in page.url
            key = page.url.split(f"{state.SESSION_PARAM}=")[1].split("&")[0]
            page.locator('[data-testid="stSidebar"] [data-testid="stButtonGroup"]') \
                .get_by_text("Paper", exact=True).click()
            wb.wait_idle(page)
            wb.goto(page, "skin")
            assert key in page.url                 # kept across a page switch
            page.reload()
            wb.wait_idle(page)
            page.get_by_text("Restored this session").first.wait_for(timeout=60_000)
            chosen = page.locator('[data-testid="stSidebar"] [data-testid="stButtonGroup"] '
                                  'button[aria-checked="true"]')
            assert chosen.inner_text().strip() == "Paper"
            assert page.get_by_role("heading", name="Skin").count() >= 1

            _stop(proc)
            proc = _serve(port)                    # the browser reconnects by itself ...
            # ... but Streamlit (1.69) does not rerun a page that was idle when the server
            # went: it shows what it showed until the next click, whose run is the new
            # server's first for this browser (clicked again until the page has reconnected)
            line = page.get_by_text("no longer on the server").first
            deadline = time.monotonic() + 120
            while not line.count():
                assert time.monotonic() < deadline, "no fallback line after the restart"
                page.locator('[data-testid="stSidebar"] [data-testid="stButtonGroup"]') \
                    .get_by_text("Classic", exact=True).click()
                with contextlib.suppress(PlaywrightTimeout):
                    line.wait_for(timeout=10_000)
            wb.wait_idle(page)
            assert page.get_by_role("heading", name="Input").count() >= 1
            assert page.locator('[data-testid="stException"]').count() == 0
            assert key not in page.url
            assert not errors, errors
    finally:
        _stop(proc)


@pytest.mark.slow
def test_the_short_runs_alone_reference_tells_each_photo_apart(tmp_path):
    """benchmarks/bench_load.py ``--reference apptest`` (the short run of make test): each
    session's exports are compared with its own photo's actions done alone in AppTest. Two
    photos' references differ in both exports, so results swapped between two sessions, or
    mixed (one's points with the other's picture), fail the check, and the sessions' own
    pass."""
    import argparse

    sys.path.insert(0, str(REPO / "benchmarks"))
    import bench_load as bl

    plans = bl.plans(2, ["small"], tmp_path)
    click = {"x": 452, "y": 449, "width": 900, "height": 900, "unix_time": 1}
    inputs = [["slider", "White radius", 0.0375], ["slider", "Intensity", 0.95],
              ["click", click]]
    refs = [bl.reference(p, inputs) for p in plans]
    assert all(len(d) == 40 for r in refs for d in r), refs      # sha1s, not "none"
    assert refs[0][0] != refs[1][0] and refs[0][1] != refs[1][1]

    def check(exports):
        results = [bl.Result(p, exports=[e, e]) for p, e in zip(plans, exports, strict=True)]
        solo = [bl.Result(p, exports=[r]) for p, r in zip(plans, refs, strict=True)]
        args = argparse.Namespace(pairs=False, seconds=0, after=0, settle=0, json=None,
                                  alone_from=None, reference="apptest")
        rep = {"results": results, "together_s": 1.0, "cpu": (0.0, 0.0), "cpu_kind": {},
               "rss_idle": 0, "peak": 0, "rss_after": 0, "rss_left": 0}
        return bl.report(args, solo, rep, "")

    assert check(refs) == 0
    assert check(refs[::-1]) == 1                                          # swapped
    assert check([(refs[0][0], refs[1][1]), (refs[1][0], refs[0][1])]) == 1  # mixed
