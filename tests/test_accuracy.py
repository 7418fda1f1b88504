"""Accuracy of the located points, measured with facegen.evaluate.

* synthetic easy set: every located point found on every face, each group's normalised mean
  error (NME, % of the reference's outer-eye-corner distance) <= 4 %;
* skimage astronaut against its 68 dlib points: each group <= 10 %;
* synthetic hard set and the dev photos: the figures are printed (``pytest -s``) and each
  face's points are drawn into test-artifacts/; no exception other than FaceNotFoundError or
  FeatureNotFoundError; a face on half the hard set and on every dev photo, and the median
  eye error of the faces found within bounds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import facegen
from facegen import FaceNotFoundError, FeatureNotFoundError, FeaturePoints, draw
from facegen.io import load_image
from facegen.points import LOCATED_POINTS
from facegen.tools import evaluate

GROUPS = ("brows", "eyes", "nose", "mouth")
SYNTH = Path(__file__).resolve().parent.parent / "data_synthetic"


def _synthetic(name):
    from facegen.tools.synthetic import load_set

    if not (SYNTH / name).is_dir():
        pytest.skip(f"data_synthetic/{name} is absent")
    return list(load_set(name))


def _draw(img, pred, ref, path: Path) -> None:
    """The reference points as green dots, the found ones as red crosses."""
    r = max(2, img.shape[1] // 300)
    im = draw.draw_points(img, ref, names=LOCATED_POINTS, color=(0, 255, 0), radius=r)
    im = draw.draw_points(im, pred, names=LOCATED_POINTS, color=(255, 0, 0), radius=r,
                          marker="cross")
    facegen.save_image(path, im)


def _run(img):
    """Points found (partial allowed) and the first error, or raises on anything else."""
    try:
        a = facegen.analyze(img, partial=True)
    except FaceNotFoundError as exc:
        return FeaturePoints(), exc
    return a.points, (a.errors[0] if a.errors else None)


def _median_nme(scores, group: str) -> float:
    """The median NME of ``group`` over the faces where it was scored (inf when none)."""
    vals = [sc["groups"][group]["nme"] for sc in scores if group in sc["groups"]]
    vals = [v for v in vals if np.isfinite(v)]
    return float(np.median(vals)) if vals else float("inf")


def _table(rows, title):
    lines = [title, f"{'face':18s} " + " ".join(f"{g:>7s}" for g in GROUPS + ("face",))
             + "  missing"]
    for name, sc, err in rows:
        if sc is None:
            lines.append(f"{name:18s} no face: {err}")
            continue
        vals = " ".join(f"{sc['groups'][g]['nme']:7.1f}" if g in sc["groups"] else "      -"
                        for g in GROUPS + ("face",))
        miss = sum(v["n_ref"] - v["n_found"] for v in sc["groups"].values())
        lines.append(f"{name:18s} {vals}  {miss}" + (f"  ({err.rule})" if err else ""))
    print("\n".join(lines))


def test_easy_set_every_point_and_nme_within_4_percent(artifacts):
    faces = _synthetic("easy")
    rows, per_group = [], {g: [] for g in GROUPS}
    for k, f in enumerate(faces):
        a = facegen.analyze(f.image)            # raises if any feature gives up
        assert a.points.missing(LOCATED_POINTS) == [], f"easy face {k}"
        sc = evaluate.score(a.points, f.points)
        for g in GROUPS:
            assert sc["groups"][g]["missing_rate"] == 0.0
            per_group[g].append(sc["groups"][g]["nme"])
        rows.append((f"easy {k}", sc, None))
        if k < 4:
            _draw(f.image, a.points, f.points, artifacts / f"features_easy_{k}.png")
    _table(rows, "synthetic easy set, NME % of the outer-eye distance")
    means = {g: float(np.mean(v)) for g, v in per_group.items()}
    print("mean", means)
    for g in GROUPS:
        assert means[g] <= 4.0, (g, means[g])


def test_astronaut_within_10_percent(astronaut, astronaut_ref68, artifacts):
    ref = FeaturePoints.from_ibug68(astronaut_ref68)
    a = facegen.analyze(astronaut)
    sc = evaluate.score(a.points, ref)
    _table([("astronaut", sc, None)], "astronaut vs dlib 68 points, NME %")
    _draw(astronaut, a.points, ref, artifacts / "features_astronaut.png")
    for g in GROUPS:
        assert sc["groups"][g]["missing_rate"] == 0.0, g
        assert sc["groups"][g]["nme"] <= 10.0, (g, sc["groups"][g]["nme"])


def test_hard_set_figures_and_no_crash(artifacts):
    rows = []
    for k, f in enumerate(_synthetic("hard")):
        pts, err = _run(f.image)
        assert err is None or isinstance(err, (FeatureNotFoundError, FaceNotFoundError))
        sc = evaluate.score(pts, f.points) if len(pts) else None
        rows.append((f"hard {k}", sc, err))
        if k < 4 and len(pts):
            _draw(f.image, pts, f.points, artifacts / f"features_hard_{k}.png")
    _table(rows, "synthetic hard set, NME % (figures for the issue note)")
    found = [sc for _, sc, _ in rows if sc is not None]
    assert len(rows) == 20 and len(found) >= 10, f"a face on {len(found)} of {len(rows)}"
    assert _median_nme(found, "eyes") <= 5.0     # 2.4 % with the defaults


@pytest.mark.slow
def test_dev_faces_figures_and_no_crash(dev_faces, artifacts):
    rows = []
    for path, p68 in dev_faces:
        img = load_image(path)
        ref = FeaturePoints.from_ibug68(p68)
        pts, err = _run(img)
        assert err is None or isinstance(err, (FeatureNotFoundError, FaceNotFoundError))
        sc = evaluate.score(pts, ref) if len(pts) else None
        rows.append((path.stem, sc, err))
        _draw(img, pts, ref, artifacts / f"features_{path.stem}.png")
    _table(rows, "dev faces vs dlib 68 points, NME % (figures for the issue note)")
    found = [sc for _, sc, _ in rows if sc is not None]
    assert len(found) == len(dev_faces), "a dev face whose face was not found"
    assert _median_nme(found, "eyes") <= 20.0    # 10.6 % with the defaults


# --- the three modes ------------------------------------------------------------------------------

def _mode_scores(faces, params):
    """Per face: (found every located point, mean NME %, per-group NME %)."""
    rows = []
    for img, ref in faces:
        try:
            a = facegen.analyze(img, params, partial=True)
        except FaceNotFoundError:
            rows.append((False, float("inf"), {}))
            continue
        sc = evaluate.score(a.points, ref)
        rows.append((not a.points.missing(LOCATED_POINTS), sc["all"]["nme"],
                     {g: v["nme"] for g, v in sc["groups"].items()}))
    return rows


def _pool(faces, params):
    pred = {}
    refs = {}
    for i, (img, ref) in enumerate(faces):
        try:
            pred[str(i)] = facegen.analyze(img, params, partial=True).points
        except FaceNotFoundError:
            pred[str(i)] = FeaturePoints()
        refs[str(i)] = ref
    table = evaluate.evaluate_pairs([(k, pred[k], refs[k]) for k in pred])
    return evaluate.summarize(table)


@pytest.mark.slow
def test_robust_mode_on_the_dev_faces(dev_faces):
    """Real photos, the issue's target (measured: robust finds every point on 12 of 12, 11
    of them with a mean error <= 10 %, 7.0 % on average over those; the classic mode 4 of
    12)."""
    faces = [(load_image(p), FeaturePoints.from_ibug68(r)) for p, r in dev_faces]
    robust = _mode_scores(faces, facegen.Params.robust())
    classic = _mode_scores(faces, facegen.Params.classic())
    found = [nme for ok, nme, _ in robust if ok]
    good = [nme for nme in found if nme <= 10]
    assert len(found) == len(faces)
    assert len(good) >= 11, [round(n, 1) for n in found]
    assert np.mean(good) <= 8.0
    assert len(good) > sum(ok and nme <= 10 for ok, nme, _ in classic)
    assert np.mean(found) < np.mean([n for ok, n, _ in classic if ok])


@pytest.mark.slow
def test_robust_mode_on_the_synthetic_sets():
    """The issue's targets. Hard set: every point on >= 95 % of the faces, each group
    <= 6 % (measured: 20 of 20; 3.9-5.4 %). Easy set: no group worse than the classic
    mode's (measured: robust 2.05 / 1.89 / 1.20 / 0.59 / 0.79 against 2.42 / 2.26 / 1.21 /
    0.63 / 1.35 for brows / eyes / nose / mouth / chin)."""
    hard = [(f.image, f.points) for f in _synthetic("hard")]
    rows = _mode_scores(hard, facegen.Params.robust())
    assert sum(ok for ok, _, _ in rows) >= 0.95 * len(rows)
    s = _pool(hard, facegen.Params.robust())
    for g in ("brows", "eyes", "nose", "mouth", "face"):
        assert s.loc[g, "nme"] <= 6.0, (g, s.loc[g, "nme"])
    easy = [(f.image, f.points) for f in _synthetic("easy")]
    r_easy = _pool(easy, facegen.Params.robust())
    d_easy = _pool(easy, facegen.Params.classic())
    for g in ("brows", "eyes", "nose", "mouth", "face", "all"):
        assert r_easy.loc[g, "nme"] <= d_easy.loc[g, "nme"] + 0.005, \
            (g, r_easy.loc[g, "nme"], d_easy.loc[g, "nme"])
    assert r_easy.loc["all", "missing_rate"] == 0


def test_robust_mode_on_the_astronaut(astronaut, astronaut_ref68):
    ref = FeaturePoints.from_ibug68(astronaut_ref68)
    a = facegen.analyze(astronaut, facegen.Params.robust())
    sc = evaluate.score(a.points, ref)["groups"]
    for g in ("brows", "eyes", "nose", "mouth", "face"):
        assert sc[g]["nme"] <= 6.0, (g, sc[g]["nme"])
