"""Every parameter declares its valid range (facegen/params.py), every way of making Params
checks it, and every value inside a range runs: a result or a FaceGenError, never another
exception or a warning (a sweep on the astronaut)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import traceback
import warnings
from pathlib import Path

import pytest

import facegen
from facegen.errors import FaceGenError, InvalidParamsError
from facegen.params import _STAGES, FieldSpec, Params, field_spec, field_specs

ALL_FIELDS = [(stage, name) for stage, fields in field_specs().items() for name in fields]


# ---------------------------------------------------------------- declarations


def test_every_field_declares_a_range():
    """A field added without a range (a plain ``name: float = 0.5``) is caught here: declare
    it with _num/_int/_flag/_one_of/_span/_vec in facegen/params.py."""
    missing = [f"{s}.{n}" for s, fields in field_specs().items()
               for n, spec in fields.items() if spec is None]
    assert not missing, f"declare a range for: {', '.join(missing)}"


@pytest.mark.parametrize("stage, name", ALL_FIELDS)
def test_default_is_inside_its_range(stage, name):
    spec = field_spec(stage, name)
    assert isinstance(spec, FieldSpec)
    default = getattr(_STAGES[stage](), name)
    assert spec.default == default
    assert spec.check(default, f"{stage}.{name}") == default
    if spec.kind in ("float", "int"):
        assert spec.lo <= default <= spec.hi
        assert spec.lo < spec.hi
    if spec.kind == "choice":
        assert default in spec.choices and len(spec.choices) >= 2


@pytest.mark.parametrize("mode", sorted(facegen.MODES))
def test_modes_are_inside_the_ranges(mode):
    p = facegen.params_for_mode(mode)
    assert Params.from_json(p.to_json()) == p


def test_field_spec_api():
    s = field_spec("skin", "white_radius")
    assert (s.kind, s.lo, s.hi, s.default) == ("float", 0.0, 1.0, 0.02)
    assert s.describe() == "a number in [0, 1]"
    c = field_spec("cleanup", "connectivity")
    assert c.kind == "choice" and c.choices == (4, 8)
    assert field_spec("skin", "cb_range").kind == "range"
    assert field_spec("warp", "contour_scale").hi == math.inf   # inf: off, allowed
    with pytest.raises(InvalidParamsError, match="unknown stage"):
        field_spec("skn", "white_radius")
    with pytest.raises(InvalidParamsError, match="unknown parameter"):
        field_spec("skin", "radius")


# ---------------------------------------------------------------- refusals


def _outside(spec: FieldSpec) -> list:
    """Values outside a spec: the issue's cases that the spec refuses, and just outside."""
    k = spec.kind
    if k == "bool":
        return [0, 1, "yes", None]
    if k == "choice":
        return ["bogus", "", 6, None] if not isinstance(spec.default, str) else \
            ["bogus", "", 1, True, None]
    if k in ("float", "int"):
        out = [math.nan, -math.inf, "big", True, None, spec.lo - 1]
        if spec.hi != math.inf:
            out += [math.inf, spec.hi + 1, 10 ** 6 if spec.hi < 10 ** 6 else 10 ** 12]
        if k == "int":
            out.append(spec.lo + 0.5)
        return out
    if k == "range":
        lo, hi = spec.lo, spec.hi
        d = spec.default
        return [(d[1], d[0]), (d[0], d[0]), (lo - 1, d[1]), (d[0], hi + 1), (math.nan, d[1]),
                (d[0], math.inf), (d[0],), (d[0], d[1], hi), "wide", None]
    # vector
    def fill(d, value):
        return tuple(fill(x, value) if isinstance(x, tuple) else value for x in d)
    d = spec.default
    return [fill(d, math.nan), fill(d, math.inf), fill(d, 1e12), fill(d, -1e12), d[:-1],
            d + (d[0],), None]


@pytest.mark.parametrize("stage, name", ALL_FIELDS, ids=[f"{s}.{n}" for s, n in ALL_FIELDS])
def test_outside_values_are_refused_everywhere(stage, name):
    where = f"{stage}.{name}"
    spec = field_spec(stage, name)
    for value in _outside(spec):
        with pytest.raises(InvalidParamsError) as info:
            Params().replace(**{stage: {name: value}})
        msg = str(info.value)
        assert where in msg and "\n" not in msg, value
        if spec.kind in ("float", "int") and isinstance(value, float) and value == value:
            assert f"{value:g}" in msg and f"[{spec.lo:g}" in msg, msg  # the value, the range
        # the same refusal building the stage directly and loading JSON (NaN and inf too)
        with pytest.raises(InvalidParamsError, match=name):
            _STAGES[stage](**{name: value})
        try:
            text = json.dumps({stage: {name: value}})
        except TypeError:
            continue
        with pytest.raises(InvalidParamsError, match=name):
            Params.from_json(text)


@pytest.mark.parametrize("stage, low, high", [("face", "min_aspect_ratio", "max_aspect_ratio"),
                                              ("eyes", "min_center_offset", "max_center_offset"),
                                              ("mouth", "box_top", "box_bottom")])
def test_reversed_pairs_of_fields_are_refused(stage, low, high):
    d = _STAGES[stage]()
    with pytest.raises(InvalidParamsError, match=f"{stage}.{low} .* above {stage}.{high}"):
        Params().replace(**{stage: {low: getattr(d, high) + 0.1}})
    # moving both in one replace is fine
    p = Params().replace(**{stage: {low: getattr(d, high) + 0.1, high: getattr(d, high) + 0.2}})
    assert getattr(p, stage).__getattribute__(low) == pytest.approx(getattr(d, high) + 0.1)


def test_values_are_converted_to_the_declared_type():
    p = Params().replace(cleanup={"kernel_size": 5.0}, skin={"cb_range": [80, 130]},
                         eyes={"canny_low": 10})
    assert type(p.cleanup.kernel_size) is int and p.cleanup.kernel_size == 5
    assert p.skin.cb_range == (80.0, 130.0) and isinstance(p.skin.cb_range, tuple)
    assert type(p.eyes.canny_low) is float
    assert hash(facegen.SkinParams(cb_range=[80, 130])) == hash(p.skin)   # lists -> tuples
    assert Params.from_json(p.to_json()) == p


def test_cli_params_out_of_range_is_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"cleanup": {"kernel_size": 10 ** 6}}))
    img = tmp_path / "a.png"
    facegen.save_image(img, facegen.default_face())
    out = subprocess.run([sys.executable, "-m", "facegen", "analyze", str(img), "--params",
                          str(bad)], capture_output=True, text=True)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "cleanup.kernel_size" in lines[0] and "1000000" in lines[0] and "[1, 51]" in lines[0]


# ---------------------------------------------------------------- the sweeps (slow)


def _issue_values(spec: FieldSpec) -> list:
    """The cases: 0, -1, huge, NaN, inf; for pairs and vectors: reversed, negative,
    zero, NaN, inf, huge."""
    d = spec.default
    if isinstance(d, bool):
        return [0, -1]
    if isinstance(d, str):
        return ["", "bogus"]
    if isinstance(d, (int, float)):
        return [0, -1, 10 ** 6 if isinstance(d, int) else 1e12, math.nan, math.inf, -math.inf]
    if isinstance(d[0], tuple):
        return [tuple(tuple(v for _ in r) for r in d) for v in (0.0, math.nan, 1e12)]
    return [tuple(reversed(d)), tuple(-abs(v) - 1 for v in d), tuple(0 for _ in d),
            tuple(math.nan for _ in d), tuple(math.inf for _ in d), tuple(1e12 for _ in d)]


def _inside_values(spec: FieldSpec) -> list:
    """The ends of a range, the other choices, the other flag."""
    k = spec.kind
    if k == "bool":
        return [not spec.default]
    if k == "choice":
        return [c for c in spec.choices if c != spec.default]
    if k in ("float", "int"):
        return [spec.lo, 1e6 if spec.hi == math.inf else spec.hi]
    if k == "range":
        lo, hi = spec.lo, spec.hi
        eps = 1e-3 * (hi - lo)
        return [(lo, hi), (lo, lo + eps), (hi - eps, hi)]

    def fill(d, lo, hi, end):
        return tuple(fill(x, lo[i] if isinstance(lo, tuple) else lo,
                          hi[i] if isinstance(hi, tuple) else hi, end)
                     if isinstance(x, tuple) else
                     ((lo[i] if isinstance(lo, tuple) else lo) if end == 0 else
                      (hi[i] if isinstance(hi, tuple) else hi))
                     for i, x in enumerate(d))
    return [fill(spec.default, spec.lo, spec.hi, 0), fill(spec.default, spec.lo, spec.hi, 1)]


@pytest.fixture(scope="module")
def face_and_points():
    img = facegen.default_face()
    return img, facegen.analyze(img).points


def _run_one(img, points, base: Params, stage: str, name: str, value) -> str | None:
    """None when the case ends in a result or a FaceGenError (InvalidParamsError included);
    else what went wrong."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            p = base.replace(**{stage: {name: value}})
            if stage == "warp":
                r = facegen.generate(img, points, expression="happy", params=p)
            else:
                a = facegen.analyze(img, p)
                r = facegen.generate(img, a.points, expression="happy", params=p)
            assert r.image.shape == img.shape and r.image.dtype == img.dtype
        except FaceGenError as exc:
            if not str(exc).strip():
                return f"{type(exc).__name__} without a message"
        except Exception as exc:  # the point of the test
            return f"{type(exc).__name__}: {exc} at {traceback.format_exc().splitlines()[-3]}"
    if caught:
        w = caught[0]
        return f"warning {w.category.__name__}: {w.message} ({w.filename}:{w.lineno})"
    return None


@pytest.mark.slow
@pytest.mark.parametrize("stage", list(_STAGES))
def test_issue_sweep_gives_results_or_typed_errors(stage, face_and_points):
    """Every field of the stage to 0, -1, huge, NaN, inf, reversed/negative ranges: a result
    or a typed error, never an untyped exception, a RuntimeWarning or a huge allocation."""
    img, points = face_and_points
    bad = []
    for f in dataclasses.fields(_STAGES[stage]):
        for value in _issue_values(field_spec(stage, f.name)):
            why = _run_one(img, points, Params(), stage, f.name, value)
            if why:
                bad.append(f"{stage}.{f.name}={value!r}: {why}")
    assert not bad, "\n".join(bad)


@pytest.mark.slow
@pytest.mark.parametrize("base", ["default", "robust"])
@pytest.mark.parametrize("stage", list(_STAGES))
def test_every_value_inside_the_ranges_runs(stage, base, face_and_points):
    """The ends of every range (and every choice and flag) run on the astronaut, from the
    default and from the robust parameters: a result or a FaceGenError, no warning. Pairs of
    fields that must stay ordered (min <= max) are refused with InvalidParamsError, which
    is fine."""
    img, points = face_and_points
    start = facegen.params_for_mode(base)
    bad = []
    for f in dataclasses.fields(_STAGES[stage]):
        for value in _inside_values(field_spec(stage, f.name)):
            why = _run_one(img, points, start, stage, f.name, value)
            if why:
                bad.append(f"{stage}.{f.name}={value!r}: {why}")
    assert not bad, "\n".join(bad)


def test_workbench_sliders_are_clipped_to_the_ranges():
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "workbench"))
    try:
        import ui
    finally:
        sys.path.pop(0)
    args, kw = ui._within_spec("slider", "skin", "white_radius", (-1.0, 5.0), {"step": 0.1})
    assert args == (0.0, 1.0) and kw == {"step": 0.1}
    args, _ = ui._within_spec("slider", "face", "max_candidates", (0, 500), {})
    assert args == (1, 100) and all(type(a) is int for a in args)
    args, _ = ui._within_spec("slider", "skin", "cb_range", (0.0, 400.0), {})
    assert args == (0.0, 255.0)
    _, kw = ui._within_spec("number_input", "warp", "ring_points", (), {"step": 1})
    assert kw == {"step": 1, "min_value": 6, "max_value": 256}
    _, kw = ui._within_spec("number_input", "warp", "contour_scale", (), {})
    assert kw == {"min_value": 0.5}                     # inf allowed: no upper bound
    assert ui._within_spec("checkbox", "skin", "use_cbcr", (), {}) == ((), {})
