"""Scoring predicted feature points against references.

A reference is any point set :func:`facegen.read_points` reads: our JSON (e.g. the synthetic
truth), a 68-point set (iBUG ``.pts``, a JSON list of 68 ``[x, y]``, ``{"points68": [...]}``)
mapped through FEATURE_POINTS.md, or a points CSV. Per group (brows, eyes, nose, mouth and the
face's lower edge) we report

* the **normalised mean error** (NME): the mean Euclidean distance between predicted and
  reference points, divided by the distance between the reference's two outer eye corners
  (``eye_r_outer``-``eye_l_outer``), in percent; only points present in both sets count;
* the **missing rate**: the share of reference points the prediction does not have, in percent.

Reference points whose source is ``"estimated"`` (the nose bridge points of a 68-point set,
which that scheme does not have) are left out of both. By default only the located points are
scored; the Table 1 correction points are derived from them and would count their errors twice
(``include_corrections=True`` scores them too).

Examples
--------
>>> from facegen import evaluate                                    # doctest: +SKIP
>>> evaluate.score("pred.json", "truth.json")["groups"]["eyes"]     # doctest: +SKIP
{'nme': 2.1, 'missing_rate': 0.0, 'n_ref': 8, 'n_found': 8, 'max': 3.4}
>>> table = evaluate.evaluate_dirs(images="data_synthetic/easy",
...                                refs="data_synthetic/easy")     # doctest: +SKIP
>>> evaluate.summarize(table)                                       # doctest: +SKIP
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from facegen.errors import FaceGenError, InvalidParamsError
from facegen.points import LOCATED_POINTS, POINT_SPECS, FeaturePoints, read_points

__all__ = [
    "EVAL_GROUPS",
    "FAILURE_THRESHOLD",
    "POINT_COLUMNS",
    "auc",
    "by_image",
    "ced",
    "ced_figure",
    "ced_table",
    "evaluate_dirs",
    "evaluate_pairs",
    "face_errors",
    "face_metrics",
    "failure_rate",
    "format_summary",
    "format_face_metrics",
    "match_files",
    "normalizer",
    "plot_summary",
    "point_table",
    "score",
    "summarize",
    "summary_figure",
]

#: The groups reported, in order ("face" is the lower edge of the face, face_bottom).
EVAL_GROUPS: tuple[str, ...] = ("brows", "eyes", "nose", "mouth", "face")

#: NME (% of the outer-eye distance) above which a face counts as failed (FR@10 %, AUC@10 %).
FAILURE_THRESHOLD = 10.0

#: Columns of the per-point table.
POINT_COLUMNS = ["image", "name", "group", "ref_x", "ref_y", "pred_x", "pred_y", "found",
                 "error_px", "error_pct", "ref_source", "pred_source", "normalizer", "status"]

_IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
_POINT_EXTS = (".json", ".pts", ".csv")
# parts of a file name that are not part of the face's id
_STEM_SUFFIXES = (".ibug68", ".points", "_points", ".truth", ".pred")
_SKIP_SUFFIXES = ("_mask", "_params")


def as_points(points: Any, what: str) -> FeaturePoints:
    if isinstance(points, FeaturePoints):
        return points
    if isinstance(points, (str, Path)):
        return read_points(points)
    if isinstance(points, Mapping):
        if "points" in points or "points68" in points:
            return FeaturePoints.from_dict(points)
        return FeaturePoints(points)
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        arr = None
    if arr is not None and arr.shape == (68, 2):
        return FeaturePoints.from_ibug68(arr)
    raise InvalidParamsError(
        f"the {what} must be FeaturePoints, a points file, a dict name -> [x, y] or 68 [x, y]; "
        f"got {type(points).__name__}")


def normalizer(ref: Any) -> float:
    """Distance between the outer eye corners of the reference, pixels.

    Parameters
    ----------
    ref : FeaturePoints, path or mapping
        Must hold ``eye_r_outer`` and ``eye_l_outer``.

    Returns
    -------
    float

    Raises
    ------
    InvalidParamsError
        The reference lacks an outer eye corner, or the two coincide.
    """
    ref = as_points(ref, "reference")
    missing = [n for n in ("eye_r_outer", "eye_l_outer") if n not in ref]
    if missing:
        raise InvalidParamsError(
            f"the reference has no {' and '.join(missing)}; the error is normalised by the "
            "distance between the outer eye corners, so give a reference that has both")
    d = float(np.hypot(*(ref.xy("eye_r_outer") - ref.xy("eye_l_outer"))))
    if not d > 0:
        raise InvalidParamsError("the reference's outer eye corners coincide; check the file")
    return d


def point_names(include_corrections: bool, names: Iterable[str] | None) -> list[str]:
    if names is not None:
        out = list(names)
        unknown = [n for n in out if n not in POINT_SPECS]
        if unknown:
            raise InvalidParamsError(f"unknown point name(s) {', '.join(unknown)}")
        return out
    out = list(LOCATED_POINTS)
    if include_corrections:
        out += [n for n, s in POINT_SPECS.items() if s.correction]
    return out


def point_table(pred: Any, ref: Any, *, image: str = "", include_corrections: bool = False,
                names: Iterable[str] | None = None,
                exclude_sources: Iterable[str] = ("estimated",)):
    """Per-point comparison of one prediction with one reference.

    Parameters
    ----------
    pred, ref : FeaturePoints, path, mapping name -> (x, y) or (68, 2) array
        The prediction may be empty (nothing found: every reference point is missing).
    image : str
        Label for the ``image`` column.
    include_corrections : bool
        Also score the Table 1 correction points.
    names : iterable of str, optional
        Exactly these points (overrides ``include_corrections``).
    exclude_sources : iterable of str
        Reference points with these sources are not scored (``"estimated"``: the 68-point
        scheme has no nose bridge points).

    Returns
    -------
    pandas.DataFrame
        One row per reference point scored, columns :data:`POINT_COLUMNS`; ``error_pct`` is
        the distance in percent of the outer-eye-corner distance, NaN where not found.
    """
    import pandas as pd

    pred = as_points(pred, "prediction")
    ref = as_points(ref, "reference")
    norm = normalizer(ref)
    skip = set(exclude_sources)
    rmeta, pmeta = ref.meta, pred.meta
    rows = []
    for n in point_names(include_corrections, names):
        if n not in ref or rmeta[n].source in skip:
            continue
        rx, ry = ref[n]
        found = n in pred
        px, py = pred[n] if found else (math.nan, math.nan)
        err = math.hypot(px - rx, py - ry) if found else math.nan
        rows.append({"image": image, "name": n, "group": POINT_SPECS[n].group,
                     "ref_x": rx, "ref_y": ry, "pred_x": px, "pred_y": py, "found": found,
                     "error_px": err, "error_pct": 100.0 * err / norm,
                     "ref_source": rmeta[n].source,
                     "pred_source": pmeta[n].source if found else "",
                     "normalizer": norm, "status": "ok"})
    return pd.DataFrame(rows, columns=POINT_COLUMNS)


def summarize(table) -> Any:
    """Per-group NME and missing rate of a point table (one image or many).

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`point_table`, :func:`evaluate_pairs` or :func:`evaluate_dirs`.

    Returns
    -------
    pandas.DataFrame
        Index: the groups present (in :data:`EVAL_GROUPS` order) and ``"all"``; columns
        ``nme`` (mean of ``error_pct`` over found points, %), ``median``, ``max``,
        ``missing_rate`` (% of reference points not found), ``n_ref``, ``n_found``,
        ``n_images``.
    """
    import pandas as pd

    def one(df) -> dict[str, float]:
        found = df[df["found"]]
        n_ref = len(df)
        return {"nme": float(found["error_pct"].mean()) if len(found) else math.nan,
                "median": float(found["error_pct"].median()) if len(found) else math.nan,
                "max": float(found["error_pct"].max()) if len(found) else math.nan,
                "missing_rate": 100.0 * (n_ref - len(found)) / n_ref if n_ref else math.nan,
                "n_ref": n_ref, "n_found": int(len(found)),
                "n_images": int(df["image"].nunique())}

    rows, index = [], []
    for g in EVAL_GROUPS:
        part = table[table["group"] == g]
        if len(part):
            rows.append(one(part))
            index.append(g)
    rows.append(one(table))
    index.append("all")
    return pd.DataFrame(rows, index=pd.Index(index, name="group"),
                        columns=["nme", "median", "max", "missing_rate", "n_ref", "n_found",
                                 "n_images"])


def by_image(table) -> Any:
    """Per-image NME and missing rate of each group (wide table, for finding the bad faces).

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`evaluate_pairs` or :func:`evaluate_dirs`.

    Returns
    -------
    pandas.DataFrame
        Index: image; columns ``nme_<group>``, ``miss_<group>`` (percent) for the groups
        present, then ``nme_all``, ``miss_all`` and ``status``.
    """
    import pandas as pd

    rows = []
    for image, df in table.groupby("image", sort=True):
        s = summarize(df)
        row: dict[str, Any] = {"image": image}
        for g in s.index:
            row[f"nme_{g}"] = s.loc[g, "nme"]
            row[f"miss_{g}"] = s.loc[g, "missing_rate"]
        row["status"] = df["status"].iloc[0]
        rows.append(row)
    out = pd.DataFrame(rows)
    return out.set_index("image") if len(out) else out


def score(pred: Any, ref: Any, **kwargs: Any) -> dict[str, Any]:
    """Score one prediction against one reference.

    Parameters
    ----------
    pred, ref
        As :func:`point_table`.
    **kwargs
        Passed to :func:`point_table` (``include_corrections``, ``names``,
        ``exclude_sources``).

    Returns
    -------
    dict
        ``{"normalizer": px, "groups": {group: {"nme", "median", "max", "missing_rate",
        "n_ref", "n_found"}}, "all": {...}}``; NME and missing rate in percent.
    """
    table = point_table(pred, ref, **kwargs)
    summary = summarize(table)
    rows = {g: {k: (int(v) if k.startswith("n_") else float(v))
                for k, v in summary.loc[g].items() if k != "n_images"}
            for g in summary.index}
    norm = float(table["normalizer"].iloc[0]) if len(table) else normalizer(ref)
    return {"normalizer": norm, "groups": {g: v for g, v in rows.items() if g != "all"},
            "all": rows["all"]}


def face_errors(table) -> Any:
    """Each face's NME: the mean ``error_pct`` over its found points (the usual per-face
    normalised mean error of the landmark literature, here normalised by the outer-eye
    distance). A face none of whose points was found (no face, an unreadable prediction) has
    an infinite error: it counts as a failure at every threshold.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`point_table`, :func:`evaluate_pairs` or :func:`evaluate_dirs`.

    Returns
    -------
    pandas.Series
        Index: image, sorted; values in percent.
    """
    import pandas as pd

    if not len(table):
        return pd.Series([], dtype=float, name="nme", index=pd.Index([], name="image"))
    found = table[table["found"].astype(bool)]
    per = found.groupby("image")["error_pct"].mean()
    images = sorted(table["image"].unique())
    out = pd.Series([float(per.get(i, math.inf)) for i in images],
                    index=pd.Index(images, name="image"), name="nme")
    return out


def _errors(errors: Any) -> np.ndarray:
    e = np.asarray(getattr(errors, "to_numpy", lambda: errors)(), dtype=np.float64).ravel()
    if np.isnan(e).any():
        raise InvalidParamsError("a face error is NaN; give inf for a face that failed")
    return e


def failure_rate(errors: Any, threshold: float = FAILURE_THRESHOLD) -> float:
    """FR@threshold: the share of faces whose NME exceeds ``threshold``, in percent.

    Parameters
    ----------
    errors : array or Series
        Per-face NME in percent (:func:`face_errors`); inf for a face that failed.
    threshold : float
        In percent of the outer-eye distance (10 by default, as FR@10 %).

    Returns
    -------
    float
        NaN for no faces.
    """
    e = _errors(errors)
    return 100.0 * float(np.mean(e > threshold)) if e.size else math.nan


def auc(errors: Any, threshold: float = FAILURE_THRESHOLD) -> float:
    """AUC@threshold: the area under the cumulative error distribution from 0 to
    ``threshold``, divided by ``threshold`` (1: every face exact; 0: every face over it).

    The CED is the step function ``F(e) = share of faces with NME <= e``; its integral is
    taken exactly, ``sum_i max(0, threshold - e_i) / (n * threshold)`` (each face adds
    ``1/n`` from its own error on), rather than by the trapezoidal rule on a grid.

    Parameters
    ----------
    errors : array or Series
        Per-face NME in percent (:func:`face_errors`).
    threshold : float
        Upper end of the integral, percent.

    Returns
    -------
    float
        In [0, 1]; NaN for no faces.
    """
    if not threshold > 0:
        raise InvalidParamsError(f"the AUC threshold must be > 0, got {threshold}")
    e = _errors(errors)
    if not e.size:
        return math.nan
    return float(np.clip(threshold - e, 0.0, None).sum() / (e.size * threshold))


def ced(errors: Any, threshold: float = FAILURE_THRESHOLD, *, steps: int = 201) -> Any:
    """The cumulative error distribution: for each error ``e`` from 0 to ``threshold``, the
    share of faces whose NME is at most ``e``.

    Returns
    -------
    pandas.DataFrame
        Columns ``error_pct`` (``steps`` evenly spaced values, 0 and ``threshold``
        included) and ``fraction`` (0-1).
    """
    import pandas as pd

    e = np.sort(_errors(errors))
    grid = np.linspace(0.0, float(threshold), int(steps))
    frac = np.searchsorted(e, grid, side="right") / e.size if e.size else np.full(grid.shape,
                                                                                 np.nan)
    return pd.DataFrame({"error_pct": grid, "fraction": frac})


def face_metrics(table, threshold: float = FAILURE_THRESHOLD) -> dict[str, float]:
    """The per-face measures of a point table: ``faces``, ``fr`` (FR@threshold, %),
    ``auc`` (AUC@threshold, 0-1), ``nme_median`` (median per-face NME, %) and
    ``threshold``."""
    e = face_errors(table)
    return {"faces": int(e.size), "fr": failure_rate(e, threshold), "auc": auc(e, threshold),
            "nme_median": float(np.median(e)) if e.size else math.nan,
            "threshold": float(threshold)}


def ced_table(errors_by_label: Mapping[str, Any], threshold: float = FAILURE_THRESHOLD,
              *, steps: int = 201) -> Any:
    """The CED of several runs (e.g. one per mode) in one long table: columns ``label``,
    ``error_pct``, ``fraction``."""
    import pandas as pd

    parts = []
    for label, errors in errors_by_label.items():
        c = ced(errors, threshold, steps=steps)
        c.insert(0, "label", label)
        parts.append(c)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(
        columns=["label", "error_pct", "fraction"])


def ced_figure(errors_by_label: Mapping[str, Any], threshold: float = FAILURE_THRESHOLD,
               *, title: str = ""):
    """The CED curves as a plotly Figure, one line per label, with each label's AUC and FR
    in the legend."""
    import plotly.graph_objects as go

    fig = go.Figure()
    for label, errors in errors_by_label.items():
        c = ced(errors, threshold)
        e = _errors(errors)
        fig.add_trace(go.Scatter(
            x=c["error_pct"], y=c["fraction"], mode="lines", line={"shape": "hv", "width": 3},
            name=f"{label}: AUC@{threshold:g}% {auc(e, threshold):.3f}, "
                 f"FR@{threshold:g}% {failure_rate(e, threshold):.1f}% ({e.size} faces)"))
    fig.update_layout(
        title=title or "Cumulative error distribution", template="plotly_white",
        xaxis={"title": "NME, % of the outer-eye distance", "range": [0, threshold]},
        yaxis={"title": "share of faces with at most this error", "range": [0, 1.02]},
        legend={"orientation": "h", "y": -0.2}, width=760, height=520)
    return fig


def reference_stem(path: Path) -> str | None:
    name = path.name
    low = name.lower()
    for ext in _IMAGE_EXTS + _POINT_EXTS:
        if low.endswith(ext):
            name = name[:-len(ext)]
            break
    else:
        return None
    for suf in _SKIP_SUFFIXES:
        if name.endswith(suf):
            return None
    for suf in _STEM_SUFFIXES:
        if name.endswith(suf):
            name = name[:-len(suf)]
    return name


def match_files(folder: str | Path, kind: str) -> dict[str, Path]:
    """Files of one kind (``"images"`` or ``"points"``) in ``folder`` by face id.

    The id is the file name without its extension and without ``.ibug68``, ``.points``,
    ``_points``, ``.truth`` or ``.pred``; ``*_mask.*`` and ``*_params.json`` are skipped (so a
    ``facegen synth`` folder serves as both images and references). When one id has several
    point files, ``.json`` wins over ``.pts`` over ``.csv``.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InvalidParamsError(f"{folder} is not a folder")
    exts = _IMAGE_EXTS if kind == "images" else _POINT_EXTS
    out: dict[str, Path] = {}
    for p in sorted(folder.iterdir()):
        if not p.is_file() or p.suffix.lower() not in exts:
            continue
        stem = reference_stem(p)
        if stem is None:
            continue
        if stem in out and exts.index(out[stem].suffix.lower()) <= exts.index(p.suffix.lower()):
            continue
        out[stem] = p
    return out


def _failure_rows(ref: FeaturePoints, image: str, status: str, kwargs) -> Any:
    t = point_table(FeaturePoints(), ref, image=image, **kwargs)
    t["status"] = status
    return t


def evaluate_pairs(pairs: Iterable[tuple[str, Any, Any]], **kwargs: Any):
    """Point tables of many ``(image_id, pred, ref)`` triples, concatenated.

    A prediction that cannot be read counts as all points missing (``status`` says why).
    """
    import pandas as pd

    tables = []
    for image, pred, ref in pairs:
        ref_pts = as_points(ref, "reference")
        try:
            pred_pts = as_points(pred, "prediction")
        except FaceGenError as exc:
            tables.append(_failure_rows(ref_pts, image, f"unreadable: {exc}", kwargs))
            continue
        tables.append(point_table(pred_pts, ref_pts, image=image, **kwargs))
    if not tables:
        return pd.DataFrame(columns=POINT_COLUMNS)
    return pd.concat(tables, ignore_index=True)


def evaluate_dirs(*, refs: str | Path, pred_dir: str | Path | None = None,
                  images: str | Path | None = None, params: Any = None,
                  analyze: Callable[..., Any] | None = None, progress: bool = False,
                  **kwargs: Any):
    """Score a folder of predictions, or run the analysis on a folder of images first.

    Parameters
    ----------
    refs : path
        Folder of reference point files (matched to predictions/images by face id, see
        :func:`match_files`).
    pred_dir : path, optional
        Folder of predicted point files (e.g. ``facegen analyze --json`` or ``batch`` output).
    images : path, optional
        Folder of images: each is analysed with ``analyze(image, params, partial=True)``;
        a face or feature that is not found is recorded as missing points, never raised.
    params : Params, optional
        For the analysis.
    analyze : callable, optional
        Replaces :func:`facegen.analyze` (for tests or other detectors); it returns an
        object with ``.points`` or a FeaturePoints.
    progress : bool
        A progress bar on stderr; each image's line goes to the ``facegen`` logger (INFO)
        either way.
    **kwargs
        Passed to :func:`point_table`.

    Returns
    -------
    pandas.DataFrame
        The per-image, per-point table (:data:`POINT_COLUMNS`); ``status`` is ``"ok"``,
        ``"no prediction"``, ``"unreadable: ..."`` or ``"analysis failed: ..."``.
    """
    import pandas as pd

    if (pred_dir is None) == (images is None):
        raise InvalidParamsError("give exactly one of pred_dir (point files) or images "
                                 "(images to analyse)")
    ref_files = match_files(refs, "points")
    if not ref_files:
        raise InvalidParamsError(f"no reference point files (.json, .pts, .csv) in {refs}")
    src = match_files(pred_dir if pred_dir is not None else images,
                      "points" if pred_dir is not None else "images")
    if images is not None and analyze is None:
        from facegen.analysis.pipeline import analyze as analyze_fn
    else:
        analyze_fn = analyze
    from facegen.tools.progress import logger, progress_bar

    log = logger()
    tables = []
    with progress_bar(total=len(ref_files), desc="facegen evaluate", unit="face",
                      disable=not progress) as bar:
        for stem, ref_path in ref_files.items():
            t = _evaluate_one(stem, ref_path, src, pred_dir, analyze_fn, params, kwargs, log)
            bar.update(1)
            if t is not None:
                tables.append(t)
    if not tables:
        return pd.DataFrame(columns=POINT_COLUMNS)
    return pd.concat(tables, ignore_index=True)


def _evaluate_one(stem, ref_path, src, pred_dir, analyze_fn, params, kwargs, log):
    """One face of :func:`evaluate_dirs`: its point table, or None when its reference is
    unusable (logged)."""
    try:
        ref = read_points(ref_path)
        normalizer(ref)
    except FaceGenError as exc:
        log.warning("%s: skipped, reference unusable: %s", stem, exc)
        return None
    path = src.get(stem)
    if path is None:
        t = _failure_rows(ref, stem, "no prediction", kwargs)
    elif pred_dir is not None:
        t = evaluate_pairs([(stem, path, ref)], **kwargs)
    else:
        try:
            a = analyze_fn(path, params, partial=True)
            pts = a if isinstance(a, FeaturePoints) else a.points
            t = point_table(pts, ref, image=stem, **kwargs)
        except Exception as exc:
            t = _failure_rows(ref, stem, f"analysis failed: {type(exc).__name__}: "
                                         f"{str(exc).splitlines()[0] if str(exc) else ''}",
                              kwargs)
    if len(t):
        log.info("%s: %d/%d points, NME %.2f %%  [%s]", stem, int(t["found"].sum()), len(t),
                 t["error_pct"].mean(), t["status"].iloc[0])
    else:
        log.info("%s: no scorable reference points", stem)
    return t


def format_face_metrics(metrics: Mapping[str, float]) -> str:
    """One line of :func:`face_metrics`."""
    t = metrics["threshold"]

    def pct(v):
        return "-" if math.isnan(v) else f"{v:.1f} %"

    auc_s = "-" if math.isnan(metrics["auc"]) else f"{metrics['auc']:.3f}"
    return (f"faces {metrics['faces']}: FR@{t:g}% {pct(metrics['fr'])} (faces whose NME is over "
            f"{t:g} %), AUC@{t:g}% {auc_s}, median face NME {pct(metrics['nme_median'])}")


def format_summary(summary) -> str:
    """The summary as a small fixed-width text table (for the terminal)."""
    lines = [f"{'group':<8}{'NME %':>9}{'median %':>10}{'max %':>9}{'missing %':>11}"
             f"{'found':>10}{'images':>8}"]
    for g, row in summary.iterrows():
        def f(v, w=9):
            return f"{v:{w}.2f}" if not math.isnan(v) else f"{'-':>{w}}"
        lines.append(f"{g:<8}{f(row['nme'])}{f(row['median'])[-10:]:>10}{f(row['max'])}"
                     f"{f(row['missing_rate'], 11)}{int(row['n_found']):>5}/{int(row['n_ref']):<4}"
                     f"{int(row['n_images']):>8}")
    return "\n".join(lines)


def summary_figure(summary, *, title: str = ""):
    """The per-group NME and missing rate of :func:`summarize` as a plotly bar chart."""
    from facegen.tools.figures import require_plotly

    require_plotly()
    import plotly.graph_objects as go

    groups = [str(g) for g in summary.index]

    def vals(col):
        return [None if math.isnan(float(v)) else float(v) for v in summary[col]]

    fig = go.Figure([
        go.Bar(name="NME, % of the outer-eye distance", x=groups, y=vals("nme"),
               marker_color="rgb(31,119,180)", texttemplate="%{y:.1f}", textposition="outside"),
        go.Bar(name="missing rate, % of the reference points", x=groups,
               y=vals("missing_rate"), marker_color="rgb(255,127,14)",
               texttemplate="%{y:.1f}", textposition="outside")])
    fig.update_layout(barmode="group", template="plotly_white", title=title or None,
                      yaxis={"title": "%", "rangemode": "tozero"}, xaxis={"title": "group"},
                      legend={"orientation": "h", "y": 1.12}, width=max(520, 130 * len(groups)),
                      height=440)
    return fig


def plot_summary(summary, path: str | Path | None = None, *, title: str = "") -> np.ndarray:
    """:func:`summary_figure` as an RGB image (kaleido), also written to ``path`` when given
    (``.png``, ``.svg``, ``.pdf`` or ``.html``).

    Returns
    -------
    ndarray, uint8 (H, W, 3)
    """
    from facegen.tools.figures import figure_image, save_figure

    fig = summary_figure(summary, title=title)
    img = figure_image(fig)
    if path is not None:
        if Path(path).suffix.lower() == ".png":
            from facegen.io import save_image

            save_image(path, img)
        else:
            save_figure(fig, path)
    return img
