"""One default: the library, the CLI, the workbench, ``tune`` and ``batch`` all start from the
same mode, robust (``Params()``); the paper's and the classic mode are one word away."""

from __future__ import annotations

import shutil
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import facegen
from facegen.cli import build_parser
from facegen.commands import params_from_args
from facegen.errors import InvalidParamsError
from facegen.params import DEFAULT_MODE, MODES, ROBUST_STEPS, Params, params_for_mode

REPO = Path(__file__).resolve().parent.parent
EASY = REPO / "data_synthetic" / "easy"


def test_params_is_the_robust_mode_and_the_others_differ():
    assert DEFAULT_MODE == "robust" and facegen.DEFAULT_MODE == DEFAULT_MODE
    assert Params() == Params.robust() == params_for_mode() == params_for_mode("robust")
    assert Params().detect.prior == "haar" and Params().points.consistency
    assert Params().skin.adaptive and Params().mouth.chin == "arc"
    classic, paper = Params.classic(), Params.paper()
    assert len({Params(), classic, paper}) == 3
    assert classic.detect.prior == "none" and not classic.points.consistency
    assert not classic.skin.adaptive and classic.skin.constancy == "none"
    # classic keeps our departures, the paper's mode turns them off
    assert classic.face.length_mode == "measured" and paper.face.length_mode == "ratio"
    assert classic.cleanup.reference_size > 0 and paper.cleanup.reference_size == 0
    # the robust mode is the classic one plus ROBUST_STEPS, and only those
    assert classic.replace(**ROBUST_STEPS) == Params()
    assert set(MODES) == {"paper", "classic", "robust"}


def test_the_classic_mode_s_old_name_still_works_with_a_warning():
    with pytest.warns(DeprecationWarning, match="'classic'"):
        assert params_for_mode("default") == Params.classic()
    with pytest.raises(InvalidParamsError, match="unknown mode"):
        params_for_mode("middle")


def test_partial_params_files_fill_in_the_default_mode():
    p = Params.from_dict({"skin": {"white_radius": 0.05}})
    assert p.skin.white_radius == 0.05
    assert p.replace(skin={"white_radius": Params().skin.white_radius}) == Params()


def test_analyze_and_find_faces_default_to_params():
    img = facegen.default_face()
    assert facegen.analyze(img, until="skin").params == Params()
    default = facegen.find_faces(img)
    assert [(c.box, c.source) for c in default] == \
        [(c.box, c.source) for c in facegen.find_faces(img, Params())]
    assert "haar" in default[0].source       # the classic mode has no cascade face
    assert all(c.source == "skin" for c in facegen.find_faces(img, Params.classic()))


@pytest.mark.parametrize("argv", [
    ["analyze", "face.png"],
    ["evaluate", "--images", "d", "--refs", "d"],
    ["batch", "in", "out", "-e", "happy"],
])
def test_every_command_defaults_to_params(argv):
    args = build_parser().parse_args(argv)
    assert params_from_args(args) == Params()
    for mode in ("paper", "classic", "robust"):
        assert params_from_args(build_parser().parse_args(argv + ["--mode", mode])) == \
            params_for_mode(mode)


def test_a_params_file_without_mode_starts_from_the_default(tmp_path):
    path = tmp_path / "p.json"
    path.write_text('{"eyes": {"canny_low": 33.0}}')
    args = build_parser().parse_args(["analyze", "face.png", "--params", str(path)])
    assert params_from_args(args) == Params().replace(eyes={"canny_low": 33.0})


def test_tune_and_batch_commands_start_from_params(monkeypatch, tmp_path):
    import facegen.tools.batch
    import facegen.tools.tune

    seen = {}

    def fake_tune(*a, **kw):
        seen["tune"] = kw["params"]
        raise SystemExit(0)

    def fake_batch(*a, **kw):
        seen["batch"] = kw["params"]
        raise SystemExit(0)

    monkeypatch.setattr(facegen.tools.tune, "tune", fake_tune)
    monkeypatch.setattr(facegen.tools.batch, "run_batch", fake_batch)
    for argv in (["tune", "--images", str(tmp_path), "--refs", str(tmp_path),
                  "--param", "eyes.canny_low", "--values", "10", "20"],
                 ["batch", str(tmp_path), str(tmp_path / "out"), "-e", "happy"]):
        args = build_parser().parse_args(argv)
        with pytest.raises(SystemExit):
            args.func(args)
    assert seen == {"tune": Params(), "batch": Params()}


def test_library_tune_starts_from_params(tmp_path):
    if not EASY.is_dir():
        pytest.skip("data_synthetic/easy is absent")
    for stem in ("easy_0000", "easy_0003"):       # two faces say it as well as the whole set
        for suffix in (".png", ".json"):
            shutil.copy(EASY / f"{stem}{suffix}", tmp_path)
    r = facegen.tune(str(tmp_path), str(tmp_path), "nose.dark_percentile", values=[5.0])
    assert r.table["faces"][0] == 2
    assert r.params == Params() and r.best_params == Params()


def test_batch_pipeline_analyses_with_params():
    from facegen.tools.batch import FaceGenPipeline

    assert FaceGenPipeline().params is None          # None is analyze's default: Params()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = facegen.analyze(np.asarray(facegen.default_face()), FaceGenPipeline().params,
                            until="skin")
    assert a.params == Params()


def test_the_workbench_starts_in_the_default_mode():
    pytest.importorskip("streamlit")
    sys.path.insert(0, str(REPO / "workbench"))
    try:
        import state
    finally:
        sys.path.remove(str(REPO / "workbench"))
    assert state.DEFAULT_MODE == DEFAULT_MODE
    assert state.DEFAULT_PARAMS.replace(warp=Params().warp) == Params()
    assert set(state.MODES) == set(MODES)


def test_mode_default_on_the_command_line_is_classic_and_says_so(capsys):
    args = build_parser().parse_args(["analyze", "face.png", "--mode", "default"])
    assert params_from_args(args) == Params.classic()
    assert "deprecated" in capsys.readouterr().err
