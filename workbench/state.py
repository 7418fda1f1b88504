"""Session state and the cached per-stage calls of the workbench.

Session state keys (the one place they are documented; every page goes through here)
-----------------------------------------------------------------------------------
``image`` : ndarray
    The session's own photo (RGB uint8, full size). Every session keeps its own: two browsers
    never see each other's photo, points or parameters.
``image_key`` : str
    Content hash of ``image``, its key in the shared image store (:func:`image`) and in the
    caches.
``image_name`` : str
    What the image is called in captions and file names ("astronaut", "easy/003", an upload).
``image_source`` : str
    "default", "env", "gallery", "upload", "camera" or "crop".
``params`` : facegen.Params
    The parameters of every stage (the source of truth; the sliders mirror it). Starts as
    ``DEFAULT_PARAMS``: those of ``DEFAULT_MODE``, with ``warp.clamp`` on.
``mode`` : str
    "paper", "classic" or "robust": the sidebar's switch (widget ``w_mode``). Choosing a mode
    sets every parameter to that mode's (:func:`mode_params`); the reset buttons go back to
    the current mode's values.
``face_choice`` : int or None
    Which of the photo's candidate faces (``facegen.find_faces``, best first) is analysed:
    None for the best, an index, or a box ``(x0, y0, x1, y1)`` drawn or typed on the Input
    page. Part of every stage's cache key; forgotten with the image.
``points_override`` : facegen.FeaturePoints or None
    Points loaded from a file, taken from a synthetic face's truth, or edited by hand on the
    Points page; when set they replace the detected points for the deformation.
``points_origin`` : str
    Where ``points_override`` came from (shown on the Points and Expression pages).
``manual_points`` : dict name -> (x, y)
    Points placed by hand (a click on a picture of the points, or the Points table), in
    full-image coordinates. Applied on top of the detected (or loaded) points with
    ``source="manual"`` (``logic.merge_manual``) and kept when thresholds change; forgotten
    with the image or the face.
``manual_undo`` : list of dict
    The earlier states of ``manual_points`` (with ``points_override``/``points_origin``), for
    *Undo*; *Back to the detected points* pushes one too.
``fix_choice`` : dict page -> (point, zoom)
    On each page with a point picker, the point chosen to be placed by a click and the zoom
    (kept across page switches; the widgets ``fix.<page>.point``/``.zoom`` are primed from
    it).
``fix_click_done`` : int
    The time stamp of the last click applied (the click component repeats its last value on
    every rerun).
``expression`` : str
    The chosen preset ("none" or a name of ``facegen.EXPRESSIONS``; "happy" at first). A reset
    keeps the preset and sets the intensity to 0 and every displacement to 0; a new photo or
    face keeps the preset and its intensity.
``intensity`` : float
    The preset's intensity, 0..1 (``DEFAULT_INTENSITY`` at first; mirrored by the widget
    ``w.intensity``).
``displacements`` : dict name -> (dx, dy)
    Per-point extra displacements in pixels (mirrored by the widgets ``w.d.<name>.x/y``; the
    Expression page shows one organ's sliders at a time, chosen with ``w.organ``).
``truth_points`` : facegen.FeaturePoints
    The true points of the synthetic face chosen in the gallery (offered on the Input page).
``upload_done``, ``camera_done`` : str
    Key of the last uploaded / camera image already applied (so a later choice in the gallery
    or a crop is not undone by the upload widget that still holds the file).
``json_loaded`` : (name, size)
    The last parameters/points file loaded on the Input page (so it is applied once).
``gif`` : bytes or None
    The last animated GIF made on the Expression page (with ``gif_key``, what it was made of).
``server_ms`` : float
    How long the last page script took on the server, from its start to its timings table
    (shown in the timings expander, read by ``benchmarks/bench_workbench.py``).
``notice`` : (level, text) or None
    A message to show once on the next run (after a reset, a load or a crop).
``w.<stage>.<field>`` : widget keys
    The parameter widgets; primed from ``params`` whenever a page draws them, so they survive
    switching pages (Streamlit forgets the state of widgets not drawn on a run).

``session_key`` : str
    The random key of the session kept on the server for a reload (:func:`remember`,
    :func:`restore`), in the URL as the query parameter ``s``. A reload or a reconnect with
    it brings back the photo, face, points and parameters (:data:`KEPT`); a key the server
    no longer has (restarted, or evicted within the byte budget) opens the Input page with
    one line saying so.

``face_drag_done`` : int
    The time stamp of the last click or drag on the Input page's photo already applied.
``upload_pending`` : (name, bytes) or None
    An upload kept by the upload widget's callback (``ui.stash_upload``) until a page applies
    it (``ui.apply_pending_upload``, on whichever page runs next); ``upload_error`` : (name,
    message) or None, why the last one was refused; ``uploads_seen`` : set of str, the ids of
    the files this session sent that a widget handed over (one that none did, because the
    page was left while it was on its way, is applied on the next page).
``new_photo_params`` : str
    "keep" or "reset": what a new photo does to the thresholds tuned on the last one (the
    Input page's switch ``w_new_photo_params``; ``ui.new_photo``); ``params_kept`` : list of
    str or None, the ``stage.field`` values kept for the current photo.

Other widget keys: the sidebar's ``w_mode``; by page: Input ``upload``, ``camera``,
``json_upload``, ``use_truth``, ``more_faces``, ``pick_more``, ``pick.<face>``, ``reset_all``,
``face_drag`` (click a candidate or drag a box), ``face.<i>`` (analyse candidate i),
``all_faces`` (show every candidate), ``reset_kept``,
``face_best``, ``face_box.<x0|y0|x1|y1>``, ``face_box_use``; every analysis page
``reset.<stages>`` and ``compare.<page>`` (the same map with the paper's parameters,
``ui.compare_modes``), the point pages ``later.<page>`` (the stage's points beside the final
ones, ``ui.later_changes``), Skin ``rg_plot``; Points ``points_fig``, ``points_editor``;
Points, Eyes and brows, Mouth and nose ``fix.<page>.point``, ``.zoom``, ``.click``, ``.undo``,
``.reset`` (placing a point by a click, ``ui.point_picker``); Face region ``face_zoom``;
Triangles ``tri_zoom``; Expression
``w.expression``, ``w.intensity``, ``w.organ``, ``w.organ_corr``, ``w.d.<point>.x``/``y``,
``expr_zoom``, ``w.diff_gain`` (the difference map's amplification), ``expr_reset``,
``make_gif`` and its Transfer section (``transfer_ui.py``)
``tr_on``, ``tr_organ``, ``tr_place``, ``tr_scale``, ``tr_over``, ``tr_click``,
``tr_click_seen``, ``tr_xy``, ``tr_download``, and its triangles-beside-smooth section
(``ui_smooth.py``) ``w.smooth_cmp``; Triangles also ``tri_paper``, ``px_x``,
``px_y``, ``px_click``, ``px_click_seen`` (one pixel step by step); Export ``export_zip``;
Tuning ``tune.*`` (the sweep's settings and its last result ``tune.result``, each listed in
``app_pages/tuning.py``).

Caching
-------
Every picture the workbench keeps for its sessions (the photos by content key, each stage's
outcome, the views, the deformations, the sessions kept for a reload) is one entry of one
cache bounded in bytes (:func:`pictures`, ``bytecache.ByteLRU``; the budget is
``facegen workbench --cache-mb`` / ``FACEGEN_CACHE_MB``, :data:`DEFAULT_CACHE_MB` by
default). It is shared by every session's thread: one lock, each entry computed once however
many sessions ask for it at the same time; an entry evicted is computed again when asked for;
an outcome of an unexpected error is not kept. The small memos of points objects
(:class:`_Memo`) have a lock each.

Each analysis stage is one entry keyed on the image key, the
chosen face (``face_choice``), the stage name and the parameters of that stage and the
stages before it (``logic.stage_params``: a frozen Params, hashed by value, with the paper's
defaults for the later stages; see ``logic.STAGE_DEPS``): moving an eye slider reruns the eye
stage and what follows, never skin or cleanup. The start of the analysis (the candidate
faces and the working copy, ``facegen.analysis.start``) is an entry of its own, keyed on
``logic.START_DEPS`` (the face candidates read the skin, cleanup and face-region values, so
those sliders rerun it). Analyses are never mutated (facegen's stages return new ones sharing
arrays), so the cache hands out the same object without copying. ``generate`` results (and
refusals) are cached the same way on the image, the points, the deformation values and the
view (the Expression page deforms the picture it shows; the Export page the full photo).

Sizes: the analysis runs on the working copy (``a.work_image``, maps at its size; points,
face and trace in full-image coordinates, ``state.work`` gives the working analysis whose
face and info match the maps). Pages draw maps over the working copy and points over the
full photo, and send pictures at screen size only (``ui.DISPLAY_SIDE``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import gc
import hashlib
import importlib
import json
import os
import re
import secrets
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import bytecache
import logic
import numpy as np
import streamlit as st

import facegen
from facegen.analysis.pipeline import run_stage, start
from facegen.analysis.records import STAGES, Analysis
from facegen.errors import FaceGenError, FaceNotFoundError, FeatureNotFoundError, describe
from facegen.params import Params, WarpParams
from facegen.points import FeaturePoints

#: Stages whose failure stops everything after them (the feature stages do not).
BLOCKING = ("skin", "cleanup", "face", "maps")
#: What each stage is called on screen.
STAGE_TITLES = {"skin": "Skin", "cleanup": "Noise filtering", "face": "Face region",
                "maps": "Feature maps", "eyes": "Eyes", "brows": "Brows", "mouth": "Mouth",
                "nose": "Nose", "corrections": "Correction points"}
#: The modes of the sidebar's switch (``facegen.MODES``): the paper as printed and corrected,
#: the paper's rules with our departures, and the robust steps for the photos people bring.
MODES = {"paper": "Paper", "classic": "Classic", "robust": "Robust"}
#: The mode a session starts in: the library's (``Params()``).
DEFAULT_MODE = facegen.DEFAULT_MODE


def mode_params(mode: str) -> Params:
    """The parameters of a mode as the workbench uses them: ``facegen.params_for_mode`` with
    ``warp.clamp`` on, so that a slider shortens a displacement that would fold a triangle
    (the page says which) instead of refusing it; untick it on the Expression page to see
    the refusals."""
    return _mode_params(mode)


@functools.lru_cache(maxsize=8)
def _mode_params(mode: str) -> Params:
    return facegen.params_for_mode(mode).replace(warp={"clamp": True})


#: The parameters a session starts with (those of ``DEFAULT_MODE``).
DEFAULT_PARAMS = mode_params(DEFAULT_MODE)
#: The preset the Expression page opens with, and its intensity (the tables' displacement).
DEFAULT_EXPRESSION = "happy"
DEFAULT_INTENSITY = 1.0


@dataclass
class Outcome:
    """An analysis as far as it got, with the state of each stage.

    ``status[stage]`` is "ok", "failed" (the stage gave up; ``messages`` says why),
    "unavailable" (the stage's code is not in this build), "error" (an unexpected error) or
    "skipped" (an earlier stage it needs did not finish).
    """

    a: Analysis
    status: dict[str, str] = field(default_factory=dict)
    messages: dict[str, str] = field(default_factory=dict)

    def ok(self, stage: str) -> bool:
        return self.status.get(stage) == "ok"

    @property
    def blocked(self) -> bool:
        return any(self.status.get(s) not in (None, "ok") for s in BLOCKING)


# --- the pictures' cache ---------------------------------------------------------------------
#: The byte budget of everything the workbench keeps for its sessions (photos, analyses,
#: views, deformations, the sessions kept for a reload), in MB, when neither
#: ``facegen workbench --cache-mb`` nor ``FACEGEN_CACHE_MB`` says otherwise: a tenth of a
#: 24 GB machine's memory, a dozen full analyses of a 40 MP photo or hundreds of a phone's.
DEFAULT_CACHE_MB = 2048


def cache_budget_mb(environ=None) -> int:
    """The byte budget in MB: ``FACEGEN_CACHE_MB`` (a whole number >= 64; ``facegen
    workbench`` checks it and passes ``--cache-mb`` in it), else :data:`DEFAULT_CACHE_MB`."""
    environ = os.environ if environ is None else environ
    text = str(environ.get("FACEGEN_CACHE_MB", "")).strip()
    try:
        mb = int(text)
    except ValueError:
        return DEFAULT_CACHE_MB
    return mb if mb >= 64 else DEFAULT_CACHE_MB


_WARM_LOCK = threading.Lock()
#: The warm-up's outcome: None until it has run, then "done" or what it raised; "frozen":
#: how many objects it moved out of the garbage collector's sight (:func:`freeze_heap`).
WARM_UP: dict[str, str | int | None] = {"state": None, "frozen": None}
#: The libraries the pages import at their first visit: imported by the warm-up before it
#: freezes the heap, so that their objects are frozen too. Only libraries: with the
#: workbench's own modules (ui_smooth, transfer_ui), the click component and facegen.data in
#: the list too, imported from the warm-up's thread (outside a run), a session's first page
#: stalled for minutes (bench_load's first session alone: 437 s against 30 s; why, not found)
PAGE_MODULES = ("pandas", "pyarrow", "plotly.graph_objects", "PIL.PngImagePlugin",
                "PIL.JpegImagePlugin")


def freeze_heap() -> int:
    """Import :data:`PAGE_MODULES`, collect, and move every object the process holds now into
    the garbage collector's permanent generation (``gc.freeze``); returns how many.

    Streamlit collects the whole heap after every run (``runner.postScriptGC``, to give
    memory back promptly): with the workbench's modules loaded (numba, scipy, scikit-image,
    plotly, pandas: ~220,000 tracked objects) that took ~0.15 s of the server's CPU per run,
    two thirds of what a slider move cost it. The modules live as long as the process; frozen,
    a collection visits only what the sessions made since, and still frees their cycles.
    Called once, by the warm-up, before the sessions' objects pile up: an object frozen is
    never collected as part of a cycle (freed all the same when nothing refers to it)."""
    for name in PAGE_MODULES:
        try:
            importlib.import_module(name)
        except ImportError:     # an optional page's package: its page says so itself
            pass
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def warm_up() -> threading.Thread | None:
    """Load the compiled warp kernels (numba's, from its disk cache; compiled the first time)
    once per server process, in a background thread, while the first visitor looks at the
    Input page: the first generate in a fresh process took 0.6-2.6 s, the next ones tens of
    milliseconds, and the Expression page showed that first time as its "Warp time". Runs
    both warp modes on a small synthetic face, then :func:`freeze_heap`. Returns the thread
    the first time, else None. A failure is kept in :data:`WARM_UP` (the real call raises its
    own typed error)."""
    with _WARM_LOCK:
        if WARM_UP["state"] is not None:
            return None
        WARM_UP["state"] = "running"

    def run() -> None:
        try:
            from facegen.tools.warm import warm_kernels

            warm_kernels()
            WARM_UP["frozen"] = freeze_heap()
            WARM_UP["state"] = "done"
        except Exception as exc:  # a warm-up must never break the app
            WARM_UP["state"] = f"{type(exc).__name__}: {exc}"

    t = threading.Thread(target=run, name="facegen-warm-up", daemon=True)
    t.start()
    return t


#: An environment variable naming a file: when set, the server appends to it every
#: :data:`STATS_EVERY` seconds one JSON line of what the pictures' cache holds
#: (:func:`log_stats`), so that a load run can tell the cache filling from memory kept
#: elsewhere (``benchmarks/bench_load.py`` sets it).
STATS_ENV = "FACEGEN_STATS_LOG"
STATS_EVERY = 2.0
_STATS_LOCK = threading.Lock()
_STATS_THREAD: list[threading.Thread] = []
#: The script runs timed since the stats thread last wrote (:func:`note_run`)
_RUNS: list[dict] = []


def note_run(seconds: float, kind: str, environ=None) -> None:
    """Remember that a script run (``kind``: "app" for a whole run, "fragment" for a
    fragment's own rerun) took ``seconds`` on the server, for the stats log to write as a line
    ``{"t", "run_s", "kind"}``; nothing when :data:`STATS_ENV` is not set."""
    environ = os.environ if environ is None else environ
    if not environ.get(STATS_ENV):
        return
    with _STATS_LOCK:
        _RUNS.append({"t": time.monotonic(), "run_s": float(seconds), "kind": kind})
        del _RUNS[:-10_000]     # a log that stopped writing keeps the last 10,000


def stats_line(cache: bytecache.ByteLRU) -> dict:
    """One reading of ``cache`` (:meth:`bytecache.ByteLRU.stats`) with the time on the
    system's monotonic clock (the same clock in every process of the machine)."""
    return {"t": time.monotonic(), **cache.stats()}


def log_stats(cache: bytecache.ByteLRU | None = None, environ=None, every: float = STATS_EVERY,
              stop: threading.Event | None = None) -> threading.Thread | None:
    """When :data:`STATS_ENV` names a file, start (once per process) a daemon thread that
    appends :func:`stats_line` of ``cache`` (default: :func:`pictures`, looked up only then:
    app.py calls this on every run) to it every ``every`` seconds, after a line for
    each script run timed since (:func:`note_run`); returns the thread the first time, else
    None. A file that cannot be written stops the thread quietly (a log must never break
    the app); so does ``stop`` when set (the server's thread runs as long as the process)."""
    stop = threading.Event() if stop is None else stop
    environ = os.environ if environ is None else environ
    path = str(environ.get(STATS_ENV, "")).strip()
    if not path:
        return None
    with _STATS_LOCK:
        if _STATS_THREAD:
            return None
        cache = pictures() if cache is None else cache

        def run() -> None:
            try:
                with open(path, "a", encoding="utf-8") as f:
                    while not stop.is_set():
                        with _STATS_LOCK:
                            runs = _RUNS[:]
                            _RUNS.clear()
                        for r in runs:
                            f.write(json.dumps(r) + "\n")
                        f.write(json.dumps(stats_line(cache)) + "\n")
                        f.flush()
                        stop.wait(every)
            except OSError:
                pass

        t = threading.Thread(target=run, name="facegen-stats-log", daemon=True)
        _STATS_THREAD.append(t)
    t.start()
    return t


@st.cache_resource(show_spinner=False)
def pictures() -> bytecache.ByteLRU:
    """The one cache of every session's pictures, bounded in bytes (``bytecache.ByteLRU``,
    :func:`cache_budget_mb`): the photos by content key, each stage's outcome, the views,
    the deformations and the sessions kept for a reload. An entry evicted is computed again
    when a session asks for it."""
    return bytecache.ByteLRU(cache_budget_mb() * 2**20)


def register_image(rgb: np.ndarray, key: str | None = None) -> str:
    """Put an image in the shared store (within the byte budget) and return its key
    (``key`` when the caller knows it already: ``logic.image_key(rgb)``)."""
    key = logic.image_key(rgb) if key is None else key
    pictures().put(("image", key), rgb)
    return key


def _stored_image(key: str) -> np.ndarray:
    """The image with ``key`` for a cached computation: from the store, or the session's own
    photo when its key is ``key`` (put back in the store). Never another photo: a key nobody
    holds raises KeyError (which no cache keeps)."""
    rgb = pictures().get(("image", key))
    if rgb is not None:
        return rgb
    ss = st.session_state
    own = _own_image(ss) if ss.get("image_key") == key else None
    if own is None:
        raise KeyError(f"no photo with key {key} in this session or the store")
    register_image(own)
    return own


def _own_image(ss) -> np.ndarray | None:
    """The session's own photo: its pixels (``image``), or, for an upload, its file's bytes
    (``image_encoded``: the bytes and the pixel limit they were decoded with) decoded again,
    the same pixels as the first time; None when the session has neither."""
    own = ss.get("image")
    if own is None and ss.get("image_encoded"):
        data, max_pixels = ss["image_encoded"]
        own = facegen.load_image(data, max_pixels=max_pixels)
    return own


def image(key: str | None = None) -> np.ndarray:
    """The current image (or the one with ``key``), RGB uint8.

    The session holds its own image (``image``); the shared store only lets the cached
    stages find it by key. When other sessions' pictures pushed it out of the store, it is
    put back from the session: a session never loses its photo to another one. A key this
    session does not hold, and the store no longer has, gives the session's own photo."""
    ss = st.session_state
    if key is None:
        if "image_key" not in ss:
            init()
        key = ss["image_key"]
    try:
        return _stored_image(key)
    except KeyError:
        pass
    own = _own_image(ss)
    if own is None:
        set_image(_default_image()[0], "astronaut", "default")
        own = ss["image"]
    register_image(own)
    return own


def _default_image() -> tuple[np.ndarray, str, str, tuple[bytes, int] | None, str | None]:
    """A new session's photo: the file ``FACEGEN_IMAGE`` names, else the astronaut; its name,
    its source, for the file what :func:`set_image` takes as ``encoded`` (its bytes, read
    once and shared by every session: a class on the teacher's 12 MP photo holds one copy
    of its file and, in the cache, one of its pixels) and its key when known. A session
    after the first takes the file's pixels from the cache (by the key the first one found
    for that file, :data:`_FILE_KEYS`) instead of decoding it again."""
    path = os.environ.get("FACEGEN_IMAGE")
    if path:
        try:
            key = None
            try:
                ident = _file_ident(path)
                data = _read_file(*ident)
                with _FILE_KEYS_LOCK:
                    key = _FILE_KEYS.get(ident)
                rgb = pictures().get(("image", key)) if key else None
                if rgb is None:
                    rgb = facegen.load_image(data)
                    key = logic.image_key(rgb)
                    with _FILE_KEYS_LOCK:
                        _FILE_KEYS[ident] = key
                        while len(_FILE_KEYS) > 4:   # the oldest versions of the file
                            _FILE_KEYS.pop(next(iter(_FILE_KEYS)))
                encoded: tuple[bytes, int] | None = (data, facegen.io.DEFAULT_MAX_PIXELS)
            except (OSError, FaceGenError):
                rgb, encoded = facegen.load_image(path), None   # its error names the file
                key = None
            facegen.io.require_color(rgb)
            return rgb, os.path.basename(path), "env", encoded, key
        except FaceGenError as exc:
            st.session_state["notice"] = (
                "error", f"FACEGEN_IMAGE could not be opened ({exc}); showing the astronaut")
    return facegen.default_face(), "astronaut", "default", None, None


#: The content key (``logic.image_key``) of the pixels decoded from each version of the
#: ``FACEGEN_IMAGE`` file, by (path, mtime, size); shared by every session's thread.
_FILE_KEYS: dict[tuple[str, int, int], str] = {}
_FILE_KEYS_LOCK = threading.Lock()


def _file_ident(path: str) -> tuple[str, int, int]:
    """Which version of the file at ``path`` is there now: (absolute path, mtime, size)."""
    info = os.stat(path)
    return os.path.abspath(path), info.st_mtime_ns, info.st_size


@functools.lru_cache(maxsize=2)
def _read_file(path: str, mtime_ns: int, size: int) -> bytes:
    """The bytes of the file at ``path`` (:func:`_file_ident`), read again only when the file
    has changed."""
    with open(path, "rb") as fh:
        return fh.read()


def set_image(rgb: np.ndarray, name: str, source: str, *,
              points: FeaturePoints | None = None, origin: str = "",
              encoded: tuple[bytes, int] | None = None, key: str | None = None) -> None:
    """Make ``rgb`` the current image; forget hand-made points unless ``points`` is given.

    ``encoded``: the file's bytes ``rgb`` was decoded from and the ``max_pixels`` it was
    decoded with (an upload). The session then holds those instead of the pixels (a 40 MP
    JPEG is about 10 MB, its pixels 115 MB), the pictures' cache (within its byte budget)
    holds the pixels, and a session whose photo the cache evicted decodes it again
    (:func:`_own_image`). ``key``: ``logic.image_key(rgb)`` when the caller has it."""
    st.session_state["image"] = None if encoded is not None else rgb
    st.session_state["image_encoded"] = encoded
    st.session_state["image_key"] = register_image(rgb, key)
    st.session_state["image_name"] = name
    st.session_state["image_source"] = source
    st.session_state["points_override"] = points
    st.session_state["points_origin"] = origin
    st.session_state["manual_points"] = {}
    st.session_state["manual_undo"] = []
    st.session_state["face_choice"] = None
    reset_deformation(keep_expression=True)


def set_face(choice) -> None:
    """Analyse another face of the photo (an index, a box, or None for the best). The points
    placed by hand belong to the old face: they go (onto the undo stack)."""
    ss = st.session_state
    choice = None if choice is None else (
        int(choice) if isinstance(choice, (int, np.integer)) else
        tuple(float(v) for v in choice))
    if ss.get("face_choice") == choice:
        return
    ss["face_choice"] = choice
    if ss.get("manual_points"):
        set_manual({})
    reset_deformation(keep_expression=True)


def set_mode(mode: str) -> None:
    """Switch to a mode: every parameter becomes that mode's."""
    st.session_state["mode"] = mode
    set_params(mode_params(mode))

# --- the session kept for a reload -----------------------------------------------------------
#: The URL's query parameter that names the session kept on the server (a random key; it is
#: only ever looked up in :func:`pictures`, never made into a path or anything else).
SESSION_PARAM = "s"
_SESSION_KEY = re.compile(r"[A-Za-z0-9_-]{16,64}")
#: The session keys a reload brings back (with the photo itself).
KEPT = ("image", "image_encoded", "image_key", "image_name", "image_source", "face_choice",
        "points_override", "points_origin", "manual_points", "manual_undo", "truth_points",
        "mode", "params", "expression", "intensity", "displacements")
#: The one line a page shows when the URL names a session the server no longer has.
STALE_SESSION = ("This link's session is no longer on the server (the server restarted, or "
                 "dropped it to stay within its memory budget): starting again with the "
                 "astronaut.")


def _url_key() -> str | None:
    """The session key in the URL: None when there is none, "" when it is not one of ours."""
    try:
        text = st.query_params.get(SESSION_PARAM)
    except Exception:  # no Streamlit run (a test calling the functions directly)
        return None
    if text is None:
        return None
    return text if _SESSION_KEY.fullmatch(text) else ""


def session_key() -> str:
    """This session's key (in the URL as ``?s=...``), made when the session starts."""
    ss = st.session_state
    if "session_key" not in ss:
        init()
    return ss["session_key"]


def remember() -> None:
    """Keep this session's photo, face, points and parameters (:data:`KEPT`) on the server
    under its key, within the pictures' byte budget, for a reload or a reconnect to bring
    back (:func:`restore`). Cheap: the record holds the session's own objects, no copies,
    and its photo is counted once with the photo's entry in the store. Called at the start
    and the end of every run."""
    ss = st.session_state
    key = ss.get("session_key")
    if not key or "image_key" not in ss:
        return
    pictures().put(("session", key), {k: ss[k] for k in KEPT if k in ss})


def restore(key: str) -> bool:
    """Put back the session kept under ``key`` (:func:`remember`); False when the server has
    none (it restarted, or the record was evicted)."""
    rec = pictures().get(("session", key)) if key else None
    if rec is None or "image" not in rec:
        return False
    ss = st.session_state
    for k, v in rec.items():
        # lists and dicts are this session's own from now on (the undo stack grows in place)
        ss[k] = copy.copy(v) if isinstance(v, (list, dict)) else v
    ss.setdefault("image_encoded", None)
    ss["image_key"] = register_image(_own_image(ss))
    ss["session_key"] = key
    ss["notice"] = ("info", f"Restored this session from the server: {ss.get('image_name')}, "
                            "its face, points and parameters.")
    return True


def _keep_key_in_url() -> None:
    key = st.session_state.get("session_key")
    try:
        if key and st.query_params.get(SESSION_PARAM) != key:
            st.query_params[SESSION_PARAM] = key
    except Exception:  # no Streamlit run
        pass


def _new_session() -> None:
    """A session's first run: the one its URL names, or a new one (with one line saying so
    when the URL names a session the server no longer has, on the Input page)."""
    ss = st.session_state
    key = _url_key()
    if key and restore(key):
        return
    rgb, name, source, encoded, image_key = _default_image()
    ss["params"] = DEFAULT_PARAMS
    set_image(rgb, name, source, encoded=encoded, key=image_key)
    ss["session_key"] = secrets.token_urlsafe(18)
    if key is not None:
        ss["notice"] = ("warning", STALE_SESSION)
        _keep_key_in_url()
        remember()
        try:
            st.switch_page("app_pages/input.py")
        except st.errors.StreamlitAPIException:  # no such page here (a test's own script)
            pass


def init() -> None:
    """Fill in the defaults of every session key (called at the top of each page); on a
    session's first run, bring back the session its URL names (:func:`restore`)."""
    ss = st.session_state
    if "image_key" not in ss:
        _new_session()
    ss.setdefault("mode", DEFAULT_MODE)
    ss.setdefault("params", mode_params(ss["mode"]))
    ss.setdefault("face_choice", None)
    ss.setdefault("points_override", None)
    ss.setdefault("points_origin", "")
    ss.setdefault("manual_points", {})
    ss.setdefault("manual_undo", [])
    ss.setdefault("expression", DEFAULT_EXPRESSION)
    ss.setdefault("intensity", DEFAULT_INTENSITY)
    ss.setdefault("displacements", {})
    ss.setdefault("gif", None)
    ss.setdefault("gif_key", None)
    ss.setdefault("notice", None)
    if "session_key" not in ss:
        ss["session_key"] = secrets.token_urlsafe(18)
    _keep_key_in_url()
    remember()


def params() -> Params:
    if "params" not in st.session_state:
        init()
    return st.session_state["params"]


def set_param(stage: str, name: str, value: Any) -> None:
    st.session_state["params"] = params().replace(**{stage: {name: value}})


def set_params(p: Params) -> None:
    """Replace every parameter and re-prime the widgets from it."""
    st.session_state["params"] = p
    forget_widgets("w.")


def forget_widgets(prefix: str) -> None:
    for k in [k for k in st.session_state if isinstance(k, str) and k.startswith(prefix)]:
        del st.session_state[k]


def reset_deformation(*, keep_expression: bool = False) -> None:
    """Every per-point displacement to 0 and, unless ``keep_expression`` (a new photo or face
    keeps the chosen preset and intensity), the intensity to 0: the result is the photo."""
    st.session_state.setdefault("expression", DEFAULT_EXPRESSION)
    st.session_state.setdefault("intensity", DEFAULT_INTENSITY)
    if not keep_expression:
        st.session_state["intensity"] = 0.0
        forget_widgets("w.intensity")
    st.session_state["displacements"] = {}
    st.session_state["gif"] = None
    st.session_state["gif_key"] = None
    forget_widgets("w.d.")


# --- the cached stages -----------------------------------------------------------------------
def _no_error(o: Outcome) -> bool:
    """Keep an outcome unless a stage hit an unexpected error (which may be of this session's
    moment only, e.g. memory, and must not be handed to another session)."""
    return "error" not in o.status.values()


@bytecache.cached(lambda: pictures(), "start", keep=_no_error)
def _start(image_key: str, face, p: Params) -> Outcome:
    """The start of an analysis: the candidate faces and the working copy around the chosen
    one (``facegen.analysis.start``), cached on the image, the face and what it reads
    (``p``: ``logic.stage_params(params, "start")``, frozen and hashed by value)."""
    try:
        return Outcome(start(_stored_image(image_key), p, face=face))
    except FaceGenError as exc:  # e.g. a grayscale photo: nothing can run
        rgb = _stored_image(image_key)
        return Outcome(Analysis(image=rgb, params=p), {"skin": "failed"},
                       {"skin": describe(exc, sentence=True)})


@bytecache.cached(lambda: pictures(), "stage", keep=_no_error)
def _stage(image_key: str, stage: str, p: Params, face=None) -> Outcome:
    """Run ``stage`` on the cached result of the stage before it (cache key: the arguments;
    ``p`` is ``logic.stage_params(params, stage)``: the values of this stage and the ones
    before it, the paper's defaults elsewhere, frozen and hashed by value)."""
    i = STAGES.index(stage)
    if i == 0:
        prev = _start(image_key, face, logic.stage_params(p, "start"))
        if prev.status:
            return prev
    else:
        before = STAGES[i - 1]
        prev = _stage(image_key, before, logic.stage_params(p, before), face)
    out = Outcome(prev.a, dict(prev.status), dict(prev.messages))
    if prev.blocked:
        first = next(s for s in BLOCKING if prev.status.get(s) not in (None, "ok"))
        out.status[stage] = "skipped"
        out.messages[stage] = f"needs the {STAGE_TITLES[first].lower()} stage, which did not finish"
        return out
    try:
        out.a = run_stage(prev.a, stage, p)
        out.status[stage] = "ok"
    except FeatureNotFoundError as exc:
        a = exc.partial if exc.partial is not None else prev.a.copy()
        exc.partial = None
        a.errors.append(exc)
        a.done = a.done + (stage,)
        out.a, out.status[stage], out.messages[stage] = a, "failed", describe(exc, sentence=True)
    except FaceNotFoundError as exc:
        a = exc.partial if exc.partial is not None else prev.a.copy()
        exc.partial = None
        out.a, out.status[stage], out.messages[stage] = a, "failed", describe(exc, sentence=True)
    except (ImportError, NotImplementedError) as exc:
        out.status[stage] = "unavailable"
        out.messages[stage] = (f"The {STAGE_TITLES[stage].lower()} stage is not available in "
                               f"this build yet ({describe(exc)}).")
    except FaceGenError as exc:
        out.status[stage], out.messages[stage] = "failed", describe(exc, sentence=True)
    except Exception as exc:  # a bug in a stage must not take the page down
        out.status[stage] = "error"
        out.messages[stage] = describe(exc, sentence=True)
    return out


def outcome(stage: str = "corrections", p: Params | None = None) -> Outcome:
    """The analysis of the current image and face up to ``stage`` with the current
    parameters (or ``p``: e.g. the paper's, for a comparison)."""
    cur = params()  # initialises the session when a page is opened first
    p = cur if p is None else p
    ss = st.session_state
    face = ss.get("face_choice")
    o = _stage(ss["image_key"], stage, logic.stage_params(p, stage), face)
    if isinstance(face, int) and o.status.get("skin") == "failed" and \
            "candidate face" in o.messages.get("skin", ""):
        # the chosen face is gone (a threshold changed the candidates): the best one
        ss["face_choice"] = None
        ss["notice"] = ("info", f"Face {face + 1} is no longer among the candidates; "
                                "analysing the best one.")
        o = _stage(ss["image_key"], stage, logic.stage_params(p, stage), None)
    return o


def work(o: Outcome) -> Analysis:
    """The working analysis of ``o``: its ``image`` is the working copy the maps align with
    (``o.a.work_image``), and its face, points and info are in the maps' coordinates. Pages
    draw maps over this; points in full-image coordinates go over the full photo."""
    w = getattr(o.a, "work", None)
    return o.a if w is None else w


def base_points(o: Outcome | None = None) -> tuple[FeaturePoints, str]:
    """The points before the hand-placed ones: loaded (``points_override``) or detected."""
    override = st.session_state.get("points_override")
    if override is not None:
        pts = override
        if pts.missing(facegen.CORRECTION_POINTS):
            pts = pts.with_corrections(overwrite=False)
        return pts, st.session_state.get("points_origin") or "loaded"
    o = o or outcome("corrections")
    return o.a.points, "detected"


class _Memo:
    """A small memo of values made from immutable objects (points), keyed on the object's
    identity and keeping the object (so that its id cannot be reused while remembered); at
    most ``size`` entries, oldest out; shared by every session's thread, hence one lock."""

    def __init__(self, size: int = 16):
        self.size = size
        self._lock = threading.Lock()
        self._data: OrderedDict = OrderedDict()

    def get(self, key, obj):
        """The value remembered for ``key`` when it was made from ``obj`` itself, else None."""
        with self._lock:
            hit = self._data.get(key)
            if hit is None or hit[0] is not obj:
                return None
            self._data.move_to_end(key)
            return hit[1]

    def put(self, key, obj, value) -> None:
        with self._lock:
            self._data[key] = (obj, value)
            self._data.move_to_end(key)
            while len(self._data) > self.size:
                self._data.popitem(last=False)

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)


_MERGED = _Memo(16)


def points(o: Outcome | None = None) -> tuple[FeaturePoints, str]:
    """The points the deformation uses and where they came from (with Table 1 corrections):
    :func:`base_points` with the hand-placed ones (``manual_points``) on top."""
    base, origin = base_points(o)
    manual = st.session_state.get("manual_points") or {}
    if not manual:
        return base, origin
    # the same merged object while neither changes (the warp's cache key is its JSON)
    key = (id(base), tuple(sorted(manual.items())))
    merged = _MERGED.get(key, base)
    if merged is None:
        merged = logic.merge_manual(base, manual)
        _MERGED.put(key, base, merged)
    return merged, f"{origin} + {len(manual)} placed by hand"


def _points_state() -> tuple:
    ss = st.session_state
    return (dict(ss.get("manual_points") or {}), ss.get("points_override"),
            ss.get("points_origin", ""))


def set_manual(manual: dict[str, tuple[float, float]]) -> None:
    """Replace the hand-placed points (the old state goes on the undo stack)."""
    ss = st.session_state
    ss.setdefault("manual_undo", []).append(_points_state())
    del ss["manual_undo"][:-50]
    ss["manual_points"] = {n: (float(x), float(y)) for n, (x, y) in manual.items()}
    ss.pop("points_editor", None)


def place_point(name: str, xy: tuple[float, float]) -> None:
    """Put ``name`` at ``xy`` (full-image coordinates) by hand."""
    set_manual({**(st.session_state.get("manual_points") or {}), name: xy})


def undo_points() -> bool:
    """Go back one step of the hand edits (or of a reset); False when there is none."""
    ss = st.session_state
    stack = ss.get("manual_undo") or []
    if not stack:
        return False
    manual, override, origin = stack.pop()
    ss["manual_points"], ss["points_override"], ss["points_origin"] = manual, override, origin
    ss.pop("points_editor", None)
    return True


def reset_points() -> None:
    """Back to the detected points: no hand-placed points, no loaded ones (undoable)."""
    ss = st.session_state
    ss.setdefault("manual_undo", []).append(_points_state())
    ss["manual_points"] = {}
    ss["points_override"] = None
    ss["points_origin"] = ""
    ss.pop("points_editor", None)


# --- the deformation -------------------------------------------------------------------------
@bytecache.cached(lambda: pictures(), "generate")
def _generate(image_key: str, points_json: str, expression: str, intensity: float,
              disp: tuple, warp: WarpParams, view: tuple | None = None):
    """``facegen.generate`` on the image, or with ``view = (box, scale)`` on that view of it
    (the crop at screen size the Expression page shows). ``warp``: the (frozen, hashable)
    WarpParams, with the paper's defaults for every other stage (the warp reads none)."""
    p = Params(warp=warp)
    pts = FeaturePoints.from_json(points_json)
    img = _stored_image(image_key) if view is None else _view_rgb(image_key, *view)
    t0 = time.perf_counter()
    try:
        r = facegen.generate(img, pts,
                             expression=None if expression == "none" else expression,
                             intensity=float(intensity), displacements=dict(disp), params=p)
    except FaceGenError as exc:  # a refusal is cached too: the same move is not tried again
        return exc, time.perf_counter() - t0
    return r, time.perf_counter() - t0


@bytecache.cached(lambda: pictures(), "view")
def _view_rgb(image_key: str, box: tuple, scale: float, sharp: bool = False) -> np.ndarray:
    return logic.render_view(_stored_image(image_key), logic.View(box, scale), sharp=sharp)


def view_rgb(view: logic.View, *, sharp: bool = False) -> np.ndarray:
    """The current image's ``view`` (its crop at the view's scale; ``logic.render_view``),
    made once per view: on a 12 MP photo the crop of the face alone is a megapixel or two."""
    return _view_rgb(st.session_state["image_key"], tuple(int(v) for v in view.box),
                     float(view.scale), bool(sharp))


_VIEW_POINTS = _Memo(16)


def _points_in_view(pts: FeaturePoints, view: logic.View) -> FeaturePoints:
    """``pts`` in the pixels of ``view`` (the same object while neither changes)."""
    key = (id(pts), view)
    hit = _VIEW_POINTS.get(key, pts)
    if hit is not None:
        return hit
    x0, y0 = view.box[:2]
    s = float(view.scale)
    w = round((view.box[2] - x0) * s)
    h = round((view.box[3] - y0) * s)
    moved = pts.mapped(lambda q: ((q[0] - x0 + 0.5) * s - 0.5, (q[1] - y0 + 0.5) * s - 0.5),
                       image={"width": w, "height": h})
    _VIEW_POINTS.put(key, pts, moved)
    return moved


@bytecache.cached(lambda: pictures(), "screen")
def _screen_copy(image_key: str, side: int) -> np.ndarray:
    return logic.fit_width(_stored_image(image_key), side)


def screen_copy(side: int = 900) -> tuple[np.ndarray, logic.View]:
    """The whole current photo at screen size (longer side ``side``; made once per image:
    area-averaging a 12 MP photo takes tens of ms) and the view it is of."""
    small = _screen_copy(st.session_state["image_key"], int(side))
    h, w = image().shape[:2]
    return small, logic.View((0, 0, w, h), small.shape[1] / w)


@bytecache.cached(lambda: pictures(), "encoded")
def _view_encoded(image_key: str, box: tuple, scale: float, side: int) -> tuple[bytes, str]:
    return logic.encode_for_screen(
        logic.render_view(_stored_image(image_key), logic.View(box, scale)), side=side)


def rg_cloud(r: np.ndarray, g: np.ndarray, colors: np.ndarray) -> logic.Cloud:
    """The Skin page's r-g dots as one picture (``logic.rg_cloud``), drawn and encoded once
    per sample (keyed by the sample's own bytes: the same photo, face region and sample give
    the same picture, whoever asks), in the pictures' byte budget."""
    h = hashlib.blake2b(digest_size=16)
    for a in (r, g, colors):
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return pictures().get_or_compute(("rg_cloud", h.hexdigest()),
                                     lambda: logic.rg_cloud(r, g, colors))


def view_encoded(view: logic.View, side: int = logic.DISPLAY_SIDE) -> tuple[bytes, str]:
    """The current image's ``view`` as shown by ``ui.show`` (its ``(bytes, format)``), made
    once per image and view: the "before" of the Expression page does not change when a
    deformation slider moves, so it is neither cropped nor encoded again."""
    return _view_encoded(st.session_state["image_key"], tuple(int(v) for v in view.box),
                         float(view.scale), int(side))


def generate(pts: FeaturePoints, expression: str, intensity: float,
             displacements: dict[str, tuple[float, float]], view: logic.View | None = None,
             warp: dict | None = None):
    """``facegen.generate`` on the current image at full resolution, cached. Returns
    (result, seconds). ``warp``: WarpParams fields that replace the session's for this call
    (the Triangles page asks for the paper's organ triangles, ``{"fade": 0.0}``).

    With ``view``: on that view of the image instead (its crop at screen size, the points and
    the per-point displacements scaled into it): the picture the Expression page shows, as
    quick on a 40 MP photo as on a small one, and the same as the full-resolution result
    scaled to the screen (the presets are in units of the organs' own sizes; a mean
    difference of a few hundredths of a grey level, measured). The full-resolution result is
    what the Export page saves."""
    disp = logic.nonzero_displacements(displacements)
    key_view = None
    if view is not None:
        s = float(view.scale)
        pts = _points_in_view(pts, view)
        disp = {n: (dx * s, dy * s) for n, (dx, dy) in disp.items()}
        key_view = (tuple(int(v) for v in view.box), s)
    disp = tuple(sorted(disp.items()))
    wp = params().warp if not warp else dataclasses.replace(params().warp, **warp)
    r, seconds = _generate(st.session_state["image_key"], points_json(pts), expression,
                           round(float(intensity), 4), disp, wp, key_view)
    if isinstance(r, BaseException):  # a copy: the cached one may be raised in another thread
        raise copy.copy(r).with_traceback(None)
    return r, seconds


_POINTS_JSON = _Memo(16)


def points_json(pts: FeaturePoints) -> str:
    """``pts.to_json(indent=None)``, made once per points object (FeaturePoints never change;
    the cached analyses and the session hand out the same objects on every rerun). The memo
    keeps the object itself so that its id cannot be reused while remembered."""
    text = _POINTS_JSON.get(id(pts), pts)
    if text is None:
        text = pts.to_json(indent=None)
        _POINTS_JSON.put(id(pts), pts, text)
    return text


@st.cache_resource(show_spinner=False)
def _worker():
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(max_workers=1, thread_name_prefix="facegen-encode")


def in_background(fn, *args, **kw):
    """Run ``fn`` (pure numpy/OpenCV work that draws nothing) on a worker thread; returns a
    future. OpenCV releases the GIL, so the page can compute something else meanwhile."""
    return _worker().submit(fn, *args, **kw)
