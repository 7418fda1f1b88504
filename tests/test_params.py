from __future__ import annotations

import pytest

import facegen
from facegen import InvalidParamsError, Params, SkinParams


def test_defaults_are_the_paper_numbers():
    p = Params()
    assert p.skin.locus_upper == (-1.3767, 1.0743, 0.1452)  # Soriano, not the misprint
    assert p.skin.locus_lower == (-0.776, 0.5601, 0.1766)
    assert p.skin.white_radius == 0.02 and p.skin.cb_range == (90.0, 120.0)
    assert p.face.aspect_ratio == 1.1 and p.cleanup.kernel_size == 3
    assert p.mouth.eta_factor == 0.95 and p.warp.cubic_a == -1.0


def test_json_roundtrip_and_hashable(tmp_path):
    p = Params().replace(skin={"cb_range": (85, 125), "white_radius": 0.03},
                         face={"aspect_ratio": 1.05})
    assert p != Params() and hash(p) != hash(Params())
    q = Params.from_json(p.to_json())
    assert q == p and hash(q) == hash(p)
    path = tmp_path / "p.json"
    p.to_json(path)
    assert Params.from_json(path) == p
    assert Params.from_json(str(path)) == p
    assert {p: 1}[q] == 1


def test_partial_json_keeps_defaults():
    p = Params.from_json('{"skin": {"white_radius": 0.05}}')
    assert p.skin.white_radius == 0.05 and p.skin.cb_range == SkinParams().cb_range


@pytest.mark.parametrize("text, match", [
    ('{"skn": {}}', "unknown stage"),
    ('{"skin": {"radius": 1}}', "unknown parameter"),
    ('{"skin": {"cb_range": [1, 2, 3]}}', "list of 2"),
    ('{"skin": {"white_radius": "big"}}', "number"),
    ('{"cleanup": {"kernel_size": 3.5}}', "whole number"),
    ('{"skin": {"use_cbcr": 1}}', "true or false"),
    ("{not json", "not valid JSON"),
])
def test_bad_params_are_refused(text, match):
    with pytest.raises(InvalidParamsError, match=match):
        Params.from_json(text)


# --- the modes -------------------------------------------------------------------------------

def test_paper_mode_turns_every_departure_off():
    p = Params.paper()
    assert p.cleanup.reference_size == 0
    assert (p.face.length_mode, p.face.neck_mode, p.face.margin) == ("ratio", "ellipse", 0.0)
    assert not p.face.reject_frame and not p.face.prior_check
    assert p.eyes.search_fraction == 0.4 and p.eyes.max_width_to_height == 2.5
    assert abs(p.eyes.max_height_to_width - 2 / 3) < 1e-12
    assert p.detect.prior == "none" and p.skin.constancy == "none" and not p.skin.adaptive
    assert not p.points.consistency
    r = Params.robust()
    assert r.detect.prior == "haar" and r.points.consistency and r.skin.adaptive
    # the robust mode is today's defaults plus its own steps only
    assert r.replace(detect={"prior": "none", "roll_step": 0.0}, work={"derotate": False},
                     skin={"constancy": "none", "adaptive": False,
                                                     "constancy_strength": 1.0,
                                                     "constancy_below": 0.0},
                     points={"consistency": False}, face={"prior_check": False},
                     mouth={"chin": "edge", "chin_expected": 0.5,
                            "chin_search": (0.25, 0.95)}) == Params.classic()
    assert facegen.params_for_mode("paper") == p
    with pytest.raises(InvalidParamsError, match="unknown mode 'fast'"):
        facegen.params_for_mode("fast")
    for mode in facegen.MODES:
        q = facegen.params_for_mode(mode)
        assert Params.from_json(q.to_json()) == q

