"""Threshold tuning on a set of faces: sweep a parameter, see the error curve, keep the best.

A threshold judged on the one photo on screen is overfitted to it. :func:`tune` runs the
analysis of every face of a set once per value of one parameter (or per cell of a grid over
two), scores each run against the references exactly as :mod:`facegen.evaluate` does, and
returns a :class:`TuneResult`: a pandas table with one row per value (per-group NME, median,
missing rate, faces found, seconds), the best value by a named criterion, the parameters with
that value, a PNG chart (drawn with OpenCV) and an interactive plotly HTML::

    import facegen
    t = facegen.tune("data_synthetic/hard", "data_synthetic/hard", "eyes.eyemap_threshold",
                     range=(0.3, 0.9), count=13)
    t.table                     # one row per value
    t.best, t.best_params       # by criterion="mean_nme" (or "missing_first")
    t.plot("curve.png"); t.to_html("curve.html")

It reuses work: the analysis runs stage by stage (:data:`facegen.analysis.STAGES`), so the
stages before the first one that reads the swept parameter run once per face, not once per
value (:func:`first_stage` says which stage that is; a parameter of the maps stage, such as
``eyes.canny_low``, reruns from the maps). Faces are spread over local worker processes or a
Dask cluster by the engine of ``facegen batch`` (``workers``, ``scheduler``).
"""

from facegen.tools.tune.driver import tune
from facegen.tools.tune.faces import MAX_ZIP_BYTES, MAX_ZIP_FILES, extract_zip
from facegen.tools.tune.names import TUNE_GROUPS, Axis, first_stage, parse_name, sweep_values
from facegen.tools.tune.plot import GROUP_COLORS, plot_curves, plotly_figure
from facegen.tools.tune.result import CRITERIA, TuneResult, write_text

__all__ = [
    "CRITERIA",
    "TUNE_GROUPS",
    "TuneResult",
    "extract_zip",
    "first_stage",
    "parse_name",
    "sweep_values",
    "tune",
    "Axis",
    "write_text",
    "MAX_ZIP_FILES",
    "MAX_ZIP_BYTES",
    "plot_curves",
    "plotly_figure",
    "GROUP_COLORS",
]
