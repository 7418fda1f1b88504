"""facegen.batch: names, manifest, resume, atomic outputs, failures, workers, Dask.

Most tests inject :class:`FakePipeline` (fast and exact: each output is its input rolled by a
per-expression shift, so a test can tell which input and expression made which file); the
real analyze + generate pipeline is exercised at the end when it is available.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import FakePipeline, expected, make_inputs, manifest_rows

import facegen
from facegen import FaceGenError, InvalidParamsError, load_image, save_image
from facegen.params import Params
from facegen.tools.batch import (
    MANIFEST_FIELDS,
    discover_inputs,
    output_name,
    plan_output_names,
    read_manifest,
    run_batch,
    safe_output_path,
)
from facegen.tools.batch.manifest import lock_out_dir

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent


def snapshot(root: Path) -> dict[str, tuple[str, int]]:
    return {p.relative_to(root).as_posix(): (hashlib.sha1(p.read_bytes()).hexdigest(),
                                             p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}


def check_outputs(in_dir: Path, out: Path, exprs, rels) -> None:
    """Every (input, expression) has exactly its output, with the right pixels."""
    names = plan_output_names(rels, exprs)
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == sorted(names.values())
    for (rel, expr), name in names.items():
        got = load_image(out / name)
        np.testing.assert_array_equal(got, expected(load_image(in_dir / rel), expr))


# --- names and paths ---------------------------------------------------------------------

def test_output_names_are_readable_when_lossless_and_hashed_otherwise():
    assert output_name("face.png", "happy") == "face__happy.png"
    assert output_name("sub/dir/face.jpg", "sad") == "sub__dir__face__sad.png"
    weird = output_name("café photo.jpg", "sad")
    assert weird.startswith("caf_photo@") and weird.endswith("__sad.png")
    # pairs that a plain "replace / by __" would map to one name
    tricky = ["a_/b.png", "a/_b.png", "a__b.png", "a/b.png", "a@b.png", "a_b.png", ".a/b.png",
              "x/y z.png", "x/y_z.png", "x/y-z.png", "face.jpg", "face.png", "Face.png", "face"]
    names = plan_output_names(tricky, ["happy", "sad"])
    folded = [n.casefold() for n in names.values()]
    assert len(set(folded)) == len(folded) == 2 * len(tricky)
    for n in names.values():
        assert "/" not in n and not n.startswith(".") and n.endswith(".png")
    # names depend on the input alone, except that colliding inputs are all hashed
    assert names["a/b.png", "happy"] == "a__b__happy.png"
    assert "@" in names["face.jpg", "happy"] and "@" in names["face.png", "happy"]
    assert "@" in names["Face.png", "happy"]


@pytest.mark.parametrize("rel", ["../x.png", "/etc/x.png", "a/../../x.png", "./a.png", ""])
def test_output_name_refuses_paths_that_are_not_inside(rel):
    with pytest.raises(InvalidParamsError):
        output_name(rel, "happy")


@pytest.mark.parametrize("expr", ["../../x", "Happy", "a/b", "", "sad.png"])
def test_output_name_refuses_bad_expression_names(expr):
    with pytest.raises(InvalidParamsError):
        output_name("face.png", expr)


@pytest.mark.parametrize("name", ["../x.png", "a/b.png", "..", ".", ".hidden.png", "/etc/x.png",
                                  "a\\b.png", ""])
def test_safe_output_path_refuses_escapes(tmp_path, name):
    with pytest.raises(InvalidParamsError):
        safe_output_path(tmp_path, name)


def test_safe_output_path_refuses_a_planted_symlink(tmp_path):
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / "face__happy.png").symlink_to(outside)
    with pytest.raises(InvalidParamsError, match="symlink"):
        safe_output_path(out, "face__happy.png")
    assert safe_output_path(out, "face__sad.png") == out.resolve() / "face__sad.png"


def test_batch_refuses_symlink_at_an_output_and_leaves_its_target_alone(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    rels = [p.relative_to(in_dir).as_posix() for p in make_inputs(in_dir, 2)]
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"precious")
    out.mkdir()
    (out / "face00__happy.png").symlink_to(outside)
    s = run_batch(in_dir, out, "happy,sad", pipeline=FakePipeline(), progress=False)
    assert outside.read_bytes() == b"precious" and (out / "face00__happy.png").is_symlink()
    assert s.failed == 1 and s.ok == 3 and s.exit_status == 1
    assert s.failures[0][:2] == (rels[0], "happy") and "symlink" in s.failures[0][2]


def test_out_dir_that_holds_the_inputs_is_refused(tmp_path):
    make_inputs(tmp_path / "in", 1)
    for out in (tmp_path / "in", tmp_path):
        with pytest.raises(InvalidParamsError, match="outside IN_DIR"):
            run_batch(tmp_path / "in", out, "happy", pipeline=FakePipeline(), progress=False)


def test_out_dir_inside_in_dir_is_left_out_of_the_walk(tmp_path):
    in_dir = tmp_path / "in"
    make_inputs(in_dir, 2)
    out = in_dir / "results"
    s1 = run_batch(in_dir, out, "happy", pipeline=FakePipeline(), progress=False)
    s2 = run_batch(in_dir, out, "happy", pipeline=FakePipeline(), progress=False)
    assert (s1.total, s1.ok, s2.total, s2.resumed) == (2, 2, 2, 2)


def test_discover_walks_sorted_and_does_not_follow_symlinked_folders(tmp_path):
    make_inputs(tmp_path / "in", 2, sub="b")
    make_inputs(tmp_path / "in", 1, sub="a")
    (tmp_path / "in" / ".hidden.png").write_bytes(b"x")
    (tmp_path / "in" / "notes.txt").write_text("hello")
    (tmp_path / "in" / "a" / "mask_face00.png").write_bytes(b"x")
    elsewhere = tmp_path / "elsewhere"
    make_inputs(elsewhere, 1)
    (tmp_path / "in" / "link").symlink_to(elsewhere, target_is_directory=True)
    (tmp_path / "in" / "b" / "linked.png").symlink_to(elsewhere / "face00.png")  # a file: read
    (tmp_path / "in" / "dangling.png").symlink_to(tmp_path / "nowhere.png")
    os.mkfifo(tmp_path / "in" / "pipe.png")   # reading it would block forever
    images, skipped = discover_inputs(tmp_path / "in", exclude=["mask_*"])
    assert images == ["a/face00.png", "b/face00.png", "b/face01.png", "b/linked.png"]
    not_regular = "not a regular file (a broken link, a pipe, a device); skipped"
    assert dict(skipped) == {"link": "a symlinked folder; not followed",
                             "notes.txt": "not an image file (extension '.txt'); skipped",
                             "dangling.png": not_regular, "pipe.png": not_regular}


# --- a batch with bad inputs -------------------------------------------------------------

def test_batch_records_corrupt_and_non_image_files_and_writes_every_other_output(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    good = make_inputs(in_dir, 3) + make_inputs(in_dir, 2, sub="nested", seed=1)
    (in_dir / "corrupt.png").write_bytes(good[0].read_bytes()[:120])   # truncated PNG
    (in_dir / "fake.jpg").write_text("this is text, not a JPEG")
    (in_dir / "notes.txt").write_text("not an image at all")
    (in_dir / "noface.png").write_bytes(good[1].read_bytes())
    (in_dir / "bug.png").write_bytes(good[2].read_bytes())
    before = snapshot(in_dir)

    s = run_batch(in_dir, out, ["happy", "sad"], progress=False,
                  pipeline=FakePipeline(fail_on={"noface.png"}, raise_on={"bug.png"}))

    assert snapshot(in_dir) == before          # inputs never modified
    rels = [p.relative_to(in_dir).as_posix() for p in good]
    check_outputs(in_dir, out, ["happy", "sad"], rels)
    assert (s.total, s.ok, s.failed, s.skipped, s.exit_status) == (18, 10, 8, 1, 1)
    rows = {(r["input"], r["expression"]): r for r in manifest_rows(out)}
    assert len(rows) == 19 and list(manifest_rows(out)[0]) == list(MANIFEST_FIELDS)
    for expr in ("happy", "sad"):
        assert rows["corrupt.png", expr]["status"] == "failed"
        assert "corrupt.png is truncated or corrupt" in rows["corrupt.png", expr]["error"]
        assert "fake.jpg is not an image" in rows["fake.jpg", expr]["error"]
        assert rows["noface.png", expr]["error"] == "no face in this test image; use a photo"
        assert rows["bug.png", expr]["error"] == "internal error: RuntimeError: boom"
        assert not (out / f"corrupt__{expr}.png").exists()
    assert rows["notes.txt", ""]["status"] == "skipped"
    assert "not an image file" in rows["notes.txt", ""]["error"]
    ok = rows["face00.png", "happy"]
    assert ok["status"] == "ok" and ok["error"] == "" and ok["output"] == "face00__happy.png"
    assert float(ok["total_s"]) >= float(ok["generate_s"]) >= 0
    assert ok["analyze_s"] == rows["face00.png", "sad"]["analyze_s"]   # one shared analysis


# --- resume -------------------------------------------------------------------------------

def test_second_run_skips_finished_work_and_redoes_what_is_missing_or_stale(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    make_inputs(in_dir, 3)
    s1 = run_batch(in_dir, out, "happy,sad", pipeline=FakePipeline(), progress=False)
    assert (s1.ok, s1.resumed) == (6, 0)
    times = {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")}

    s2 = run_batch(in_dir, out, "happy,sad", pipeline=FakePipeline(), progress=False)
    assert (s2.ok, s2.resumed, s2.images) == (0, 6, 0)
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.png")} == times

    (out / "face01__sad.png").unlink()                                  # missing
    data = (out / "face02__happy.png").read_bytes()
    (out / "face02__happy.png").write_bytes(data[: len(data) // 2])     # unreadable
    s3 = run_batch(in_dir, out, "happy,sad,angry", pipeline=FakePipeline(), progress=False)
    assert (s3.ok, s3.resumed, s3.images) == (5, 4, 3)   # 2 repaired + 3 new expression
    check_outputs(in_dir, out, ["happy", "sad", "angry"], ["face00.png", "face01.png",
                                                           "face02.png"])

    s4 = run_batch(in_dir, out, "happy", intensity=0.5, pipeline=FakePipeline(),
                   progress=False)
    assert (s4.ok, s4.resumed) == (3, 0)                  # other settings: redone

    save_image(in_dir / "face00.png", np.zeros((24, 32, 3), np.uint8))  # the input changed
    s5 = run_batch(in_dir, out, "happy", intensity=0.5, pipeline=FakePipeline(),
                   progress=False)
    assert (s5.ok, s5.resumed) == (1, 2)
    keys = [(r["input"], r["expression"]) for r in manifest_rows(out)]
    assert len(keys) == len(set(keys)) == 9


def test_failed_work_is_retried_by_the_next_run(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    make_inputs(in_dir, 2)
    s1 = run_batch(in_dir, out, "happy", pipeline=FakePipeline(fail_on={"face01.png"}),
                   progress=False)
    assert (s1.ok, s1.failed) == (1, 1)
    s2 = run_batch(in_dir, out, "happy", pipeline=FakePipeline(), progress=False)
    assert (s2.ok, s2.resumed, s2.failed, s2.exit_status) == (1, 1, 0, 0)


def test_torn_manifest_rows_and_stale_temporaries_are_cleaned(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    make_inputs(in_dir, 2)
    run_batch(in_dir, out, "happy", pipeline=FakePipeline(), progress=False)
    with open(out / "manifest.csv", "a") as fh:
        fh.write("face01.png,happy,face01__happy.png,o")      # a row torn by a kill
    (out / ".face01__sad.png.abc123.part").write_bytes(b"\x89PNG half")
    assert set(read_manifest(out / "manifest.csv")) == {("face00.png", "happy"),
                                                        ("face01.png", "happy")}
    s = run_batch(in_dir, out, "happy,sad", pipeline=FakePipeline(), progress=False)
    assert (s.ok, s.resumed) == (2, 2)
    assert not list(out.glob("*.part")) and not list(out.glob(".*.part"))
    assert len(manifest_rows(out)) == 4


def test_a_second_batch_on_the_same_out_dir_is_refused_while_one_runs(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    make_inputs(in_dir, 1)
    out.mkdir()
    with lock_out_dir(out), pytest.raises(FaceGenError, match="another facegen batch"):
        run_batch(in_dir, out, "happy", pipeline=FakePipeline(), progress=False)
    assert run_batch(in_dir, out, "happy", pipeline=FakePipeline(), progress=False).ok == 1


def test_bad_arguments_are_refused_before_any_work(tmp_path):
    make_inputs(tmp_path / "in", 1)
    out = tmp_path / "out"
    cases = [dict(expressions="happy,bogus"), dict(expressions=" , "),
             dict(expressions="happy", intensity=float("nan")),
             dict(expressions="happy", intensity=-1), dict(expressions="happy", workers=-2)]
    for kw in cases:
        with pytest.raises(InvalidParamsError):
            run_batch(tmp_path / "in", out, pipeline=FakePipeline(), progress=False, **kw)
    with pytest.raises(InvalidParamsError, match="does not exist"):
        run_batch(tmp_path / "nope", out, "happy", pipeline=FakePipeline(), progress=False)
    assert not out.exists()


# --- killed midway ------------------------------------------------------------------------

KILL_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from helpers import FakePipeline
from facegen.tools.batch import run_batch
run_batch({in_dir!r}, {out!r}, "happy,sad", workers={workers}, progress=False,
          pipeline=FakePipeline(delay=0.12))
"""


@pytest.mark.parametrize("workers", [1, 2])
def test_batch_killed_midway_then_rerun_has_no_duplicate_missing_or_half_written_output(
        tmp_path, workers):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    rels = [p.name for p in make_inputs(in_dir, 12)]
    script = KILL_SCRIPT.format(tests=str(TESTS), in_dir=str(in_dir), out=str(out),
                                workers=workers)
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(script)],
                            start_new_session=True, cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while len(list(out.glob("*.png"))) < 6:
            assert proc.poll() is None, "the batch ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)   # the driver and its workers, mid-run
        proc.wait()
    done = sorted(p.name for p in out.glob("*.png"))
    assert 6 <= len(done) < 24
    for p in out.glob("*.png"):           # whatever is visible is complete
        load_image(p)
    read_manifest(out / "manifest.csv")   # readable despite the kill

    s = run_batch(in_dir, out, "happy,sad", pipeline=FakePipeline(), progress=False)
    assert s.ok + s.resumed == 24 and s.failed == 0 and s.resumed >= 1
    check_outputs(in_dir, out, ["happy", "sad"], rels)
    assert not [p for p in out.iterdir() if p.name.endswith(".part")]
    rows = manifest_rows(out)
    assert sorted((r["input"], r["expression"]) for r in rows) == sorted(
        (rel, e) for rel in rels for e in ("happy", "sad"))
    assert {r["status"] for r in rows} == {"ok"}


INTERRUPT_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
import facegen.tools.batch.driver
from facegen.cli import main
from helpers import FakePipeline


def fake(**kw):
    return FakePipeline(delay=0.3)


if __name__ == "__main__":
    facegen.tools.batch.driver.FaceGenPipeline = fake
    sys.exit(main(["batch", {in_dir!r}, {out!r}, "-e", "happy,sad", "-j", "{workers}"]))
"""


def _sigint_default() -> None:
    """In the child before exec: SIGINT back to its default disposition."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_finishes_the_images_in_progress_and_the_next_run_the_rest(tmp_path, workers):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    rels = [p.name for p in make_inputs(in_dir, 12)]
    script = tmp_path / "run.py"
    script.write_text(INTERRUPT_SCRIPT.format(tests=str(TESTS), in_dir=str(in_dir),
                                              out=str(out), workers=workers))
    # a batch run where Ctrl-C reaches it, as in a terminal, even when these tests run as a
    # background job (which starts with SIGINT ignored, and so would the batch: rightly)
    proc = subprocess.Popen([sys.executable, str(script)], start_new_session=True, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default)
    try:
        deadline = time.monotonic() + 60
        while len(list(out.glob("*.png"))) < 4:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)     # Ctrl-C: the driver and its workers
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.rstrip().endswith("facegen batch: interrupted")
    assert "stopping after the images in progress" in err
    written = {p.name for p in out.glob("*.png")}
    assert 4 <= len(written) < 24
    rows = manifest_rows(out)
    # the images in progress were finished and recorded: the manifest and the files agree
    assert {r["output"] for r in rows} == written and {r["status"] for r in rows} == {"ok"}
    s = run_batch(in_dir, out, "happy,sad", pipeline=FakePipeline(), progress=False)
    assert (s.resumed, s.ok) == (len(written), 24 - len(written))
    check_outputs(in_dir, out, ["happy", "sad"], rels)


# --- workers -------------------------------------------------------------------------------

@pytest.mark.slow
def test_worker_processes_give_the_same_outputs_and_survive_a_dying_worker(tmp_path):
    in_dir, out = tmp_path / "in", tmp_path / "out"
    rels = [p.name for p in make_inputs(in_dir, 8)]
    crash = {"face01.png", "face05.png"}
    s = run_batch(in_dir, out, "happy,sad", workers=2, progress=False,
                  pipeline=FakePipeline(delay=0.05, crash_on=crash))
    assert (s.ok, s.failed) == (12, 4), [f[0] for f in s.failures]  # innocents: retried
    assert {f[0] for f in s.failures} == crash
    assert all("worker process died" in f[2] for f in s.failures)
    for rel in rels:
        for e in ("happy", "sad"):
            p = out / output_name(rel, e)
            assert p.exists() == (rel not in crash)
            if p.exists():
                np.testing.assert_array_equal(load_image(p),
                                              expected(load_image(in_dir / rel), e))
    pids = {r["worker"] for r in manifest_rows(out) if r["status"] == "ok"}
    assert len(pids) >= 2 and str(os.getpid()) not in {p.split(":")[-1] for p in pids}


# --- Dask ----------------------------------------------------------------------------------

def test_scheduler_without_the_dask_extra_says_how_to_install_it(tmp_path, monkeypatch):
    make_inputs(tmp_path / "in", 1)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(FaceGenError, match=r"pip install 'facegen\[dask\]'"):
        run_batch(tmp_path / "in", tmp_path / "out", "happy", scheduler="tcp://127.0.0.1:1",
                  pipeline=FakePipeline(), progress=False)


@pytest.mark.slow
def test_same_tasks_on_a_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    in_dir, out = tmp_path / "in", tmp_path / "out"
    rels = [p.name for p in make_inputs(in_dir, 5)]
    (in_dir / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        s = run_batch(in_dir, out, "happy,sad", scheduler=address,
                      pipeline=FakePipeline(), progress=False)
        assert (s.ok, s.failed) == (10, 2)
        check_outputs(in_dir, out, ["happy", "sad"], rels)
        s2 = run_batch(in_dir, out, "happy,sad", scheduler=address,
                       pipeline=FakePipeline(), progress=False)
        assert (s2.ok, s2.resumed, s2.failed) == (0, 10, 2)


@pytest.mark.slow
def test_unreachable_scheduler_is_one_clear_error(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr("facegen.tools.batch.engine.DASK_CONNECT_TIMEOUT", "1s")
    make_inputs(tmp_path / "in", 1)
    with pytest.raises(FaceGenError, match="cannot reach the Dask scheduler"):
        run_batch(tmp_path / "in", tmp_path / "out", "happy", scheduler="tcp://127.0.0.1:9",
                  pipeline=FakePipeline(), progress=False)


# --- the real pipeline ---------------------------------------------------------------------

def _real_inputs(tmp_path: Path, n: int) -> Path:
    faces = sorted(p for p in (REPO / "data_synthetic" / "easy").glob("*.png")
                   if not p.stem.endswith("_mask"))[:n]
    if len(faces) < n:
        pytest.skip("data_synthetic/easy is absent")
    pytest.importorskip("facegen.deformation.generate")
    in_dir = tmp_path / "in"
    in_dir.mkdir()
    for f in faces:
        (in_dir / f.name).write_bytes(f.read_bytes())
    return in_dir


def _outcomes(out: Path) -> dict:
    rows = {(r["input"], r["expression"]): r for r in manifest_rows(out)}
    return {k: (r["status"], r["error"],
                hashlib.sha1(load_image(out / r["output"]).tobytes()).hexdigest()
                if r["status"] == "ok" else None) for k, r in rows.items()}


@pytest.mark.slow
def test_real_pipeline_gives_the_same_results_in_process_in_workers_and_on_dask(tmp_path):
    """analyze + generate by default: one process, two worker processes and a Dask cluster
    make bit-identical outputs and the same failures with the same reasons."""
    distributed = pytest.importorskip("distributed")
    in_dir = _real_inputs(tmp_path, 3)
    exprs = "happy,angry"
    s1 = run_batch(in_dir, tmp_path / "one", exprs, progress=False)
    s2 = run_batch(in_dir, tmp_path / "two", exprs, workers=2, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        s3 = run_batch(in_dir, tmp_path / "dask", exprs, scheduler=cluster.scheduler_address,
                       progress=False)
    assert s1.total == s2.total == s3.total == 6
    assert (s1.ok, s1.failed) == (s2.ok, s2.failed) == (s3.ok, s3.failed), (
        s1.failures, s2.failures, s3.failures)
    one = _outcomes(tmp_path / "one")
    assert one == _outcomes(tmp_path / "two") == _outcomes(tmp_path / "dask")
    for (rel, expr), (status, error, _) in one.items():
        assert status == "ok" or error, (rel, expr)   # a failure always says why


# --- faces= on a photo of two people (the real pipeline) -------------------------------------

def test_batch_faces_all_changes_every_face(two_faces, tmp_path):
    from facegen.tools.batch import run_batch

    img, pa, pb = two_faces
    src = tmp_path / "in"
    src.mkdir()
    facegen.save_image(src / "two.png", img)
    outs = {}
    # clamp: a fold of the strict warp would be a failure of the expression, not of faces=
    params = Params.robust().replace(warp={"clamp": True})
    for how in ("best", "all"):
        s = run_batch(src, tmp_path / how, "happy", params=params, faces=how, progress=False)
        assert s.failed == 0 and s.ok == 1
        outs[how] = facegen.load_image(next((tmp_path / how).rglob("two*happy*.png")))

    def changed(out, pts):
        x0, y0 = np.min([pts[n] for n in pts], axis=0)
        x1, y1 = np.max([pts[n] for n in pts], axis=0)
        box = np.s_[int(y0):int(y1), int(x0):int(x1)]
        return int(np.any(out[box] != img[box], axis=2).sum())

    assert changed(outs["all"], pa) > 100 and changed(outs["all"], pb) > 100
    # the best face only: exactly one of the two people smiles
    assert (changed(outs["best"], pa) > 100) != (changed(outs["best"], pb) > 100)
    with pytest.raises(InvalidParamsError, match="faces must be"):
        run_batch(src, tmp_path / "x", "happy", faces="some", progress=False)

