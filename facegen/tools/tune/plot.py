"""The sweep's chart: one plotly figure (the error curves, or heat maps for a grid), also
rendered as a PNG."""

from __future__ import annotations

import builtins
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from facegen.tools.tune.names import (
    TUNE_GROUPS,
    format_value,
    format_values,
)

if TYPE_CHECKING:
    from facegen.tools.tune.result import TuneResult

# --- pictures --------------------------------------------------------------------------------

#: Colours of the groups (RGB); "all" is black.
GROUP_COLORS = {"brows": (148, 103, 189), "eyes": (31, 119, 180), "nose": (44, 160, 44),
                "mouth": (214, 39, 40), "face": (255, 127, 14), "all": (20, 20, 20)}


def _x_positions(values: Sequence[Any]) -> tuple[list[float], bool]:
    """Numeric x of the values (their own numbers), or equally spaced for categories."""
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric and len(values) > 1:
        return [float(v) for v in values], True
    return [float(i) for i in builtins.range(len(values))], False


def plot_curves(result: TuneResult) -> np.ndarray:
    """The sweep's chart as an RGB image: :func:`plotly_figure` rendered by kaleido (see
    :mod:`facegen.tools.figures`), the same figure the workbench and notebooks show.

    Returns
    -------
    ndarray, uint8 (H, W, 3), RGB
    """
    from facegen.tools.figures import figure_image

    return figure_image(plotly_figure(result), width=980, height=720)


def plotly_figure(result: TuneResult):
    """The sweep as an interactive plotly Figure: the per-group NME and missing-rate curves
    (one parameter, starting value dashed, best ringed) or two heat maps (a grid)."""
    from facegen.tools.figures import require_plotly

    require_plotly()
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    t = result.table

    def rgb(g: str) -> str:
        return "rgb({},{},{})".format(*GROUP_COLORS[g])

    if len(result.names) == 2:
        n1, n2 = result.names
        v1, v2 = list(dict.fromkeys(t[n1])), list(dict.fromkeys(t[n2]))
        fig = make_subplots(rows=1, cols=2, subplot_titles=("NME %", "missing rate %"),
                            horizontal_spacing=0.12)
        for k, col in enumerate(("nme", "missing_rate")):
            z = [[None] * len(v2) for _ in v1]
            for r in builtins.range(len(t)):
                v = t[col].iloc[r]
                z[v1.index(t[n1].iloc[r])][v2.index(t[n2].iloc[r])] = \
                    None if not math.isfinite(v) else float(v)
            fig.add_trace(go.Heatmap(z=z, x=[format_value(v) for v in v2],
                                     y=[format_value(v) for v in v1], colorscale="Viridis",
                                     reversescale=True, showscale=True,
                                     colorbar={"x": 0.44 if k == 0 else 1.0},
                                     hovertemplate=f"{n2}=%{{x}}<br>{n1}=%{{y}}<br>{col}="
                                                   "%{z:.2f}<extra></extra>"), 1, k + 1)
            b1, b2 = result.best
            fig.add_trace(go.Scatter(x=[format_value(b2)], y=[format_value(b1)], mode="markers",
                                     marker={"symbol": "square-open", "size": 22,
                                             "color": "red", "line": {"width": 3}},
                                     name="best", showlegend=k == 0), 1, k + 1)
            fig.update_xaxes(title_text=n2, type="category", row=1, col=k + 1)
            fig.update_yaxes(title_text=n1, type="category", row=1, col=k + 1)
        fig.update_layout(title=f"{n1} x {n2}: best {format_values(result.names, result.best)} "
                                f"({result.criterion})", template="plotly_white")
        return fig

    name = result.names[0]
    vals = list(t[name])
    xs, numeric = _x_positions(vals)
    x = xs if numeric else [format_value(v) for v in vals]
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08,
                        subplot_titles=("NME, % of the outer-eye distance",
                                        "missing rate, % of the reference points"))
    for row, prefix, total in ((1, "nme_", "nme"), (2, "miss_", "missing_rate")):
        for g in (*TUNE_GROUPS, "all"):
            col = total if g == "all" else prefix + g
            ys = [None if not math.isfinite(v) else float(v) for v in t[col]]
            if all(v is None for v in ys):
                continue
            fig.add_trace(go.Scatter(
                x=x, y=ys, mode="lines+markers", name="every point" if g == "all" else g,
                legendgroup=g, showlegend=row == 1,
                line={"color": rgb(g), "width": 4 if g == "all" else 2},
                hovertemplate=f"{name}=%{{x}}<br>{g}: %{{y:.2f}} %<extra></extra>"), row, 1)
    b = result.best_index
    for row, col in ((1, "nme"), (2, "missing_rate")):
        v = t[col].iloc[b]
        if math.isfinite(v):
            fig.add_trace(go.Scatter(x=[x[b]], y=[float(v)], mode="markers", name="best",
                                     legendgroup="best", showlegend=row == 1,
                                     marker={"symbol": "circle-open", "size": 16, "color": "red",
                                             "line": {"width": 3}}), row, 1)
    cur_rows = result._current_rows()
    cur = result.current
    cx = x[cur_rows[0]] if cur_rows else (float(cur) if numeric and isinstance(
        cur, (int, float)) and not isinstance(cur, bool) else None)
    if cx is not None:   # the start value: a dashed line through both panels, in the legend
        fig.add_vline(x=cx, line_dash="dash", line_color="grey")
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name=f"start "
                                 f"{format_value(cur)}", line={"color": "grey", "dash": "dash"}),
                      1, 1)
    fig.update_xaxes(title_text=name, row=2, col=1)
    if not numeric:
        fig.update_xaxes(type="category")
    fig.update_layout(title=f"{name} on {int(t['faces'].iloc[0])} faces: best "
                            f"{format_value(result.best)} ({result.criterion})",
                      template="plotly_white", hovermode="x unified", height=640)
    return fig
