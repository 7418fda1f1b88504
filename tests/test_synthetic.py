"""facegen.synthetic: determinism, exact truth on the drawn features, the committed set."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from facegen.cli import main
from facegen.data import SYNTHETIC_DIR as SYNTHETIC
from facegen.errors import InvalidParamsError
from facegen.params import MouthParams, SkinParams
from facegen.points import CORRECTION_POINTS, LOCATED_POINTS, correction_points
from facegen.tools.synthetic import (
    MONK_TONES,
    kelvin_gains,
    load_face,
    load_set,
    render_face,
    sample_params,
    write_face,
)


# --- independent oracles of the paper's colour rules (PAPER_NOTES 2.1, Eq. 4, 6, 8, 9) -----
def _rgb(img):
    f = img.astype(np.float64)
    return f[..., 0], f[..., 1], f[..., 2]


def paper_skin(img):
    R, G, B = _rgb(img)
    s = np.maximum(R + G + B, 1e-9)
    r, g = R / s, G / s
    a, b, c = SkinParams.locus_upper
    up = a * r * r + b * r + c
    a, b, c = SkinParams.locus_lower
    lo = a * r * r + b * r + c
    white = (r - 0.33) ** 2 + (g - 0.33) ** 2 >= SkinParams.white_radius ** 2
    eq4 = (g > lo) & (g < up) & white & (R > G) & (G > B) & (R - G > SkinParams.min_r_minus_g)
    cb = 128 + (-37.797 * R - 74.203 * G + 112.0 * B) / 255
    cr = 128 + (112.0 * R - 93.786 * G - 18.214 * B) / 255
    eq6 = (cb > 90) & (cb < 120) & (cr > 120) & (cr < 173)
    return eq4 & eq6


def paper_lip(img):
    R, G, B = _rgb(img)
    s = np.maximum(R + G + B, 1e-9)
    r, g = R / s, G / s
    a, b, c = MouthParams.lip_locus_upper
    up = a * r * r + b * r + c
    a, b, c = MouthParams.lip_locus_lower
    lo = a * r * r + b * r + c
    return (g > lo) & (g < up) & (R - G > 30) & (R - B > 30) & (G > 20) & (B > 20)


def cr_of(img):
    R, G, B = _rgb(img)
    return 128 + (112.0 * R - 93.786 * G - 18.214 * B) / 255


def test_oracle_pixels():
    # a mid skin tone is skin; grey (white circle), a too-dark brown (R-G <= 15) are not
    assert paper_skin(np.array([[[160, 126, 86]]], np.uint8))[0, 0]
    assert not paper_skin(np.array([[[128, 128, 128]]], np.uint8))[0, 0]
    assert not paper_skin(np.array([[[58, 49, 42]]], np.uint8))[0, 0]
    assert paper_lip(np.array([[[150, 85, 75]]], np.uint8))[0, 0]
    assert not paper_lip(np.array([[[150, 80, 80]]], np.uint8))[0, 0]   # g below the locus


def _px(img, xy):
    x, y = xy
    return img[int(round(y)), int(round(x))]


def _near(mask, xy, radius):
    """Whether mask has a True pixel within radius px of (x, y)."""
    x, y = xy
    h, w = mask.shape
    r0, r1 = max(0, int(y - radius)), min(h, int(y + radius) + 2)
    c0, c1 = max(0, int(x - radius)), min(w, int(x + radius) + 2)
    rr, cc = np.nonzero(mask[r0:r1, c0:c1])
    return bool(rr.size) and bool((np.hypot(rr + r0 - y, cc + c0 - x) <= radius).any())


@pytest.fixture(scope="module")
def faces():
    """A few faces across the variations, rendered once."""
    return {
        "easy": render_face(4, width=480, roll_deg=0.0),
        "rolled": render_face(2, preset="hard", width=420, roll_deg=8.0, beard=True),
        "dark_glasses": render_face(6, preset="hard", width=440, monk=9, glasses=True,
                                    hair_forehead=True),
        "light": render_face(9, preset="all", width=400, monk=2, roll_deg=-5.0),
    }


# --- parameters and determinism -------------------------------------------------------------
def test_same_seed_same_bytes_different_seed_differs():
    a, b = render_face(11, width=300), render_face(11, width=300)
    assert a.image.tobytes() == b.image.tobytes()
    assert a.points.to_json() == b.points.to_json()
    assert np.array_equal(a.mask, b.mask)
    c = render_face(12, width=300)
    assert a.image.tobytes() != c.image.tobytes()


def test_override_changes_only_what_it_names():
    base, dark = sample_params(5), sample_params(5, monk=9)
    assert dark.monk == 9 and dark.skin_rgb == MONK_TONES[9]
    diff = {f for f in base.to_dict() if base.to_dict()[f] != dark.to_dict()[f]}
    assert diff == {"monk", "skin_rgb"}
    wide = sample_params(5, width=1000)
    assert (wide.width, wide.height) == (1000, 1250)


def test_presets_vary_what_the_issue_says():
    easy = [sample_params(s) for s in range(40)]
    hard = [sample_params(s, preset="hard") for s in range(40)]
    every = [sample_params(s, preset="all") for s in range(200)]
    assert {p.monk for p in easy} <= {5, 6, 7}
    assert not any(p.beard or p.glasses or p.hair_forehead for p in easy)
    assert {p.background for p in easy} == {"plain"}
    assert all(0.95 <= p.brightness <= 1.1 for p in easy)
    assert all(p.cases for p in hard)
    assert any(p.monk >= 9 for p in hard) and any(p.monk <= 3 for p in hard)
    assert {p.background for p in hard} == {"plain", "textured", "skin"}
    assert any(p.beard for p in hard) and any(p.glasses for p in hard)
    assert any(p.brightness < 0.65 for p in hard)
    assert {p.monk for p in every} == set(range(1, 11))
    assert {p.hair_color for p in every} >= {"black", "brown", "blond", "grey"}
    assert min(p.width for p in every) < 300 and max(p.width for p in every) > 1800


def test_bad_parameters_are_refused():
    with pytest.raises(InvalidParamsError, match="preset"):
        sample_params(0, preset="medium")
    with pytest.raises(InvalidParamsError, match="unknown synthetic parameter"):
        render_face(0, moustache=True)
    with pytest.raises(InvalidParamsError, match="monk"):
        render_face(0, monk=11)
    with pytest.raises(InvalidParamsError, match="roll"):
        render_face(0, roll_deg=45)
    with pytest.raises(InvalidParamsError, match="seed"):
        render_face(-1)
    with pytest.raises(InvalidParamsError, match="brightness must be a number"):
        render_face(0, brightness="bright")
    with pytest.raises(InvalidParamsError, match="brightness must lie within"):
        render_face(0, brightness=0.0)
    with pytest.raises(InvalidParamsError, match="beard must be true or false"):
        render_face(0, beard=1)
    with pytest.raises(InvalidParamsError, match="cases"):
        render_face(0, cases=("sunburn",))


def test_kelvin_gains():
    assert np.allclose(kelvin_gains(6500), 1.0)
    warm, cool = kelvin_gains(3000), kelvin_gains(9000)
    assert warm[0] > warm[1] > warm[2]
    assert cool[2] > cool[1] and cool[0] < 1.0


# --- the truth lies on the drawn features ---------------------------------------------------
def test_every_point_is_there_and_corrections_follow_table1(faces):
    for f in faces.values():
        assert set(f.points) == set(LOCATED_POINTS) | set(CORRECTION_POINTS)
        assert {m.source for m in f.points.meta.values()} == {"truth"}
        located = {n: f.points[n] for n in LOCATED_POINTS}
        for n, xy in correction_points(located).items():
            assert f.points[n] == pytest.approx(xy)


def test_pupil_centre_is_dark_and_inside_the_iris(faces):
    for f in faces.values():
        grey = f.image.astype(float).mean(axis=2)
        skin_level = grey[f.mask].mean()
        for xy in f.extras["pupils"]:
            assert grey[int(round(xy[1])), int(round(xy[0]))] < min(50, 0.6 * skin_level)
            assert _px(f.layers["pupils"], xy)
        # the pupils sit midway between the eye corners
        for side, xy in zip("rl", f.extras["pupils"], strict=True):
            mid = 0.5 * (f.points.xy(f"eye_{side}_inner") + f.points.xy(f"eye_{side}_outer"))
            assert abs(mid[0] - xy[0]) < 0.5 + 0.2 * abs(f.params.roll_deg)


def test_eye_points_bound_the_white_of_the_eye(faces):
    for f in faces.values():
        eye = f.layers["sclera"] | f.layers["iris"] | f.layers["pupils"]
        for side in "rl":
            for k in ("inner", "outer", "top", "bottom"):
                assert _near(eye, f.points[f"eye_{side}_{k}"], 1.6), (f.name, side, k)
            # the opening lies between top and bottom: a pixel outside it is not eye
            top, bottom = f.points.xy(f"eye_{side}_top"), f.points.xy(f"eye_{side}_bottom")
            above = top + (top - bottom) / np.linalg.norm(top - bottom) * 3
            assert not _px(eye, above)


def test_brow_points_are_on_the_brow(faces):
    for f in faces.values():
        grey = f.image.astype(float).mean(axis=2)
        for side in "rl":
            for k in ("inner", "outer", "top"):
                assert _near(f.layers["brows"], f.points[f"brow_{side}_{k}"], 2.0), (f.name, k)
            # just under the upper point the brow is darker than the forehead skin
            top = f.points.xy(f"brow_{side}_top")
            down = np.array([-math.sin(math.radians(f.params.roll_deg)),
                             math.cos(math.radians(f.params.roll_deg))])
            on = grey[tuple(np.round(top + 2.5 * down)[::-1].astype(int))]
            assert _px(f.layers["brows"], top + 2.5 * down)
            eye_top = f.points.xy(f"eye_{side}_top")
            skin = grey[tuple(np.round(0.5 * (top + eye_top))[::-1].astype(int))]
            assert on < skin - 10
            # the top is the highest brow pixel (unrolled faces)
            if f.params.roll_deg == 0:
                rows = np.nonzero(f.layers["brows"][:, :])[0]
                assert abs(rows.min() - top[1]) < 1.5


def test_lip_points_are_on_lip_coloured_pixels(faces):
    f = faces["easy"]
    lip = paper_lip(f.image)
    for n in ("mouth_top", "mouth_bottom", "mouth_r_upper", "mouth_l_upper", "mouth_r_lower",
              "mouth_l_lower"):
        xy = f.points.xy(n)
        inward = f.points.xy("mouth_center") - xy
        inside = xy + 2.0 * inward / np.linalg.norm(inward)
        assert _px(lip, inside), n
        assert _near(f.layers["lips"], xy, 1.2), n
        outside = xy - 3.0 * inward / np.linalg.norm(inward)
        assert not _px(f.layers["lips"], outside), n
    for n in ("mouth_r_corner", "mouth_l_corner"):
        assert _near(f.layers["lips"], f.points[n], 2.0)
    # lips are clearly redder than the skin
    cr = cr_of(f.image)
    assert cr[f.layers["lips"]].mean() > cr[f.mask & ~f.layers["lips"]].mean() + 8


def test_nose_points(faces):
    f = faces["easy"]
    nos = f.layers["nostrils"]
    rows, cols = np.nonzero(nos)
    nc = f.points.xy("nose_center")
    assert abs(rows.max() - nc[1]) <= 1.0           # lowest nostril pixel
    assert abs(0.5 * (cols.min() + cols.max()) - nc[0]) <= 1.0
    grey = f.image.astype(float).mean(axis=2)
    for side, sign in (("r", -1), ("l", 1)):
        wing = f.points.xy(f"nose_{side}_wing")
        # the ala's crease line is darker than the cheek just outside it
        outside = wing + np.array([sign * 5.0, 0])
        assert _px(grey, wing) < _px(grey, outside) - 8
        assert abs(wing[0] - nc[0]) > abs(cols.min() - nc[0])      # outside the nostrils
        bridge = f.points.xy(f"nose_{side}_bridge")
        eye_y = np.mean([f.points[f"eye_{s}_{k}"][1] for s in "rl" for k in ("inner", "outer")])
        assert bridge[1] == pytest.approx(0.5 * (eye_y + nc[1]))
        # the side shadow starts at the bridge point: darker just outside than just inside
        assert _px(grey, bridge + [sign * 3, 0]) < _px(grey, bridge - [sign * 2, 0]) - 3


def test_ellipse_and_mask(faces):
    for f in faces.values():
        e = f.ellipse
        th = math.radians(e["angle"])
        h, w = f.mask.shape
        yy, xx = np.mgrid[0:h, 0:w].astype(float)
        dx, dy = xx - e["center"][0], yy - e["center"][1]
        u = dx * math.cos(th) + dy * math.sin(th)
        v = -dx * math.sin(th) + dy * math.cos(th)
        inside = (u / e["axes"][0]) ** 2 + (v / e["axes"][1]) ** 2 <= 1.0
        pts = f.points.array(LOCATED_POINTS)
        pu = (pts[:, 0] - e["center"][0]) * math.cos(th) + (pts[:, 1] - e["center"][1]) * \
            math.sin(th)
        pv = -(pts[:, 0] - e["center"][0]) * math.sin(th) + (pts[:, 1] - e["center"][1]) * \
            math.cos(th)
        assert ((pu / e["axes"][0]) ** 2 + (pv / e["axes"][1]) ** 2 <= 1.0 + 1e-9).all()
        # the mask is the oval minus the hair: inside the ellipse, most of it, none of the hair
        assert (f.mask & ~inside).sum() <= 0.002 * inside.sum()
        assert 0.55 * inside.sum() < f.mask.sum() < 1.0 * inside.sum()
        assert not (f.mask & f.layers["hair"]).any()
        # face_bottom: the chin, the far end of the ellipse's vertical axis
        fb = f.points.xy("face_bottom")
        assert np.allclose(fb, [e["center"][0] - math.sin(th) * e["axes"][1],
                                e["center"][1] + math.cos(th) * e["axes"][1]])
    f = faces["easy"]
    if f.params.roll_deg == 0:
        assert abs(np.nonzero(f.mask)[0].max() - f.points["face_bottom"][1]) <= 1.0


def test_roll_rotates_the_points_exactly():
    flat = render_face(3, width=360, roll_deg=0.0)
    rolled = render_face(3, width=360, roll_deg=7.0)
    c = np.array(flat.ellipse["center"])
    th = math.radians(7.0)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    for n in LOCATED_POINTS:
        expect = (flat.points.xy(n) - c) @ rot.T + c
        assert np.allclose(rolled.points.xy(n), expect, atol=1e-6), n
    # and the drawing turned with them: the rolled pupil is dark where the rotation says
    grey = rolled.image.astype(float).mean(axis=2)
    for xy in rolled.extras["pupils"]:
        assert grey[int(round(xy[1])), int(round(xy[0]))] < 50


def test_easy_faces_are_workable_for_the_paper():
    """Easy faces: the face's skin passes Eq. 4 and 6, the hair and background do not, and the
    lips pass Eq. 8-9."""
    import cv2

    for seed in (0, 7, 13):
        f = render_face(seed, width=400)
        skin = paper_skin(f.image)
        feats = np.zeros(f.mask.shape, np.uint8)
        for k in ("brows", "lips", "sclera", "iris", "pupils", "nostrils"):
            feats |= f.layers[k].astype(np.uint8)
        feats = cv2.dilate(feats, np.ones((9, 9), np.uint8)) > 0
        assert skin[f.mask & ~feats].mean() > 0.97, seed
        assert skin[f.layers["hair"]].mean() < 0.02, seed
        bg = ~f.mask & ~f.layers["hair"]
        bg[int(0.75 * bg.shape[0]):] = False          # shoulders and neck are below
        assert skin[bg].mean() < 0.12, seed           # (ears and neck are skin)
        assert paper_lip(f.image)[f.layers["lips"]].mean() > 0.9, seed


def test_hard_faces_contain_the_failure_cases():
    dark = render_face(1, preset="hard", width=320, monk=10)
    light = render_face(1, preset="hard", width=320, monk=1, color_temp_k=6500.0)
    assert paper_skin(dark.image)[dark.mask].mean() < 0.2
    assert paper_skin(light.image)[light.mask].mean() < 0.2
    # a skin-coloured backdrop: the top strip of the image (above the head) is skin
    sk = render_face(1, preset="hard", width=320, background="skin")
    top = int(0.08 * sk.image.shape[0])
    assert not sk.layers["hair"][:top].any()
    assert paper_skin(sk.image)[:top].mean() > 0.5
    plain = render_face(1, preset="hard", width=320, background="plain")
    assert paper_skin(plain.image)[:top].mean() < 0.01


# --- files, the committed set, the CLI -------------------------------------------------------
def test_write_and_load_roundtrip(tmp_path):
    f = render_face(8, width=300)
    png = write_face(f, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f"{f.name}.png", f"{f.name}.json", f"{f.name}_mask.png", f"{f.name}_params.json"])
    g = load_face(png)
    assert np.array_equal(g.image, f.image) and np.array_equal(g.mask, f.mask)
    assert g.params == f.params
    assert g.ellipse == f.ellipse
    for n in f.points:
        assert g.points[n] == pytest.approx(f.points[n], abs=1e-3)
    data = json.loads(png.with_suffix(".json").read_text())
    assert set(data["image"]) >= {"face_ellipse", "params", "width", "height"}


def test_committed_set_matches_the_generator():
    if not (SYNTHETIC / "easy").is_dir():
        pytest.skip("data_synthetic/ is absent")
    easy = list(load_set("easy"))
    hard = list(load_set("hard"))
    assert len(easy) >= 15 and len(hard) >= 15
    assert all(f.params.preset == "easy" for f in easy)
    for f in (easy[0], hard[1]):
        fresh = render_face(f.params.seed, preset=f.params.preset)
        # same machine: identical; another CPU's float32 exp/sqrt may flip a rounding here
        # and there, so allow one grey level on a few pixels, never a different picture
        diff = np.abs(fresh.image.astype(int) - f.image.astype(int))
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3, f.name
        assert (fresh.mask != f.mask).mean() < 1e-4, f.name
        for n in f.points:
            assert fresh.points[n] == pytest.approx(f.points[n], abs=1e-3), n
    with pytest.raises(InvalidParamsError, match="no synthetic set"):
        list(load_set("nonexistent"))


def test_synth_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "set"
    assert main(["synth", "--n", "2", "--seed", "5", "--preset", "hard", "--out", str(out),
                 "--set", "width=260"]) == 0
    pngs = sorted(p for p in out.glob("*.png") if not p.stem.endswith("_mask"))
    assert [p.name for p in pngs] == ["hard_0005.png", "hard_0006.png"]
    first = pngs[0].read_bytes()
    f = load_face(pngs[0])
    assert f.image.shape == (325, 260, 3)
    assert "hard_0005.png" in capsys.readouterr().out
    assert main(["synth", "--n", "1", "--seed", "5", "--preset", "hard", "--out", str(out),
                 "--set", "width=260", "--quiet"]) == 0
    assert pngs[0].read_bytes() == first
    assert main(["synth", "--n", "1", "--out", str(out), "--set", "monk=12"]) == 1
    assert "monk" in capsys.readouterr().err
