"""The sweep's charts: the error curve (or grid) as a PNG drawn with OpenCV, and a plotly figure."""

from __future__ import annotations

import builtins
import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from facegen.tools.tune.names import (
    TUNE_GROUPS,
    finite_or_inf,
    format_number,
    format_value,
    format_values,
)

if TYPE_CHECKING:
    from facegen.tools.tune.result import TuneResult

# --- pictures --------------------------------------------------------------------------------

#: Colours of the groups (RGB), the same in the PNG and the HTML; "all" is black.
GROUP_COLORS = {"brows": (148, 103, 189), "eyes": (31, 119, 180), "nose": (44, 160, 44),
                "mouth": (214, 39, 40), "face": (255, 127, 14), "all": (20, 20, 20)}


def _x_positions(values: Sequence[Any]) -> tuple[list[float], bool]:
    """Numeric x of the values (their own numbers), or equally spaced for categories."""
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if numeric and len(values) > 1:
        return [float(v) for v in values], True
    return [float(i) for i in builtins.range(len(values))], False


def _ticks(lo: float, hi: float, n: int = 6) -> list[float]:
    if not hi > lo:
        return [lo]
    raw = (hi - lo) / n
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    out = []
    v = first
    while v <= hi + 1e-9 * step:
        out.append(round(v, 12))
        v += step
    return out


def plot_curves(result: TuneResult) -> np.ndarray:
    """The PNG chart of a sweep, drawn with OpenCV (no browser, no kaleido).

    One parameter: two panels over the values, the NME per group (thin) and over every point
    (thick black) above, the failure rates below; a dashed grey line at the starting value and
    a red ring at the best. A grid: heat maps of the NME and of the failure rate, the best
    cell framed in red and the starting cell in white.

    Returns
    -------
    ndarray, uint8 (H, W, 3), RGB
    """
    if len(result.names) == 2:
        return _plot_grid(result)
    return _plot_line(result)


def _plot_line(result: TuneResult) -> np.ndarray:
    import cv2

    t = result.table
    name = result.names[0]
    vals = list(t[name])
    xs, numeric = _x_positions(vals)
    W, H = 980, 720
    img = np.full((H, W, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    black, grey, light = (30, 30, 30), (150, 150, 150), (225, 225, 225)
    x0, x1 = 80, W - 170
    panels = [("NME, % of the outer-eye distance", "nme", 60, 330),
              ("failure rate, % of the reference points", "fail", 400, 650)]
    xlo, xhi = min(xs), max(xs)
    if xhi == xlo:
        xlo, xhi = xlo - 1, xhi + 1
    pad = 0.04 * (xhi - xlo)
    xlo, xhi = xlo - pad, xhi + pad

    def xpos(x: float) -> int:
        return int(round(x0 + (x1 - x0) * (x - xlo) / (xhi - xlo)))

    cur_rows = result._current_rows()
    cur_x = xs[cur_rows[0]] if cur_rows else None
    if cur_x is None and numeric:
        c = result.current
        if isinstance(c, (int, float)) and not isinstance(c, bool) and xlo <= c <= xhi:
            cur_x = float(c)
    for title, kind, ya, yb in panels:
        cols = ([f"nme_{g}" for g in TUNE_GROUPS] + ["nme"]) if kind == "nme" else \
            ([f"fail_{g}" for g in TUNE_GROUPS] + ["failure_rate"])
        data = [v for c in cols for v in t[c].tolist() if isinstance(v, float) and math.isfinite(v)]
        top = max([1.0] + data) * 1.08
        ticks = _ticks(0.0, top, 5)
        top = max(top, ticks[-1])

        def ypos(v: float, ya=ya, yb=yb, top=top) -> int:
            return int(round(yb - (yb - ya) * v / top))

        for tv in ticks:
            y = ypos(tv)
            cv2.line(img, (x0, y), (x1, y), light, 1)
            cv2.putText(img, f"{tv:g}", (x0 - 48, y + 5), font, 0.42, black, 1, cv2.LINE_AA)
        cv2.rectangle(img, (x0, ya), (x1, yb), grey, 1)
        cv2.putText(img, title, (x0, ya - 10), font, 0.5, black, 1, cv2.LINE_AA)
        if cur_x is not None:
            xc = xpos(cur_x)
            for y in builtins.range(ya, yb, 10):
                cv2.line(img, (xc, y), (xc, min(y + 5, yb)), grey, 1)
        for c in cols:
            g = c.split("_", 1)[1] if c.startswith(("nme_", "fail_")) else "all"
            color = GROUP_COLORS.get(g, black)
            thick = 3 if g == "all" else 1
            pts = [(xpos(x), ypos(v)) for x, v in zip(xs, t[c].tolist(), strict=True)
                   if isinstance(v, float) and math.isfinite(v)]
            for p, q in itertools.pairwise(pts):
                cv2.line(img, p, q, color, thick, cv2.LINE_AA)
            for p in pts:
                cv2.circle(img, p, 3 if g == "all" else 2, color, -1, cv2.LINE_AA)
        bv = t[cols[-1]].iloc[result.best_index]
        if isinstance(bv, float) and math.isfinite(bv):
            cv2.circle(img, (xpos(xs[result.best_index]), ypos(bv)), 9, (220, 30, 30), 2,
                       cv2.LINE_AA)
    # x ticks
    if numeric:
        xt = _ticks(min(xs), max(xs), 8)
        labels = [(x, f"{x:g}") for x in xt]
    else:
        step = max(1, len(vals) // 10)
        labels = [(x, format_value(v)[:10]) for x, v in zip(xs, vals, strict=True)][::step]
    for x, lab in labels:
        xp = xpos(x)
        cv2.line(img, (xp, 650), (xp, 656), black, 1)
        (tw, _), _ = cv2.getTextSize(lab, font, 0.42, 1)
        cv2.putText(img, lab, (xp - tw // 2, 674), font, 0.42, black, 1, cv2.LINE_AA)
    cv2.putText(img, name, (x0 + (x1 - x0) // 2 - 6 * len(name) // 2, 702), font, 0.55,
                black, 1, cv2.LINE_AA)
    # legend
    lx, ly = x1 + 18, 80
    for g in (*TUNE_GROUPS, "all"):
        color = GROUP_COLORS[g]
        cv2.line(img, (lx, ly), (lx + 26, ly), color, 3 if g == "all" else 2, cv2.LINE_AA)
        cv2.putText(img, "every point" if g == "all" else g, (lx + 34, ly + 5), font, 0.45,
                    black, 1, cv2.LINE_AA)
        ly += 24
    ly += 10
    for y in builtins.range(ly - 8, ly + 8, 6):
        cv2.line(img, (lx + 13, y), (lx + 13, y + 3), grey, 1)
    cv2.putText(img, "start value", (lx + 34, ly + 5), font, 0.45, black, 1, cv2.LINE_AA)
    ly += 26
    cv2.circle(img, (lx + 13, ly), 8, (220, 30, 30), 2, cv2.LINE_AA)
    cv2.putText(img, "best", (lx + 34, ly + 5), font, 0.45, black, 1, cv2.LINE_AA)
    ly += 22
    cv2.putText(img, f"({result.criterion})", (lx + 34, ly + 5), font, 0.4, black, 1,
                cv2.LINE_AA)
    ly += 34
    b = result.best_row
    for line in (f"best {format_value(result.best)}", f"NME {format_number(b['nme'])} %",
                 f"fail {format_number(b['failure_rate'])} %",
                 f"faces {int(b['faces_found'])}/{int(b['faces'])}"):
        cv2.putText(img, line, (lx, ly), font, 0.45, black, 1, cv2.LINE_AA)
        ly += 20
    return img


def _plot_grid(result: TuneResult) -> np.ndarray:
    import cv2

    t = result.table
    n1, n2 = result.names
    v1, v2 = list(dict.fromkeys(t[n1])), list(dict.fromkeys(t[n2]))
    font = cv2.FONT_HERSHEY_SIMPLEX
    black = (30, 30, 30)
    cell = max(34, min(70, 560 // max(len(v1), len(v2))))
    gw, gh = cell * len(v2), cell * len(v1)
    left, top = 110, 70
    W = left + 2 * gw + 120 + 40
    H = top + gh + 90
    img = np.full((H, W, 3), 255, np.uint8)
    cur = set(result._current_rows())
    for p, (col, title) in enumerate((("nme", "NME %"), ("failure_rate", "failure rate %"))):
        ox = left + p * (gw + 120)
        vals = np.array([finite_or_inf(v) for v in t[col]], dtype=float)
        fin = vals[np.isfinite(vals)]
        lo, hi = (float(fin.min()), float(fin.max())) if fin.size else (0.0, 1.0)
        cv2.putText(img, title, (ox, top - 40), font, 0.55, black, 1, cv2.LINE_AA)
        cv2.putText(img, "(yellow: lowest, dark: highest)", (ox, top - 22), font, 0.38, black, 1,
                    cv2.LINE_AA)
        for r in builtins.range(len(t)):
            i, j = v1.index(t[n1].iloc[r]), v2.index(t[n2].iloc[r])
            x, y = ox + j * cell, top + i * cell
            v = vals[r]
            if math.isfinite(v):
                s = 0.0 if hi == lo else (v - lo) / (hi - lo)
                bgr = cv2.applyColorMap(np.uint8([[round(255 * (1 - s))]]),
                                        cv2.COLORMAP_VIRIDIS)[0, 0]
                color = (int(bgr[2]), int(bgr[1]), int(bgr[0]))
            else:
                color = (200, 200, 200)
            cv2.rectangle(img, (x, y), (x + cell - 1, y + cell - 1), color, -1)
            lab = format_number(v if math.isfinite(v) else math.nan)
            lum = 0.3 * color[0] + 0.59 * color[1] + 0.11 * color[2]
            cv2.putText(img, lab[:5], (x + 3, y + cell // 2 + 4), font, 0.36,
                        (255, 255, 255) if lum < 110 else black, 1, cv2.LINE_AA)
            if r in cur:
                cv2.rectangle(img, (x + 1, y + 1), (x + cell - 2, y + cell - 2),
                              (255, 255, 255), 2)
            if r == result.best_index:
                cv2.rectangle(img, (x, y), (x + cell - 1, y + cell - 1), (220, 30, 30), 3)
        for j, v in enumerate(v2):
            cv2.putText(img, format_value(v)[:6], (ox + j * cell + 2, top + gh + 18), font, 0.36,
                        black, 1, cv2.LINE_AA)
        cv2.putText(img, n2, (ox, top + gh + 42), font, 0.45, black, 1, cv2.LINE_AA)
        if p == 0:
            for i, v in enumerate(v1):
                cv2.putText(img, format_value(v)[:8], (ox - 70, top + i * cell + cell // 2 + 4),
                            font, 0.38, black, 1, cv2.LINE_AA)
            cv2.putText(img, n1, (8, top - 6), font, 0.45, black, 1, cv2.LINE_AA)
    cv2.putText(img, f"best (red): {format_values(result.names, result.best)}; start: white",
                (left, H - 14), font, 0.45, black, 1, cv2.LINE_AA)
    return img


def plotly_figure(result: TuneResult):
    """The sweep as an interactive plotly Figure: the per-group NME and failure-rate curves
    (one parameter, starting value dashed, best ringed) or two heat maps (a grid)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    t = result.table

    def rgb(g: str) -> str:
        return "rgb({},{},{})".format(*GROUP_COLORS[g])

    if len(result.names) == 2:
        n1, n2 = result.names
        v1, v2 = list(dict.fromkeys(t[n1])), list(dict.fromkeys(t[n2]))
        fig = make_subplots(rows=1, cols=2, subplot_titles=("NME %", "failure rate %"),
                            horizontal_spacing=0.12)
        for k, col in enumerate(("nme", "failure_rate")):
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
                                        "failure rate, % of the reference points"))
    for row, prefix, total in ((1, "nme_", "nme"), (2, "fail_", "failure_rate")):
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
    for row, col in ((1, "nme"), (2, "failure_rate")):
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
