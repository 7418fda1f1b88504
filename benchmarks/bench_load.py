"""The workbench for a class: one ``facegen workbench`` server, N real browser sessions at once.

Each session (a Playwright context in headless chromium) uploads its own photo (640x480, 12 MP
and 40 MP in turn, made from the dev faces or scikit-image's astronaut), switches the mode to
Paper and back to Robust, moves a threshold slider and the expression slider, clicks a point
into place on the Points page and exports the points (JSON) and the result (PNG). Then, for a
fixed time, it keeps moving sliders (a threshold slider of another page each round, three
steps up and three back, and the intensity three down and three up) and exports again.

Printed, in one run:

* **errors**: exceptions shown in any page (``stException``), errors raised in the page's
  JavaScript, connection-error dialogs (target 0);
* **cross-talk**: whether every session's two exports (after its actions, and after the timed
  moves, which end where they started) are bit-identical to the same actions done by that
  session alone on a fresh server (target: all; ``--reference apptest``: done alone in
  Streamlit's AppTest, see :func:`reference`);
* **slider moves**: p50/p95 of the time from the key press to the page done (its run over and
  every image loaded), N at once against each session alone (the same moves), and the ratio
  (target p95 <= 4x); then the server's part of it (the run's start to its end, from the
  server's messages), the server's own time for each run of a page body (from its log, below:
  no browser's delay in it) and the CPU seconds of the server and of the browsers while the N
  are at once (here the browsers run on the server's cores, as in a room they would not;
  ``--pin`` gives the server one core and the browsers the other);
* **memory**: the server's peak RSS (the ``facegen workbench`` process and its Streamlit
  child), and its RSS after the sessions left (target peak <= 4 GB);
* **soak** (``--soak``): sessions arriving and leaving (each with a new photo, a fresh content
  key) for that many seconds, N at a time; the RSS where it settled after the first minute
  against the RSS at the end (target: within 10 %), and how much of it is the pictures' cache
  (by minute, and from the minute after the cache first reached its budget to the end).

The server logs what its cache holds (every 2 s) and the time of each script run to the file
``FACEGEN_STATS_LOG`` names (``workbench/state.py``: ``log_stats``, ``note_run``); the harness
sets it for the servers it starts.

Run: ``.venv/bin/python benchmarks/bench_load.py --sessions 8 --seconds 120 --soak 600``
(the short version, which ``make test`` and so CI run, is tests/test_browser.py's
``test_three_sessions_at_once_...``: ``--sessions 3 --seconds 0 --sizes small --soak 0 --settle 0
--after 0 --reference apptest``: the exports compared with the same actions done alone in
Streamlit's AppTest instead of a browser, see :func:`reference`). The machine may be shared:
compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import hashlib
import json
import logging
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO / "workbench") not in sys.path:
    sys.path.insert(0, str(REPO / "workbench"))
import browser as _browser  # noqa: E402  (workbench/browser.py: no Streamlit import)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]
#: (name, width, height) of the photo sizes, in the order the sessions take them
SIZES = {"small": (640, 480), "12mp": (4000, 3000), "40mp": (7680, 5120)}
#: The threshold sliders the timed rounds move, one per round (page, label on the page)
SLIDERS = [("skin", "White radius"), ("cleanup", "Smallest component"),
           ("face", "Least skin ratio"), ("eyes", "Canny low threshold"),
           ("mouth", "eta factor")]
TITLES = {"input": "Input", "skin": "Skin", "cleanup": "Noise filtering",
          "face": "Face region", "eyes": "Eyes and brows", "mouth": "Mouth and nose",
          "points": "Points", "expression": "Expression", "export": "Export"}
CLICK_FRAME = 'iframe[title="streamlit_image_coordinates.streamlit_image_coordinates"]'
#: The page's run counter and "page done" test: workbench/browser.py's (one copy for the
#: harness and the browser tests; see there why runs are counted from the server's messages)
RUNS_SCRIPT, IDLE = _browser.RUNS_SCRIPT, _browser.IDLE
#: Bytes the page received so far: the server's messages and the pictures fetched over HTTP
RECEIVED = "(window.__wsBytes || 0) + (window.__mediaBytes || 0)"
#: The values the page's components send the server (``Streamlit.setComponentValue`` posts
#: them to the page from the component's frame): the point picker's click, with the CSS pixel
#: and the size the picture was drawn at, which the reference of ``--reference apptest``
#: replays (the click's place in the photo depends on the browser's layout)
COMPONENT_VALUES = """
(() => {
  if (window !== window.top) return;
  window.__componentValues = [];
  window.addEventListener('message', (e) => {
    const d = e.data;
    if (d && d.isStreamlitMessage && d.type === 'streamlit:setComponentValue')
      window.__componentValues.push(d.value);
  });
})();
"""
ERRORS = """() => {
  const out = [];
  for (const e of document.querySelectorAll('[data-testid="stException"]'))
    out.push('exception: ' + e.innerText.slice(0, 300));
  for (const e of document.querySelectorAll('[role="dialog"]'))
    if (/error|miss|connect/i.test(e.innerText)) out.push('dialog: ' + e.innerText.slice(0, 300));
  return out;
}"""


# --- photos ----------------------------------------------------------------------------------
def sources() -> list[tuple[str, np.ndarray]]:
    """The faces the photos are made of: the dev faces when present, else the astronaut
    (flipped and cropped in turn, so that each session's photo differs)."""
    out = []
    for d in (REPO.parent / "shared" / "dev_faces", Path("/work/shared/dev_faces")):
        if d.is_dir():
            for name in ("df_img13", "df_img57", "df_img15", "df_img24", "df_img58",
                         "df_img59", "df_img14", "df_img61"):
                p = d / f"{name}.jpg"
                if p.exists():
                    bgr = cv2.imread(str(p))
                    out.append((name, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))
            break
    if not out:
        from skimage import data

        a = data.astronaut()
        out = [("astronaut", a), ("astronaut_flip", a[:, ::-1].copy()),
               ("astronaut_crop", a[20:500, 10:490].copy())]
    return out


def make_photo(src: np.ndarray, width: int, height: int, variant: int) -> np.ndarray:
    """``src`` scaled to 80 % of the photo's height (or its width), placed off centre by
    ``variant`` and the rest filled by replicating its border (no mirrored faces); the
    variant also writes a small mark in a corner so that every photo has its own content key."""
    h, w = src.shape[:2]
    s = min(0.8 * height / h, 0.95 * width / w)
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC
    im = cv2.resize(src, (max(1, round(w * s)), max(1, round(h * s))), interpolation=interp)
    ih, iw = im.shape[:2]
    x0 = (width - iw) // 2 + (variant % 5 - 2) * (width - iw) // 8
    y0 = (height - ih) // 2
    x0 = min(max(0, x0), width - iw)
    out = cv2.copyMakeBorder(im, y0, height - ih - y0, x0, width - iw - x0, cv2.BORDER_REPLICATE)
    rng = np.random.default_rng(variant)
    out[:8, :8] = rng.integers(0, 255, (8, 8, 3), dtype=np.uint8)
    return np.ascontiguousarray(out)


def write_photo(rgb: np.ndarray, folder: Path, name: str) -> Path:
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    if rgb.shape[0] * rgb.shape[1] <= 1_000_000:
        path = folder / f"{name}.png"
        cv2.imwrite(str(path), bgr)
    else:  # a phone's JPEG
        path = folder / f"{name}.jpg"
        cv2.imwrite(str(path), bgr, [cv2.IMWRITE_JPEG_QUALITY, 92])
    return path


@dataclass
class Plan:
    """One session's photo and actions."""

    index: int
    photo: Path
    size: tuple[int, int]
    slider: int                       # the first threshold slider it moves (index of SLIDERS)


def plans(n: int, sizes: list[str], folder: Path, start: int = 0, pairs: bool = False,
          ) -> list[Plan]:
    """``n`` sessions' photos and actions; with ``pairs`` session i and i + n/2 have the same
    photo and actions (two browsers doing the same thing at once: they must agree)."""
    srcs = sources()
    out = []
    for i in range(start, start + n):
        j = start + (i - start) % (n // 2) if pairs else i
        w, h = SIZES[sizes[j % len(sizes)]]
        name, src = srcs[j % len(srcs)]
        photo = folder / f"s{j:03d}_{name}_{w}x{h}"
        found = [q for q in folder.glob(photo.name + ".*")]
        photo = found[0] if found else write_photo(make_photo(src, w, h, j), folder, photo.name)
        out.append(Plan(i, photo, (w, h), j % len(SLIDERS)))
    return out


# --- the server ------------------------------------------------------------------------------
def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: ``--pin``: the CPU the server runs on (this harness and its browsers take the others)
SERVER_CPU = 0


@contextlib.contextmanager
def server(cache_mb: int | None = None, log: Path | None = None, stats: Path | None = None,
           pin: bool = False):
    """``facegen workbench`` on a free port (its own command, as a teacher starts it); yields
    (url, pid). Stopped with SIGTERM (which ends its Streamlit child). ``stats``: the file
    where the server logs its pictures' cache every 2 s and the time of each script run
    (``FACEGEN_STATS_LOG``). ``pin``: the server and its threads on :data:`SERVER_CPU` alone
    (:func:`pin_self` puts the harness and the browsers on the other cores)."""
    port = free_port()
    cmd = [sys.executable, "-m", "facegen.cli", "workbench", "--port", str(port)]
    if cache_mb:
        cmd += ["--cache-mb", str(cache_mb)]
    out = open(log, "wb") if log else subprocess.DEVNULL
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=out, stderr=subprocess.STDOUT,
                            preexec_fn=(lambda: os.sched_setaffinity(0, {SERVER_CPU}))
                            if pin else None,
                            env={**os.environ, "STREAMLIT_SERVER_FILE_WATCHER_TYPE": "none",
                                 **({"FACEGEN_STATS_LOG": str(stats)} if stats else {})})
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"facegen workbench exited with {proc.returncode}")
            try:
                with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("the workbench did not start within 120 s")
            time.sleep(0.3)
        yield url, proc.pid
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if log:
            out.close()


def pin_self() -> None:
    """This harness (and so the browsers it starts) on every CPU but :data:`SERVER_CPU`, as
    when the browsers run on the students' own machines; needs 2 CPUs or more."""
    cpus = os.sched_getaffinity(0) - {SERVER_CPU}
    if not cpus:
        raise SystemExit("--pin needs at least 2 CPUs")
    os.sched_setaffinity(0, cpus)


def tree_rss(pid: int) -> int:
    """RSS in bytes of ``pid`` and its descendants."""
    import psutil

    try:
        p = psutil.Process(pid)
        procs = [p, *p.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0
    total = 0
    for q in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            total += q.memory_info().rss
    return total


def tree_cpu(pid: int) -> dict[int, float]:
    """CPU seconds (user + system) of ``pid`` and each of its descendants, by pid."""
    import psutil

    try:
        p = psutil.Process(pid)
        procs = [p, *p.children(recursive=True)]
    except psutil.NoSuchProcess:
        return {}
    out = {}
    for q in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            t = q.cpu_times()
            out[q.pid] = t.user + t.system
    return out


def process_kind(pid: int) -> str:
    """What a process this harness started is: chromium's ``--type=`` (renderer,
    gpu-process, utility, zygote), "browser" for chromium's main process, "driver" for
    Playwright's node, else "other"."""
    import psutil

    try:
        cmd = psutil.Process(pid).cmdline()
    except psutil.Error:
        return "other"
    if not cmd:
        return "other"
    if "chrom" in Path(cmd[0]).name:
        return next((a.split("=", 1)[1] for a in cmd if a.startswith("--type=")), "browser")
    if "node" in Path(cmd[0]).name or any("playwright" in a for a in cmd):
        return "driver"
    return "other"


class Sampler(threading.Thread):
    """The server's RSS every ``every`` seconds, with time stamps; and the CPU seconds of the
    server and of everything else this process started (Playwright's driver and chromium: the
    browsers, which on this machine share the server's cores as they would not in a room)."""

    def __init__(self, pid: int, every: float = 1.0):
        super().__init__(daemon=True)
        self.pid, self.every = pid, every
        self.samples: list[tuple[float, int]] = []
        self.cpu_server: dict[int, float] = {}
        self.cpu_browsers: dict[int, float] = {}
        self.kind: dict[int, str] = {}    # pid -> "renderer", "gpu-process", "browser", ...
        self._halt = threading.Event()

    def run(self):
        while not self._halt.is_set():
            self.samples.append((time.monotonic(), tree_rss(self.pid)))
            server = tree_cpu(self.pid)
            self.cpu_server.update(server)
            for q, t in tree_cpu(os.getpid()).items():
                if q not in server and q != os.getpid():
                    self.cpu_browsers[q] = t
                    if q not in self.kind:
                        self.kind[q] = process_kind(q)
            self._halt.wait(self.every)

    def cpu(self) -> tuple[float, float]:
        """CPU seconds so far: (the server, the browsers) (a process that ended counts with
        its last sample)."""
        return sum(self.cpu_server.values()), sum(self.cpu_browsers.values())

    def cpu_by_kind(self) -> dict[str, float]:
        """The browsers' CPU seconds so far by kind of process (chromium's ``--type``:
        renderer, gpu-process, utility...; "browser" its main process; "driver" Playwright's
        node)."""
        out: dict[str, float] = {}
        for q, t in self.cpu_browsers.items():
            k = self.kind.get(q, "other")
            out[k] = out.get(k, 0.0) + t
        return out

    def stop(self):
        self._halt.set()
        self.join(5)

    def peak(self, since: float = 0.0) -> int:
        return max((r for t, r in self.samples if t >= since), default=0)

    def mean(self, t0: float, t1: float) -> float:
        v = [r for t, r in self.samples if t0 <= t <= t1]
        return statistics.fmean(v) if v else float("nan")


# --- one session -----------------------------------------------------------------------------
@dataclass
class Result:
    plan: Plan
    moves: list[float] = field(default_factory=list)       # seconds per slider move
    #: of each move, the seconds from its first run's start to its last run's end (the
    #: server's messages, as the page got them): the server's part of the move
    runs: list[float] = field(default_factory=list)
    #: of each move, the slider's label and the bytes the page received for it (the run's
    #: messages and the pictures fetched)
    labels: list[str] = field(default_factory=list)
    received: list[int] = field(default_factory=list)
    exports: list[tuple[str, str]] = field(default_factory=list)   # (points sha1, png sha1)
    #: what the user did that the browser decides: each slider's value after a move (the
    #: page's own, as sent) and the point picker's click, in order (``--reference apptest``)
    inputs: list = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    #: Streamlit's own frontend errors that workbench/browser.py lists as benign (a picture
    #: swapped during a rerun): counted apart, not as errors
    benign: list[str] = field(default_factory=list)
    rounds: int = 0


def benign_page_error(exc) -> bool:
    """Whether a page error is one of Streamlit's own that workbench/browser.py lists as
    benign (``BENIGN_PAGE_ERRORS``)."""
    return _browser.benign_page_error(exc)


class Session:
    #: seconds an action may take to start a run of the app before it counts as an error
    run_timeout = 120.0

    def __init__(self, browser, url: str, plan: Plan, res: Result):
        self.browser, self.url, self.plan, self.res = browser, url, plan, res

    async def __aenter__(self):
        self.ctx = await self.browser.new_context(viewport={"width": 1440, "height": 1000},
                                                  accept_downloads=True)
        await self.ctx.add_init_script(RUNS_SCRIPT)
        await self.ctx.add_init_script(COMPONENT_VALUES)
        self.page = await self.ctx.new_page()
        self.page.set_default_timeout(300_000)
        self.page.on("pageerror", lambda exc: (self.res.benign if benign_page_error(exc) else
                                               self.res.errors).append(f"pageerror: {exc}"))
        return self

    async def __aexit__(self, *exc):
        await self.ctx.close()

    async def runs(self) -> int:
        return await self.page.evaluate("window.__runs || 0")

    async def act(self, action, *, rerun: bool = True) -> float:
        """Do ``action`` (a coroutine function) and wait for the app's run it starts to end
        with every image loaded; the seconds it took."""
        n = await self.runs()
        t0 = time.perf_counter()
        await action()
        if rerun:
            try:
                await self.page.wait_for_function("(n) => (window.__runs || 0) > n", arg=n,
                                                  polling=20, timeout=self.run_timeout * 1000)
            except Exception:   # no run came of it
                what = getattr(action, "__self__", None) or getattr(action, "__qualname__", action)
                self.res.errors.append(
                    f"no run of the app within {self.run_timeout:.0f} s of {what}")
                n = -1
            await self.page.wait_for_function(IDLE, arg=min(n, await self.runs() - 1),
                                              polling=50, timeout=600_000)
        dt = time.perf_counter() - t0
        await self.check()
        return dt

    async def check(self) -> None:
        for e in await self.page.evaluate(ERRORS):
            if e not in self.res.errors:
                self.res.errors.append(e)

    async def open(self) -> None:
        await self.act(lambda: self.page.goto(self.url))

    async def goto(self, name: str) -> None:
        link = self.page.locator('[data-testid="stSidebarNav"] a', has_text=TITLES[name]).first
        await self.act(link.click)

    async def upload(self) -> None:
        w, h = self.plan.size
        box = self.page.locator('[data-testid="stFileUploader"]').filter(
            has_text="Upload a photo").first
        await box.locator('input[type="file"]').set_input_files(str(self.plan.photo))
        await self.page.wait_for_function(
            """(want) => Array.from(document.querySelectorAll('[data-testid="stSidebar"] *'))
                .some(e => e.children.length === 0 && e.textContent.includes(want))""",
            arg=f"{w} x {h}", polling=200, timeout=600_000)
        await self.page.wait_for_function(IDLE, arg=-1, polling=100, timeout=600_000)
        await self.check()

    async def mode(self, label: str) -> None:
        button = self.page.locator('[data-testid="stSidebar"] [data-testid="stButtonGroup"]') \
            .get_by_text(label, exact=True)
        await self.act(button.click)

    async def slider_key(self, label: str, key: str) -> float:
        thumb = self.page.locator('[data-testid="stSlider"]').filter(has_text=label) \
            .locator('input[type="range"]').first
        await thumb.focus()
        n = await self.runs()
        b0 = await self.page.evaluate(RECEIVED)
        dt = await self.act(lambda: self.page.keyboard.press(key))
        self.res.inputs.append(["slider", label, float(await thumb.input_value())])
        self.res.moves.append(dt)
        self.res.labels.append(label)
        self.res.received.append(await self.page.evaluate(RECEIVED) - b0)
        server = await self.page.evaluate(
            "(n) => window.__startAt[n] === undefined ? null"
            " : (window.__doneAt - window.__startAt[n]) / 1000", n)
        if server is not None:
            self.res.runs.append(server)
        return dt

    async def place_point(self, name: str = "mouth_r_corner") -> None:
        box = self.page.locator('[data-testid="stSelectbox"]').filter(has_text="Point to place")

        async def pick():
            await box.click()
            await self.page.keyboard.type(name)
            await self.page.keyboard.press("Enter")
        await self.act(pick)
        # zoomed 8x the view is centred on the point: a click beside the centre moves it by
        # a pixel or two of the photo (a fixed, small, valid move at any photo size)
        zoom = self.page.locator('[data-testid="stButtonGroup"]').get_by_text("8x", exact=True)
        await self.act(zoom.first.click)
        img = self.page.frame_locator(CLICK_FRAME).first.locator("img")
        await img.wait_for()
        b = await img.bounding_box()
        await self.act(lambda: img.click(position={"x": b["width"] * 0.5 + 12,
                                                   "y": b["height"] * 0.5 + 8}))
        self.res.inputs.append(["click", await self.page.evaluate(
            "window.__componentValues[window.__componentValues.length - 1] || null")])

    async def export(self) -> None:
        await self.goto("export")
        # the page's run may end before its buttons are drawn on a loaded machine: the
        # points button is always there, wait for it
        await self.page.get_by_role("button", name="Points (JSON)").wait_for(timeout=300_000)
        await self.page.wait_for_function(IDLE, arg=-1, polling=100, timeout=600_000)
        digests = []
        for label in ("Points (JSON)", "Result image (PNG)"):
            button = self.page.get_by_role("button", name=label)
            if not await button.count():   # no result (a refusal, said on the page)
                digests.append("none")
                continue
            async with self.page.expect_download(timeout=600_000) as dl:
                await button.click()
            d = await dl.value
            data = Path(await d.path()).read_bytes()
            digests.append(hashlib.sha1(data).hexdigest())
        self.res.exports.append(tuple(digests))
        await self.check()

    async def round(self, r: int) -> None:
        """One timed round: a threshold slider three steps up and back, the intensity three
        steps down and back (ending where it started)."""
        page, label = SLIDERS[(self.plan.slider + r) % len(SLIDERS)]
        await self.goto(page)
        for key in ("ArrowRight",) * 3 + ("ArrowLeft",) * 3:
            await self.slider_key(label, key)
        await self.goto("expression")
        for key in ("ArrowLeft",) * 3 + ("ArrowRight",) * 3:
            await self.slider_key("Intensity", key)
        self.res.rounds += 1

    async def actions(self) -> None:
        """The fixed actions: upload, modes, a threshold slider, the expression, a point,
        an export."""
        await self.open()
        await self.upload()
        await self.mode("Paper")
        await self.mode("Robust")
        page, label = SLIDERS[self.plan.slider]
        await self.goto(page)
        await self.slider_key(label, "ArrowRight")
        await self.goto("expression")
        # the page opens at intensity 1 (its end): one step down is a move that reruns the app
        await self.slider_key("Intensity", "ArrowLeft")
        await self.goto("points")
        await self.place_point()
        await self.export()


async def run_session(browser, url: str, plan: Plan, seconds: float, rounds: int | None = None,
                      ) -> Result:
    res = Result(plan)
    try:
        async with Session(browser, url, plan, res) as s:
            await s.actions()
            t_end = time.monotonic() + seconds
            r = 0
            while (rounds is None and time.monotonic() < t_end) or \
                    (rounds is not None and r < rounds):
                await s.round(r)
                r += 1
            await s.export()
    except Exception as exc:  # a timeout, a missing widget: the page did not work
        res.errors.append(f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}")
    return res


async def abandon(browser, url: str, plan: Plan) -> Result:
    """A session that uploads its photo and closes its browser while the photo is analysed."""
    res = Result(plan)
    try:
        async with Session(browser, url, plan, res) as s:
            await s.open()
            box = s.page.locator('[data-testid="stFileUploader"]').filter(
                has_text="Upload a photo").first
            await box.locator('input[type="file"]').set_input_files(str(plan.photo))
            await s.page.wait_for_timeout(1500)
    except Exception as exc:
        res.errors.append(f"{type(exc).__name__}: {str(exc).splitlines()[0][:300]}")
    res.rounds = -1
    return res


async def alone(plans_: list[Plan], rounds: int, cache_mb: int | None, log: Path,
                pin: bool = False) -> tuple[list[Result], list[dict]]:
    """Each session's actions and one timed round by itself, on a fresh server; and the
    server's own timings of its script runs (:func:`run_readings`)."""
    from playwright.async_api import async_playwright

    out = []
    stats = log.with_suffix(".stats.jsonl")
    with server(cache_mb, log, stats, pin) as (url, _pid):
        async with async_playwright() as pw:
            b = await pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            for p in plans_:
                t0 = time.monotonic()
                out.append(await run_session(b, url, p, 0, rounds=rounds))
                print(f"  alone {p.photo.name}: {time.monotonic() - t0:.0f} s, "
                      f"{len(out[-1].errors)} errors", flush=True)
            await b.close()
        await asyncio.sleep(2.5)   # the server's last readings
    return out, run_readings(stats)


#: The page of each slider the sessions move (SLIDERS, and the expression's intensity)
SLIDER_PAGES = {label: page for page, label in SLIDERS} | {"Intensity": "expression"}


def reference(plan: Plan, inputs: list) -> tuple[str, str]:
    """The exports of ``plan``'s actions done alone, without a browser: the workbench's own
    pages in Streamlit's AppTest, in this process (its own caches, no other session), with
    the photo uploaded, the modes switched, the sliders set to the values the session's
    browser sent and its click on the point picker replayed (``inputs``, as
    ``Session.slider_key`` and ``Session.place_point`` recorded them), then the Export page's
    points (JSON) and result (PNG) as the server would send them (their sha1)."""
    from streamlit.runtime import memory_media_file_storage as mm
    from streamlit.testing.v1 import AppTest

    sent: dict[str, bytes] = {}
    load = mm.MemoryMediaFileStorage.load_and_get_id

    def keep(self, path_or_data, mimetype, kind, filename=None):
        fid = load(self, path_or_data, mimetype, kind, filename)
        sent[fid] = self._files_by_id[fid].content
        return fid

    def run(at, what):
        at.run()
        if at.exception:
            raise RuntimeError(f"{plan.photo.name}, {what}: {at.exception[0].value}")

    mm.MemoryMediaFileStorage.load_and_get_id = keep
    # Streamlit warns of each cached call made outside a run ("missing ScriptRunContext") when
    # AppTest runs in a plain process: quiet here
    quiet = logging.getLogger("streamlit")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        at = AppTest.from_file(str(REPO / "workbench" / "app.py"), default_timeout=900)
        run(at, "open")
        mime = "image/png" if plan.photo.suffix == ".png" else "image/jpeg"
        at.file_uploader(key="upload").upload(plan.photo.name, plan.photo.read_bytes(), mime)
        run(at, "upload")
        run(at, "upload applied")
        for mode in ("paper", "robust"):
            at.sidebar.button_group(key="w_mode").set_value(mode)
            run(at, mode)
        page = "input"
        for kind, *args in inputs:
            if kind == "slider":
                label, value = args
                if SLIDER_PAGES[label] != page:
                    page = SLIDER_PAGES[label]
                    at.switch_page(f"app_pages/{page}.py")
                    run(at, page)
                next(w for w in at.slider if label in w.label).set_value(value)
                run(at, f"{label} = {value}")
            elif kind == "click":
                if page != "points":
                    page = "points"
                    at.switch_page("app_pages/points.py")
                    run(at, page)
                at.selectbox(key="fix.points.point").set_value("mouth_r_corner")
                run(at, "the point")
                at.button_group(key="fix.points.zoom").set_value("8x")
                run(at, "8x")
                at.session_state["fix.points.click"] = args[0]
                run(at, f"click {args[0]}")
        at.switch_page("app_pages/export.py")
        run(at, "export")
        buttons = {b.label: b for b in at.download_button}
        digests = []
        for label in ("Points (JSON)", "Result image (PNG)"):
            b = buttons.get(label)
            if b is None:
                digests.append("none")
                continue
            fid = b.proto.url.rsplit("/", 1)[-1].split(".")[0]
            digests.append(hashlib.sha1(sent[fid]).hexdigest())
        return tuple(digests)
    finally:
        mm.MemoryMediaFileStorage.load_and_get_id = load
        quiet.setLevel(level)


async def together(plans_: list[Plan], seconds: float, soak: float, cache_mb: int | None,
                   sizes: list[str], folder: Path, log: Path, settle: float = 130,
                   after: float = 20, pin: bool = False) -> dict:
    from playwright.async_api import async_playwright

    report: dict = {"stats": folder / "stats.jsonl"}
    with server(cache_mb, log, report["stats"], pin) as (url, pid):
        sampler = Sampler(pid)
        sampler.start()
        report["rss_idle"] = tree_rss(pid)
        async with async_playwright() as pw:
            b = await pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            t0 = time.monotonic()
            results = await asyncio.gather(*(run_session(b, url, p, seconds) for p in plans_))
            report["together_s"] = time.monotonic() - t0
            report["together_t"] = (t0, t0 + report["together_s"])
            report["cpu"] = sampler.cpu()
            report["cpu_kind"] = sampler.cpu_by_kind()
            report["results"] = results
            report["peak"] = sampler.peak()
            await asyncio.sleep(after)
            report["rss_after"] = tree_rss(pid)
            n_err = sum(len(r.errors) for r in results)
            print(f"together: {report['together_s']:.0f} s, {n_err} errors, peak RSS "
                  f"{report['peak'] / 2**30:.2f} GB, {after:.0f} s later "
                  f"{report['rss_after'] / 2**30:.2f} GB; exports {[r.exports for r in results]}",
                  flush=True)
            if soak > 0:
                report["soak"] = await soak_run(b, url, len(plans_), soak, sizes, folder,
                                                sampler, start=len(plans_))
                report["peak_soak"] = sampler.peak()
            # Streamlit keeps a closed session's state for 2 minutes (for a reconnect) and
            # drops it when its storage is next touched: wait, then one session comes and goes
            # (--settle 0: neither, the short run)
            if settle > 0:
                await asyncio.sleep(settle)
                with contextlib.suppress(Exception):
                    ctx = await b.new_context()
                    page = await ctx.new_page()
                    await page.goto(url, timeout=120_000)
                    await page.wait_for_timeout(3000)
                    await ctx.close()
                await asyncio.sleep(5)
            report["rss_left"] = tree_rss(pid)
            await b.close()
        sampler.stop()
        report["samples"] = sampler.samples
    report["readings"] = cache_readings(report["stats"])   # before the folder goes
    report["server_runs"] = run_readings(report["stats"])
    return report


async def soak_run(b, url: str, n: int, seconds: float, sizes: list[str], folder: Path,
                   sampler: Sampler, start: int) -> dict:
    """For ``seconds``: ``n`` sessions at a time, each arriving with a new photo, doing the
    actions and one round, exporting and leaving; a new one arrives in its place."""
    t0 = time.monotonic()
    t_end = t0 + seconds
    counter = [start]
    done: list[Result] = []

    async def lane():
        while time.monotonic() < t_end:
            i = counter[0]
            counter[0] += 1
            p = (await asyncio.to_thread(plans, 1, sizes, folder, i))[0]
            if i % 4 == 3:   # one in four leaves while its upload is being analysed
                done.append(await abandon(b, url, p))
            else:
                done.append(await run_session(b, url, p, 0, rounds=1))
            with contextlib.suppress(OSError):
                p.photo.unlink()

    await asyncio.gather(*(lane() for _ in range(n)))
    t1 = time.monotonic()
    return {"t0": t0, "t1": t1, "sessions": done,
            "settled": sampler.mean(t0 + 50, t0 + 70),
            "end": sampler.mean(t1 - 30, t1)}


# --- the report ------------------------------------------------------------------------------
def _stats_lines(path: Path) -> list[dict]:
    try:
        text = path.read_text()
    except OSError:
        return []
    out = []
    for line in text.splitlines():
        with contextlib.suppress(ValueError):
            out.append(json.loads(line))
    return out


def cache_readings(path: Path) -> list[dict]:
    """The server's readings of its pictures' cache (``FACEGEN_STATS_LOG``), oldest first."""
    return [r for r in _stats_lines(path) if "bytes" in r]


def run_readings(path: Path) -> list[dict]:
    """The server's own timings of its script runs (``FACEGEN_STATS_LOG``: ``{"t", "run_s",
    "kind"}``, kind "app" for a whole run, "fragment" for a page body's own rerun: a slider
    move), oldest first."""
    return [r for r in _stats_lines(path) if "run_s" in r]


def cache_mean(readings: list[dict], t0: float, t1: float) -> float:
    """The cache's mean size in bytes between ``t0`` and ``t1`` (monotonic clock); nan when
    no reading fell there."""
    v = [r["bytes"] for r in readings if t0 <= r["t"] <= t1]
    return statistics.fmean(v) if v else float("nan")


def pct(v: list[float], q: float) -> float:
    if not v:
        return float("nan")
    v = sorted(v)
    i = min(len(v) - 1, max(0, round(q / 100 * (len(v) - 1))))
    return v[i]


def _reference_or_error(r: Result) -> tuple[str, str] | None:
    """:func:`reference` of a session's plan and inputs; None (no export to agree with) when
    it fails, said on stderr."""
    try:
        return reference(r.plan, r.inputs)
    except Exception as exc:
        print(f"  reference of {r.plan.photo.name} failed: {type(exc).__name__}: {exc}",
              file=sys.stderr, flush=True)
        return None


def load_alone(path: Path, ps: list[Plan]) -> list[Result]:
    """The alone runs saved by ``--alone-to`` (the same sessions: the photos are made the
    same way from the same sources)."""
    saved = json.loads(path.read_text())
    out = []
    for p, d in zip(ps, saved, strict=True):
        if d["photo"] != p.photo.name:
            raise SystemExit(f"{path} is of other sessions ({d['photo']} vs {p.photo.name})")
        out.append(Result(p, moves=d["moves"], runs=d.get("runs", []),
                          labels=d.get("labels", []), received=d.get("received", []),
                          exports=[tuple(e) for e in d["exports"]], errors=d["errors"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sessions", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=120,
                    help="the timed phase: each session moves sliders this long")
    ap.add_argument("--soak", type=float, default=0,
                    help="then sessions arriving and leaving for this many seconds")
    ap.add_argument("--sizes", default="small,12mp,40mp",
                    help=f"photo sizes the sessions take in turn, of {', '.join(SIZES)}")
    ap.add_argument("--cache-mb", type=int, default=None)
    ap.add_argument("--settle", type=float, default=130,
                    help="seconds to wait after the last session left before the last RSS "
                         "(then one more session comes and goes); 0: neither")
    ap.add_argument("--after", type=float, default=20,
                    help="seconds after the N sessions end before their 'after' RSS")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    ap.add_argument("--pin", action="store_true",
                    help="the server on CPU 0 alone, this harness and its browsers on the "
                         "others (as when the browsers are the students' own machines)")
    ap.add_argument("--alone-to", type=Path, default=None,
                    help="save the alone runs (exports, slider times) to this file")
    ap.add_argument("--alone-only", action="store_true", help="only the alone runs")
    ap.add_argument("--alone-from", type=Path, default=None,
                    help="take the alone runs from this file (--alone-to of an earlier run)")
    ap.add_argument("--reference", choices=("browser", "apptest", "both"), default="browser",
                    help="what the exports are compared with: the same actions done alone in a "
                         "browser on a fresh server (and their slider times, for the ratio); "
                         "'apptest': done alone in Streamlit's AppTest in this process, with "
                         "the sliders' values and the click each session's browser sent (no "
                         "alone times: the short run); 'both': the browser's alone runs, and "
                         "whether AppTest gives their exports")
    ap.add_argument("--pairs", action="store_true",
                    help="no alone runs: session i and i + N/2 do the same with the same photo "
                         "at once, and their exports must agree (and differ from the others')")
    args = ap.parse_args(argv)
    sizes = args.sizes.split(",")
    if args.pin:
        pin_self()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))   # the server is stopped too
    if not Path(CHROMIUM).exists():
        print(f"{CHROMIUM} is missing", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="facegen-load-") as tmp:
        folder = Path(tmp)
        ps = plans(args.sessions, sizes, folder, pairs=args.pairs)
        print(f"{args.sessions} sessions, photos: " +
              ", ".join(f"{p.size[0]}x{p.size[1]}" for p in ps), flush=True)
        t = time.monotonic()
        solo_server: list[dict] = []
        if args.pairs or args.reference == "apptest":
            solo = []
        elif args.alone_from:
            solo = load_alone(args.alone_from, ps)
            print(f"alone: from {args.alone_from}", flush=True)
        else:
            solo, solo_server = asyncio.run(alone(ps, 1 if args.seconds > 0 else 0,
                                                  args.cache_mb, folder / "alone.log",
                                                  args.pin))
            print(f"alone, one after another: {time.monotonic() - t:.0f} s", flush=True)
        if args.alone_to:
            args.alone_to.write_text(json.dumps(
                [{"photo": r.plan.photo.name, "moves": r.moves, "runs": r.runs,
                  "labels": r.labels, "received": r.received,
                  "exports": r.exports,
                  "errors": r.errors} for r in solo], indent=1))
            if args.alone_only:
                return 0
        rep = asyncio.run(together(ps, args.seconds, args.soak, args.cache_mb, sizes, folder,
                                   folder / "together.log", args.settle, args.after,
                                   args.pin))
        rep["solo_server_runs"] = solo_server
        log_tail = (folder / "together.log").read_text(errors="replace")[-3000:]
        if args.reference != "browser" and not args.pairs:
            t = time.monotonic()
            refs = [_reference_or_error(r) for r in rep["results"]]
            print(f"alone, in AppTest: {time.monotonic() - t:.0f} s", flush=True)
            if args.reference == "apptest":
                solo = [Result(r.plan, exports=[ref]) for r, ref in zip(rep["results"], refs,
                                                                      strict=True)]
            else:   # both: does AppTest give what the browser alone gave?
                agree = [bool(a.exports) and _reference_or_error(a) == a.exports[0]
                         for a in solo]
                print(f"AppTest's exports, of the alone runs' inputs, the same as the browser's "
                      f"alone: {sum(agree)}/{len(agree)}; of the at-once runs' inputs, the same "
                      f"as the alone browser's: "
                      f"{sum(a.exports[:1] == [f] for a, f in zip(solo, refs, strict=True))}"
                      f"/{len(solo)}", flush=True)
    return report(args, solo, rep, log_tail)


def report(args, solo: list[Result], rep: dict, log_tail: str) -> int:
    GB = 2**30
    results: list[Result] = rep["results"]
    errors = [(r.plan.photo.name, e) for r in results + solo for e in r.errors]
    same = []
    if args.pairs:
        half = len(results) // 2
        for a, r in zip(results[:half], results[half:], strict=False):
            want = a.exports[0] if a.exports else None
            same.append(bool(r.exports) and want is not None and
                        all(e == want for e in a.exports + r.exports))
        same += same
        firsts = [r.exports[0][0] for r in results[:half] if r.exports]
        print(f"points of the {half} photos all different: {len(set(firsts)) == len(firsts)}")
    else:
        for a, r in zip(solo, results, strict=True):
            want = a.exports[0] if a.exports else None
            ok = bool(r.exports) and want is not None and all(e == want for e in r.exports)
            same.append(ok)
    solo_moves = [m for r in solo for m in r.moves]
    moves = [m for r in results for m in r.moves]
    p50a, p95a, p50, p95 = (pct(solo_moves, 50), pct(solo_moves, 95), pct(moves, 50),
                            pct(moves, 95))
    print()
    print(f"N = {len(results)} sessions at once for {args.seconds:.0f} s of slider moves "
          f"(+ the actions: {rep['together_s']:.0f} s in all); "
          f"rounds per session: {[r.rounds for r in results]}")
    print(f"errors in any page: {len(errors)}   (target 0)")
    for name, e in errors[:20]:
        print(f"  {name}: {e}")
    benign = [e for r in results + solo for e in r.benign]
    if benign:
        print(f"  and {len(benign)} of Streamlit's own benign page errors, not counted "
              f"(workbench/browser.py BENIGN_PAGE_ERRORS): {sorted(set(benign))}")
    print(f"exports bit-identical to the session alone"
          f"{' (--pairs: to the other session of the same photo)' if args.pairs else ''}: "
          f"{sum(same)}/{len(same)}   (target: all)")
    for r, ok in zip(results, same, strict=True):
        if not ok:
            print(f"  {r.plan.photo.name}: {len(r.exports)} exports differ or missing")
    if args.alone_from and args.pairs:   # the alone times of an earlier run, for the ratio
        solo_moves = [m for d in json.loads(args.alone_from.read_text()) for m in d["moves"]]
        p50a, p95a = pct(solo_moves, 50), pct(solo_moves, 95)
    if solo_moves:
        print(f"slider move, key press to page done: alone p50 {p50a:.2f} s p95 {p95a:.2f} s "
              f"({len(solo_moves)} moves); {len(results)} at once p50 {p50:.2f} s p95 "
              f"{p95:.2f} s ({len(moves)} moves); p95 ratio {p95 / p95a:.2f}x   (target <= 4x)")
    else:
        print(f"slider move, key press to page done: {len(results)} at once p50 {p50:.2f} s "
              f"p95 {p95:.2f} s ({len(moves)} moves); no alone times ("
              + ("--pairs: no alone runs" if args.pairs else
                 f"--reference {args.reference}: the alone runs were not in a browser") + ")")
    solo_runs = [m for r in solo for m in r.runs]
    runs = [m for r in results for m in r.runs]
    if solo_runs and runs:
        print(f"  of which the server's run (its start to its end, as the page got them): "
              f"alone p50 {pct(solo_runs, 50):.2f} s p95 {pct(solo_runs, 95):.2f} s; "
              f"{len(results)} at once p50 {pct(runs, 50):.2f} s p95 {pct(runs, 95):.2f} s; "
              f"p95 ratio {pct(runs, 95) / pct(solo_runs, 95):.2f}x")
    # the server's own time of a page body's rerun (a slider move, a click in the body),
    # from its log: no browser's delay in it
    t0, t1 = rep.get("together_t", (0, 0))
    frag_at_once = [r["run_s"] for r in rep.get("server_runs", [])
                    if r["kind"] == "fragment" and t0 <= r["t"] <= t1]
    frag_alone = [r["run_s"] for r in rep.get("solo_server_runs", []) if r["kind"] == "fragment"]
    if frag_at_once:
        line = (f"  the server's own script run of a page body (its log; {len(frag_at_once)} "
                f"at once): at once p50 {pct(frag_at_once, 50):.3f} s p95 "
                f"{pct(frag_at_once, 95):.3f} s")
        if frag_alone:
            line += (f"; alone p50 {pct(frag_alone, 50):.3f} s p95 {pct(frag_alone, 95):.3f} s "
                     f"({len(frag_alone)}); p95 ratio "
                     f"{pct(frag_at_once, 95) / pct(frag_alone, 95):.2f}x")
        print(line)
    # which slider's moves make the tail: p95 by slider, alone and at once
    by_label: dict[str, tuple[list, list]] = {}
    for rs, i in ((solo, 0), (results, 1)):
        for r in rs:
            for lab, m in zip(r.labels, r.moves, strict=False):
                by_label.setdefault(lab, ([], []))[i].append(m)
    if by_label:
        print("  p95 by slider (alone / at once, moves): " + "; ".join(
            f"{lab} {pct(a, 95):.2f} / {pct(b, 95):.2f} s ({len(a)}/{len(b)})"
            for lab, (a, b) in sorted(by_label.items())))
    got = [k for r in results for k in r.received]
    if got:
        print(f"  received per slider move (the run's messages and its pictures): mean "
              f"{statistics.fmean(got) / 1e3:.0f} kB, p95 {pct(got, 95) / 1e3:.0f} kB")
    cpu_server, cpu_browsers = rep["cpu"]
    kinds = rep.get("cpu_kind", {})
    print(f"CPU while the {len(results)} were at once ({rep['together_s']:.0f} s on "
          f"{os.cpu_count()} cores): the server {cpu_server:.0f} s, the browsers (chromium and "
          f"Playwright's driver, on the same cores here) {cpu_browsers:.0f} s ("
          + ", ".join(f"{k} {v:.0f} s" for k, v in sorted(kinds.items(), key=lambda kv: -kv[1]))
          + f"): {cpu_browsers / max(1, len(results)):.0f} s a session, the server "
            f"{cpu_server / max(1, len(results)):.0f} s")
    print(f"server RSS: idle {rep['rss_idle'] / GB:.2f} GB, peak {rep['peak'] / GB:.2f} GB "
          f"(target <= 4 GB), {args.after:.0f} s after the sessions left "
          f"{rep['rss_after'] / GB:.2f} GB")
    out = {"sessions": len(results), "seconds": args.seconds, "errors": len(errors),
           "identical": sum(same), "p50_alone": p50a, "p95_alone": p95a, "p50": p50,
           "p95": p95, "p95_ratio": p95 / p95a, "rss_idle_gb": rep["rss_idle"] / GB,
           "peak_gb": rep["peak"] / GB, "rss_after_gb": rep["rss_after"] / GB,
           "benign_page_errors": len(benign),
           "run_p95_alone": pct(solo_runs, 95), "run_p95": pct(runs, 95),
           "cpu_server_s": cpu_server, "cpu_browsers_s": cpu_browsers,
           "cpu_browsers_by_kind_s": kinds,
           "received_per_move_kb": statistics.fmean(got) / 1e3 if got else None,
           "p95_by_slider": {lab: [pct(a, 95), pct(b, 95)] for lab, (a, b) in by_label.items()},
           "server_fragment_p95": pct(frag_at_once, 95),
           "server_fragment_p95_alone": pct(frag_alone, 95),
           "pinned": bool(getattr(args, "pin", False))}
    soak = rep.get("soak")
    if soak:
        ss = soak["sessions"]
        serr = [(r.plan.photo.name, e) for r in ss for e in r.errors]
        sbenign = sum(len(r.benign) for r in ss)
        drift = soak["end"] / soak["settled"] - 1
        left = sum(r.rounds == -1 for r in ss)
        print(f"soak {soak['t1'] - soak['t0']:.0f} s: {len(ss)} sessions arrived and left "
              f"({left} of them mid-analysis), "
              f"{len(serr)} errors (and {sbenign} benign); RSS settled after the first minute "
              f"{soak['settled'] / GB:.2f} GB, at the end {soak['end'] / GB:.2f} GB "
              f"({drift:+.1%}, target within 10 %), peak {rep['peak_soak'] / GB:.2f} GB")
        for name, e in serr[:10]:
            print(f"  {name}: {e}")
        out.update(soak_sessions=len(ss), soak_errors=len(serr), soak_benign=sbenign,
                   soak_settled_gb=soak["settled"] / GB, soak_end_gb=soak["end"] / GB,
                   soak_drift=drift, peak_soak_gb=rep["peak_soak"] / GB)
        readings = rep.get("readings", [])
        c0 = cache_mean(readings, soak["t0"] + 50, soak["t0"] + 70)
        c1 = cache_mean(readings, soak["t1"] - 30, soak["t1"])
        if readings and c0 == c0 and c1 == c1:   # not nan
            rest0, rest1 = soak["settled"] - c0, soak["end"] - c1
            budget = readings[-1]["max_bytes"]
            print(f"  of that, the pictures' cache (the server's own count, budget "
                  f"{budget / GB:.2f} GB): {c0 / GB:.2f} GB after the first minute, "
                  f"{c1 / GB:.2f} GB at the end; the rest of the server {rest0 / GB:.2f} -> "
                  f"{rest1 / GB:.2f} GB ({rest1 / rest0 - 1:+.1%}); "
                  f"{readings[-1]['evictions']} evictions in all")
            out.update(soak_cache_settled_gb=c0 / GB, soak_cache_end_gb=c1 / GB,
                       soak_rest_settled_gb=rest0 / GB, soak_rest_end_gb=rest1 / GB,
                       soak_rest_drift=rest1 / rest0 - 1, cache_budget_gb=budget / GB,
                       cache_evictions=readings[-1]["evictions"])
            line = []
            for a in range(0, int(soak["t1"] - soak["t0"]), 60):
                ta, tb = soak["t0"] + a, soak["t0"] + a + 60
                rss = [v for t, v in rep["samples"] if ta <= t < tb]
                if rss:
                    line.append(f"{a // 60}: {statistics.fmean(rss) / GB:.2f}/"
                                f"{cache_mean(readings, ta, tb) / GB:.2f}")
            print("  by minute of the soak, RSS/cache GB: " + ", ".join(line))
            full = next((r["t"] for r in readings
                         if r["t"] >= soak["t0"] and r["bytes"] >= 0.9 * budget), None)
            if full is not None and full + 60 < soak["t1"] - 30:
                rss_full = [v for t, v in rep["samples"] if full <= t <= full + 60]
                m = statistics.fmean(rss_full)
                print(f"  RSS in the minute after the cache first reached 90 % of its budget "
                      f"({full - soak['t0']:.0f} s into the soak): {m / GB:.2f} GB, at the end "
                      f"{soak['end'] / GB:.2f} GB ({soak['end'] / m - 1:+.1%})")
                out.update(soak_full_at_s=full - soak["t0"], soak_full_gb=m / GB,
                           soak_drift_from_full=soak["end"] / m - 1)
        errors += serr
    if args.settle > 0:
        print(f"server RSS {args.settle:.0f} s after the last session left (and one more came "
              f"and went): {rep['rss_left'] / GB:.2f} GB")
    out["rss_left_gb"] = rep["rss_left"] / GB
    if "Traceback" in log_tail:
        print("the server's log ends with a traceback:\n" + log_tail)
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0 if not errors and all(same) else 1


if __name__ == "__main__":
    sys.exit(main())
