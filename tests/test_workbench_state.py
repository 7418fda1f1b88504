"""The workbench's shared state: the pictures' cache bounded in bytes (workbench/bytecache.py),
its use by every session at once (many threads), the session kept for a reload
(``state.remember``/``restore``, the ``?s=`` key), and ``facegen workbench``'s serving
settings and signals (a real subprocess)."""

from __future__ import annotations

import argparse
import gc
import os
import random
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "workbench"))

import bytecache  # noqa: E402
from bytecache import ByteLRU, sizeof  # noqa: E402

MB = 2**20


def _arr(mb: float, fill: int = 0) -> np.ndarray:
    return np.full(int(mb * MB), fill, np.uint8)


# --- the cache alone -------------------------------------------------------------------------
def test_sizeof_counts_arrays_bytes_and_strings_once_through_containers_and_objects():
    a = _arr(1)
    view = a[: MB // 2]

    class Holder:
        def __init__(self):
            self.maps = {"x": a, "y": view}
            self.png = b"z" * 1000

    assert sizeof(a) == MB
    assert sizeof(view) == MB               # a view holds its whole base
    assert sizeof((a, view, [a])) == MB      # once however often it is reached
    assert sizeof(Holder()) == MB + 1000 + 2  # + the keys "x", "y"
    assert sizeof(np.zeros((0,))) == 0


def test_the_budget_holds_and_the_least_recently_used_goes_first():
    c = ByteLRU(10 * MB)
    for i in range(6):
        assert c.put(i, _arr(3, i))
    assert c.nbytes <= 10 * MB
    assert c.keys() == [3, 4, 5]
    assert c.evictions == 3
    assert c.get(3)[0] == 3                 # used: now the most recent
    c.put(6, _arr(3))
    assert c.keys() == [5, 3, 6]
    assert c.get(4) is None                 # evicted: a miss, the caller recomputes


def test_a_buffer_shared_by_entries_is_counted_once_and_freed_with_the_last():
    c = ByteLRU(100 * MB)
    photo = _arr(20)
    c.put("photo", photo)
    c.put("stage1", {"image": photo, "mask": _arr(1)})
    c.put("stage2", {"image": photo, "mask": _arr(1), "view": photo[:10]})
    extra = 3 * bytecache._MIN_ENTRY_BYTES
    assert c.nbytes == 22 * MB + extra + sizeof(["image", "mask", "view"])
    c.pop("photo")
    c.pop("stage1")
    assert c.nbytes >= 21 * MB              # stage2 still holds the photo
    c.pop("stage2")
    assert c.nbytes == 0


def test_a_value_larger_than_the_budget_is_returned_but_not_kept():
    c = ByteLRU(5 * MB)
    c.put("small", _arr(1))
    big = _arr(8)
    assert c.put("big", big) is False
    assert "big" not in c and "small" in c
    assert c.get_or_compute("big2", lambda: big) is big
    assert "big2" not in c


def test_replacing_a_key_does_not_count_it_twice():
    c = ByteLRU(10 * MB)
    for _ in range(5):
        c.put("k", _arr(4))
    assert len(c) == 1 and 4 * MB <= c.nbytes < 5 * MB


def test_resize_evicts_down_to_the_new_budget():
    c = ByteLRU(20 * MB)
    for i in range(5):
        c.put(i, _arr(3))
    c.resize(7 * MB)
    assert c.nbytes <= 7 * MB and c.keys() == [3, 4]
    with pytest.raises(ValueError):
        ByteLRU(0)


def test_concurrent_askers_of_one_key_compute_it_once_and_share_the_value():
    c = ByteLRU(100 * MB)
    calls = []
    gate = threading.Event()

    def compute():
        calls.append(threading.get_ident())
        gate.wait(5)
        return _arr(1)

    out = [None] * 16
    def ask(i):
        out[i] = c.get_or_compute("k", compute)

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(16)]
    for t in threads:
        t.start()
    time.sleep(0.2)
    gate.set()
    for t in threads:
        t.join(10)
    assert len(calls) == 1
    assert all(o is out[0] for o in out)


def test_a_computation_that_raises_is_not_kept_and_reaches_its_own_caller_only():
    c = ByteLRU(100 * MB)
    started = threading.Event()
    release = threading.Event()
    results: dict[str, object] = {}

    def failing():
        started.set()
        release.wait(5)
        raise MemoryError("this session's moment")

    def first():
        try:
            c.get_or_compute("k", failing)
        except MemoryError as exc:
            results["first"] = exc

    def second():  # asks while the first computes: must not get the first one's error
        started.wait(5)
        results["second"] = c.get_or_compute("k", lambda: "fine")

    t1, t2 = threading.Thread(target=first), threading.Thread(target=second)
    t1.start()
    t2.start()
    time.sleep(0.2)
    release.set()
    t1.join(10)
    t2.join(10)
    assert isinstance(results["first"], MemoryError)
    assert results["second"] == "fine"
    assert c.get("k") == "fine"
    assert not c._inflight                  # nothing left behind


def test_keep_false_returns_without_keeping():
    c = ByteLRU(MB)
    assert c.get_or_compute("k", lambda: "error", keep=lambda v: v != "error") == "error"
    assert "k" not in c
    assert c.get_or_compute("k", lambda: "ok", keep=lambda v: v != "error") == "ok"
    assert "k" in c


def test_many_threads_at_once_keep_the_books_right():
    """32 threads put, get, compute and pop entries of random sizes, some sharing buffers;
    no exception, the budget holds throughout, and the count of bytes is the true one."""
    budget = 40 * MB
    c = ByteLRU(budget)
    shared = [_arr(2, i) for i in range(4)]
    errors: list[BaseException] = []
    over: list[int] = []

    def worker(seed: int):
        rng = random.Random(seed)
        try:
            for _ in range(300):
                k = rng.randrange(40)
                r = rng.random()
                if r < 0.35:
                    c.put(k, {"own": _arr(rng.uniform(0.01, 3)), "shared": rng.choice(shared)})
                elif r < 0.7:
                    v = c.get_or_compute(("c", k), lambda: (_arr(rng.uniform(0.01, 2)),
                                                            rng.choice(shared)))
                    assert isinstance(v, tuple)
                elif r < 0.9:
                    v = c.get(k)
                    assert v is None or isinstance(v, dict)
                else:
                    c.pop(k)
                if c.nbytes > budget:
                    over.append(c.nbytes)
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(s,)) for s in range(32)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors, errors[:3]
    assert not over
    found: dict = {}
    entries = [c._data[k] for k in c.keys()]
    for e in entries:
        found.update(bytecache.buffers(e.value))
    want = sum(n for _, n in found.values()) + len(entries) * bytecache._MIN_ENTRY_BYTES
    assert c.nbytes == want
    assert not c._inflight


# --- the workbench's state -------------------------------------------------------------------
st = pytest.importorskip("streamlit")


def test_the_memos_of_points_hold_under_many_threads():
    import state

    memo = state._Memo(8)
    objs = [object() for _ in range(50)]
    errors = []

    def worker(seed):
        rng = random.Random(seed)
        try:
            for _ in range(2000):
                o = rng.choice(objs)
                v = memo.get(id(o), o)
                if v is None:
                    memo.put(id(o), o, ("value", id(o)))
                else:
                    assert v == ("value", id(o))
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(s,)) for s in range(16)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors, errors[:3]
    assert len(memo) <= 8


def test_the_budget_comes_from_the_environment_and_agrees_with_the_command():
    import state

    from facegen.commands import workbench as command

    assert state.DEFAULT_CACHE_MB == command.DEFAULT_CACHE_MB
    assert state.cache_budget_mb({}) == state.DEFAULT_CACHE_MB
    assert state.cache_budget_mb({"FACEGEN_CACHE_MB": "300"}) == 300
    assert state.cache_budget_mb({"FACEGEN_CACHE_MB": "lots"}) == state.DEFAULT_CACHE_MB
    assert command.resolve_cache_mb(None, {}) == command.DEFAULT_CACHE_MB
    assert command.resolve_cache_mb(None, {"FACEGEN_CACHE_MB": "512"}) == 512
    assert command.resolve_cache_mb(700, {"FACEGEN_CACHE_MB": "512"}) == 700
    from facegen.errors import FaceGenError

    with pytest.raises(FaceGenError, match="FACEGEN_CACHE_MB"):
        command.resolve_cache_mb(None, {"FACEGEN_CACHE_MB": "lots"})
    with pytest.raises(FaceGenError, match="at least"):
        command.resolve_cache_mb(10, {})


from streamlit.testing.v1 import AppTest  # noqa: E402

APP = REPO / "workbench" / "app.py"


def _open(name: str, query: dict | None = None) -> AppTest:
    at = AppTest.from_file(str(APP), default_timeout=180)
    for k, v in (query or {}).items():
        at.query_params[k] = v
    at.switch_page(f"app_pages/{name}.py")
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def _notices(at: AppTest) -> list[str]:
    return [m.value for m in (*at.info, *at.warning, *at.error)]


def _page_text(at: AppTest) -> list[str]:
    return _notices(at) + [m.value for m in at.markdown] + [c.value for c in at.caption]


def test_a_session_whose_pictures_were_evicted_recomputes_them_and_gets_the_same():
    import state

    at = _open("points")
    pts = at.session_state["points_override"], dict(at.session_state["manual_points"])
    first = state.pictures().stats()
    assert first["entries"] > 0 and first["bytes"] > 0
    at.switch_page("app_pages/expression.py").run()
    assert not at.exception
    shown = [m.value for m in at.markdown]
    state.pictures().clear()                 # every picture of every session gone
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    assert [m.value for m in at.markdown] == shown
    assert (at.session_state["points_override"], at.session_state["manual_points"]) == pts
    assert state.pictures().stats()["entries"] > 0


def test_an_upload_is_held_as_its_file_and_decoded_again_when_the_cache_drops_its_pixels():
    import cv2
    import state

    a = _open("points")
    face = state.facegen.default_face()[40:400, 60:420]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(face[..., ::-1]))
    data = buf.tobytes()
    a.session_state["upload_pending"] = ("mine.png", data)
    a.run()                                       # the page applies the upload
    assert not a.exception, [e.value for e in a.exception]
    ss = a.session_state
    key = ss["image_key"]
    assert key == state.logic.image_key(face) and ss["image_name"] == "mine"
    # the session holds the file (a few hundred kB here), not its pixels
    assert ss["image"] is None and ss["image_encoded"][0] == data
    shown = [m.value for m in a.markdown]
    points = ss["points_override"], a.session_state["manual_points"]
    state.pictures().clear()                      # every session's pixels gone
    a.run()
    assert not a.exception, [e.value for e in a.exception]
    assert [m.value for m in a.markdown] == shown
    assert np.array_equal(state.pictures().get(("image", key)), face)   # decoded again
    assert (a.session_state["points_override"], a.session_state["manual_points"]) == points
    # a reload gets it back from the session's record: the file again, not the pixels
    a.run()
    b = _open("points", {state.SESSION_PARAM: a.session_state["session_key"]})
    assert b.session_state["image_key"] == key and b.session_state["image"] is None
    assert b.session_state["image_encoded"][0] == data
    state.pictures().pop(("image", key))
    b.run()
    assert not b.exception, [e.value for e in b.exception]
    assert np.array_equal(state.pictures().get(("image", key)), face)


def test_the_photo_the_server_was_started_with_is_one_file_for_every_session(tmp_path,
                                                                             monkeypatch):
    import cv2
    import state

    face = state.facegen.default_face()[20:380, 40:400]
    path = tmp_path / "class photo.png"
    cv2.imwrite(str(path), np.ascontiguousarray(face[..., ::-1]))
    monkeypatch.setenv("FACEGEN_IMAGE", str(path))
    monkeypatch.setattr(state, "_FILE_KEYS", {})
    decoded = []
    real_load = state.facegen.load_image

    def load(src, *a, **kw):
        decoded.append(src if isinstance(src, bytes) else None)
        return real_load(src, *a, **kw)

    monkeypatch.setattr(state.facegen, "load_image", load)
    a = _open("points")
    assert decoded == [path.read_bytes()]
    b = _open("points")
    assert len(decoded) == 1            # the second session took the pixels from the cache
    for at in (a, b):
        assert at.session_state["image_name"] == "class photo.png"
        assert at.session_state["image"] is None          # no session holds its own pixels
    assert a.session_state["image_encoded"][0] is b.session_state["image_encoded"][0]
    assert a.session_state["image_encoded"][0] == path.read_bytes()
    key = a.session_state["image_key"]
    assert key == b.session_state["image_key"] == state.logic.image_key(face)
    state.pictures().clear()
    b.run()
    assert not b.exception, [e.value for e in b.exception]
    assert np.array_equal(state.pictures().get(("image", key)), face)
    state.pictures().clear()            # evicted: the next new session decodes the file again
    assert _open("points").session_state["image_key"] == key and len(decoded) == 3
    # a changed file is read again for the next session
    cv2.imwrite(str(path), np.ascontiguousarray(face[::-1, :, ::-1]))
    os.utime(path, ns=(1, 1))
    c = _open("points")
    assert c.session_state["image_key"] == state.logic.image_key(face[::-1])


def test_a_reload_with_the_session_key_brings_back_photo_face_points_and_parameters():
    import state

    a = _open("input")
    key = a.session_state["session_key"]
    assert a.query_params[state.SESSION_PARAM] == [key] or \
        a.query_params[state.SESSION_PARAM] == key
    rng = np.random.default_rng(3)
    photo = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    a.session_state["image"] = photo
    a.session_state["image_key"] = state.logic.image_key(photo)
    a.session_state["image_name"] = "mine"
    a.session_state["manual_points"] = {"mouth_r_corner": (11.0, 22.0)}
    a.session_state["face_choice"] = (1.0, 2.0, 90.0, 100.0)
    a.session_state["params"] = a.session_state["params"].replace(skin={"white_radius": 0.05})
    a.session_state["intensity"] = 0.7
    a.run()                                  # the run's end remembers it
    b = _open("input", {state.SESSION_PARAM: key})   # a new session (a reload) with the key
    ss = b.session_state
    assert ss["session_key"] == key
    assert ss["image_name"] == "mine"
    assert np.array_equal(ss["image"], photo)
    assert ss["manual_points"] == {"mouth_r_corner": (11.0, 22.0)}
    assert ss["face_choice"] == (1.0, 2.0, 90.0, 100.0)
    assert ss["params"].skin.white_radius == 0.05
    assert ss["intensity"] == 0.7
    # its own objects: an edit in one does not reach the other
    ss["manual_undo"].append("x")
    assert "x" not in a.session_state["manual_undo"]


@pytest.mark.parametrize("key", ["A" * 24, "../../etc/passwd", ""])
def test_a_stale_or_foreign_key_falls_back_to_the_input_page_with_one_line(key):
    import state

    at = _open("expression", {state.SESSION_PARAM: key})
    assert at.session_state["image_name"] == "astronaut"
    notes = _notices(at)
    assert any("no longer on the server" in n for n in notes), notes
    assert [t.value for t in at.title] == ["Input"]
    new = at.session_state["session_key"]
    assert new != key and state._SESSION_KEY.fullmatch(new)


def test_an_unexpected_error_in_one_session_is_not_kept_for_another(monkeypatch):
    """A stage that raises an unexpected error shows it in its own session only: the outcome
    is not cached, so the next session (the same photo and parameters) runs it again."""
    import state

    import facegen.analysis.pipeline as pipeline

    real = state.run_stage
    boom = {"on": True}

    def flaky(a, stage, p):
        if boom["on"] and stage == "eyes":
            raise RuntimeError("only this once")
        return real(a, stage, p)

    state.pictures().clear()
    monkeypatch.setattr(state, "run_stage", flaky)
    a = _open("eyes")
    assert any("only this once" in n.lower() for n in _page_text(a)), _page_text(a)
    boom["on"] = False
    b = _open("eyes")
    assert not any("only this once" in n.lower() for n in _page_text(b))
    assert pipeline.run_stage is real


# --- facegen workbench: serving settings and signals -------------------------------------------
def test_the_workbench_serves_this_machine_only_unless_told(capsys):
    from facegen.commands import workbench as command

    ns = argparse.Namespace(image=None, port=8599, host=None, cache_mb=None)
    cmd, env = command.command(ns, {})
    flag = {a: cmd[i + 1] for i, a in enumerate(cmd[:-1]) if a.startswith("--")}
    assert flag["--server.address"] == "127.0.0.1"
    assert flag["--server.enableXsrfProtection"] == "true"
    assert env["FACEGEN_CACHE_MB"] == str(command.DEFAULT_CACHE_MB)
    ns = argparse.Namespace(image=None, port=8599, host="0.0.0.0", cache_mb=300)
    cmd, env = command.command(ns, {})
    assert cmd[cmd.index("--server.address") + 1] == "0.0.0.0"
    assert env["FACEGEN_CACHE_MB"] == "300"


def test_the_server_gets_the_allocator_settings_unless_the_environment_sets_them():
    from facegen.commands import workbench as command

    ns = argparse.Namespace(image=None, port=8599, host=None, cache_mb=None)
    _, env = command.command(ns, {})
    assert env["MALLOC_ARENA_MAX"] == "2"
    assert int(env["MALLOC_MMAP_THRESHOLD_"]) == 4 << 20
    _, env = command.command(ns, {"MALLOC_ARENA_MAX": "8", "PATH": "/bin"})
    assert env["MALLOC_ARENA_MAX"] == "8" and env["PATH"] == "/bin"
    assert int(env["MALLOC_MMAP_THRESHOLD_"]) == 4 << 20


def _children(pid: int) -> list[int]:
    import psutil

    try:
        return [c.pid for c in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _answers(port: int) -> bool:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=2) as r:
            return r.status == 200
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_facegen_workbench_ends_its_streamlit_server(sig, tmp_path):
    import psutil

    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "facegen.cli", "workbench", "--port",
                             str(port), "--cache-mb", "128"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "STREAMLIT_SERVER_FILE_WATCHER_TYPE": "none"})
    try:
        deadline = time.monotonic() + 90
        while not _answers(port):
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            assert time.monotonic() < deadline, "the workbench did not start"
            time.sleep(0.3)
        kids = _children(proc.pid)
        assert kids, "no Streamlit child process"
        proc.send_signal(sig)
        assert proc.wait(timeout=30) == 128 + sig
        gone_by = time.monotonic() + 15
        while any(psutil.pid_exists(k) and psutil.Process(k).status() != psutil.STATUS_ZOMBIE
                  for k in kids):
            assert time.monotonic() < gone_by, "the Streamlit server outlived facegen workbench"
            time.sleep(0.2)
        assert not _answers(port)
    finally:
        if proc.poll() is None:
            proc.kill()
        for k in _children(proc.pid):
            os.kill(k, signal.SIGKILL)
        proc.stderr.close()


def test_the_warm_up_runs_once_per_process_and_loads_both_warp_modes(monkeypatch):
    """``state.warm_up`` (called by app.py on every run) starts one background thread per
    process however often and from however many threads it is called; the thread runs
    generate in both warp modes and says "done" (a warm-up that failed would say what it
    raised)."""
    pytest.importorskip("streamlit")
    import state

    import facegen

    monkeypatch.setitem(state.WARM_UP, "state", None)
    modes = []
    real = facegen.generate

    def spy(*args, **kwargs):
        modes.append(kwargs["params"].warp.mode)
        return real(*args, **kwargs)

    monkeypatch.setattr(facegen, "generate", spy)
    started = []
    callers = [threading.Thread(target=lambda: started.append(state.warm_up()))
               for _ in range(8)]
    for t in callers:
        t.start()
    for t in callers:
        t.join()
    threads = [t for t in started if t is not None]
    assert len(threads) == 1 and threads[0].daemon
    try:
        threads[0].join(timeout=120)
        assert state.WARM_UP["state"] == "done", state.WARM_UP
        assert sorted(modes) == ["smooth", "triangles"]
        assert state.warm_up() is None
        # and the heap it leaves is frozen: the collection Streamlit runs after every run
        # visits only what was made since (here: next to nothing)
        assert state.WARM_UP["frozen"] >= gc.get_freeze_count() > 50_000
        assert len(gc.get_objects()) < 0.05 * gc.get_freeze_count()
        assert {"pandas", "plotly.graph_objects", "pyarrow"} <= set(sys.modules)
    finally:
        gc.unfreeze()


def test_freeze_heap_still_frees_what_is_made_after_it():
    """What a session makes after the freeze is collected as before: a cycle holding a big
    array goes at the next collection (a freeze that stopped collection would keep it)."""
    pytest.importorskip("streamlit")
    import weakref

    import state

    try:
        assert state.freeze_heap() > 0
        box = type("Box", (), {})()
        box.me, box.pixels = box, np.zeros((1000, 1000, 3), np.uint8)
        gone = weakref.ref(box)
        del box
        assert gone() is not None       # a cycle: only the collector frees it
        gc.collect()
        assert gone() is None
    finally:
        gc.unfreeze()


def test_the_stats_log_records_what_the_cache_holds_as_it_changes(tmp_path, monkeypatch):
    """With FACEGEN_STATS_LOG set, the server appends the cache's books to that file every
    few seconds (bench_load reads it to tell the cache filling from memory kept elsewhere);
    without it, no thread starts."""
    import state

    monkeypatch.setattr(state, "_STATS_THREAD", [])
    cache = ByteLRU(8 * MB)
    assert state.log_stats(cache, environ={}) is None and state._STATS_THREAD == []
    log = tmp_path / "stats.jsonl"
    stop = threading.Event()
    t = state.log_stats(cache, environ={state.STATS_ENV: str(log)}, every=0.02, stop=stop)
    try:
        assert t is not None and t.daemon
        assert state.log_stats(cache, environ={state.STATS_ENV: str(log)}) is None  # once
        _check_the_stats_log(state, cache, log, monkeypatch)
    finally:
        stop.set()
        t.join(5)
    assert not t.is_alive()


def _check_the_stats_log(state, cache, log, monkeypatch):
    import json

    deadline = time.monotonic() + 10

    def lines():
        out = []
        for x in (log.read_text().splitlines() if log.exists() else []):
            try:
                out.append(json.loads(x))
            except ValueError:      # a line being written
                pass
        return out

    while not lines() and time.monotonic() < deadline:
        time.sleep(0.01)
    first = lines()[0]
    assert first["bytes"] == 0 and first["entries"] == 0 and first["max_bytes"] == 8 * MB
    cache.put("a", _arr(3))
    cache.put("b", _arr(3))
    cache.put("c", _arr(3))      # 9 MB > 8: "a" goes
    while lines()[-1]["evictions"] == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    last = lines()[-1]
    assert last["entries"] == 2 and last["evictions"] == 1
    assert last["bytes"] == cache.nbytes and 6 * MB <= last["bytes"] < 6 * MB + 4096
    ts = [x["t"] for x in lines()]
    assert ts == sorted(ts) and abs(ts[-1] - time.monotonic()) < 5
    # the script runs' own times go in the same log, once each
    monkeypatch.setattr(state, "_RUNS", [])
    state.note_run(0.25, "fragment", environ={})          # no log: nothing kept
    assert state._RUNS == []
    env = {state.STATS_ENV: str(log)}
    state.note_run(0.25, "fragment", environ=env)
    state.note_run(1.5, "app", environ=env)
    while len([x for x in lines() if "run_s" in x]) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)
    runs = [x for x in lines() if "run_s" in x]
    assert [(x["run_s"], x["kind"]) for x in runs] == [(0.25, "fragment"), (1.5, "app")]
    assert state._RUNS == []
