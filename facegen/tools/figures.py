"""Figures out of the program: a plotly Figure as a PNG (or SVG/PDF) and as an HTML page.

Every chart facegen draws (the tuning curves and grids, the evaluation's bars and CED
curves) is a plotly Figure: the workbench shows it, a notebook displays it, and the
command line writes it with :func:`save_figure`. Static images come from kaleido, which
renders with the machine's Chrome or Chromium (found on the PATH, or named by
``BROWSER_PATH``); nothing is downloaded. HTML pages embed plotly.js and open offline.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from facegen.errors import InvalidParamsError

__all__ = ["FIGURE_FORMATS", "INSTALL_HINT", "figure_image", "figure_png", "save_figure"]

#: What :func:`save_figure` writes, by suffix.
FIGURE_FORMATS = (".png", ".svg", ".pdf", ".html")

#: The one command that installs what the charts need beyond the core.
INSTALL_HINT = "pip install 'facegen[plot]'"


def require_plotly() -> None:
    """InvalidParamsError naming the install command when plotly is missing."""
    import importlib.util

    if importlib.util.find_spec("plotly") is None:
        raise InvalidParamsError(f"charts need plotly, which this environment lacks; install "
                                 f"it with: {INSTALL_HINT}")


def _static(fig: Any, fmt: str, *, width: int | None, height: int | None,
            scale: float) -> bytes:
    import importlib.util

    if importlib.util.find_spec("kaleido") is None:
        raise InvalidParamsError(f"a static .{fmt} chart needs kaleido, which this environment "
                                 f"lacks; install it with: {INSTALL_HINT} (or write .html)")
    try:
        return fig.to_image(format=fmt, width=width, height=height, scale=scale)
    except (RuntimeError, OSError, ValueError) as exc:
        raise InvalidParamsError(
            f"kaleido could not render the .{fmt} chart: {str(exc).splitlines()[0]}; it "
            "needs Chrome or Chromium installed (e.g. apt-get install chromium, or set "
            "BROWSER_PATH to it); an .html chart needs neither") from None


def figure_png(fig: Any, *, width: int | None = None, height: int | None = None,
               scale: float = 1.0) -> bytes:
    """The figure as PNG bytes (kaleido; the figure's own size unless given)."""
    return _static(fig, "png", width=width, height=height, scale=scale)


def figure_image(fig: Any, *, width: int | None = None, height: int | None = None,
                 scale: float = 1.0) -> np.ndarray:
    """The figure as an RGB uint8 array (rendered by :func:`figure_png`)."""
    import cv2

    data = np.frombuffer(figure_png(fig, width=width, height=height, scale=scale), np.uint8)
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def save_figure(fig: Any, path: str | Path, *, width: int | None = None,
                height: int | None = None, scale: float = 1.0) -> Path:
    """Write the figure by the suffix of ``path``: ``.png``, ``.svg``, ``.pdf`` (kaleido) or
    ``.html`` (a standalone page, plotly.js embedded). Written atomically; returns the path."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FIGURE_FORMATS:
        raise InvalidParamsError(f"cannot tell the chart format of {path.name!r}; name it "
                                 + ", ".join(f"*{s}" for s in FIGURE_FORMATS))
    if suffix == ".html":
        data = fig.to_html(include_plotlyjs=True, full_html=True).encode()
    else:
        data = _static(fig, suffix[1:], width=width, height=height, scale=scale)
    tmp = path.with_name(f".{path.name}.part")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        raise InvalidParamsError(f"cannot write {path}: {exc.strerror or exc}") from None
    return path
