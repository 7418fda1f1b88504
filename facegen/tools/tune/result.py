"""What a sweep found: :class:`TuneResult`, the criteria that pick the best value."""

from __future__ import annotations

import builtins
import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from facegen.errors import InvalidParamsError
from facegen.params import Params
from facegen.tools.tune.names import Axis, finite_or_inf, format_number, format_values
from facegen.tools.tune.plot import plot_curves, plotly_figure

#: Named criteria: the best value has the smallest key (ties: the start value if it ties, else
#: the first). ``mean_nme``: the NME over every
#: scored point of every face (NaN, nothing found, counts as worst); ``missing_first``: the
#: lowest missing rate, ties broken by that NME.
CRITERIA: dict[str, Callable[[Mapping[str, Any]], tuple[float, ...]]] = {
    "mean_nme": lambda row: (finite_or_inf(row["nme"]),),
    "missing_first": lambda row: (finite_or_inf(row["missing_rate"]), finite_or_inf(row["nme"])),
}



# --- the result ------------------------------------------------------------------------------

@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per value (per cell of a grid), in sweep order: a column per swept parameter
        (its dotted name), ``nme_<group>`` (% of the outer-eye distance, over the points
        found), ``nme`` (over every point found), ``median``, ``missing_rate`` (% of the
        reference points not found), ``miss_<group>``, ``points_found``, ``points``,
        ``faces_found`` (faces whose face region was found), ``faces``, ``seconds`` (the
        analysis and scoring time of every face at this value, the shared stages included:
        what one analysis per face costs) and ``score`` (the criterion's first key).
    names : tuple of str
        The swept parameters.
    criterion : str
    params : Params
        The parameters the sweep started from.
    per_face : pandas.DataFrame
        One row per value and face: the parameter columns, ``image``, ``nme_<group>``,
        ``miss_<group>``, ``nme_all``, ``miss_all``, ``status``, ``face_found``.
    points : pandas.DataFrame
        Every per-point row (facegen.evaluate.POINT_COLUMNS) of every value, with the
        parameter columns.
    elapsed : float
        Wall time of the sweep, seconds.
    skipped : list of (str, str)
        References left out, with the reason.
    reuse : bool
        Whether the stages before the parameter's first stage ran once per face.
    """

    table: Any
    names: tuple[str, ...]
    criterion: str
    params: Params
    per_face: Any
    points: Any
    elapsed: float = 0.0
    skipped: list[tuple[str, str]] = field(default_factory=list)
    reuse: bool = True
    _axes: tuple[Axis, ...] = ()
    _best_index: int = 0

    @property
    def best_index(self) -> int:
        """Row of :attr:`table` with the lowest criterion; on ties the start value's row when
        it is among them (no move without evidence), else the first."""
        return self._best_index

    @property
    def best_row(self):
        return self.table.iloc[self._best_index]

    @property
    def best(self) -> Any:
        """The best value (a tuple of values for a grid)."""
        vals = tuple(ax.values[i] for ax, i in zip(self._axes, self._combo(self._best_index),
                                                     strict=True))
        return vals[0] if len(vals) == 1 else vals

    @property
    def best_params(self) -> Params:
        """:attr:`params` with the best value(s)."""
        return self.params_at(self._best_index)

    @property
    def current(self) -> Any:
        """The value(s) in :attr:`params` (where the sweep started)."""
        vals = tuple(ax.current(self.params) for ax in self._axes)
        return vals[0] if len(vals) == 1 else vals

    def with_criterion(self, criterion: str | Callable[[Mapping[str, Any]], Any]
                       ) -> TuneResult:
        """The same sweep judged by another criterion (nothing reruns): a new TuneResult whose
        ``best`` and ``score`` follow ``criterion``."""
        key = criterion_key(criterion)
        rows = self.table.to_dict("records")
        keys = [tuple(float(x) for x in np.atleast_1d(key(r))) for r in rows]
        table = self.table.copy()
        table["score"] = [k[0] if math.isfinite(k[0]) else math.nan for k in keys]
        best = pick_best(keys, self._current_rows())
        name = criterion if isinstance(criterion, str) else getattr(criterion, "__name__",
                                                                    "custom")
        return dataclasses.replace(self, table=table, criterion=name, _best_index=best)

    def params_at(self, row: int) -> Params:
        """:attr:`params` with the value(s) of row ``row`` of :attr:`table`."""
        p = self.params
        for ax, i in zip(self._axes, self._combo(row), strict=True):
            p = ax.apply(p, ax.values[i])
        return p

    def _combo(self, row: int) -> tuple[int, ...]:
        return next(itertools.islice(itertools.product(
            *(builtins.range(len(ax.values)) for ax in self._axes)), row, None))

    def summary(self) -> str:
        """A few lines for the terminal: the best value against the starting one."""
        best = self.best_row
        lines = [f"{len(self.table)} value(s) x {int(self.table['faces'].iloc[0])} face(s) "
                 f"in {self.elapsed:.1f} s; criterion {self.criterion}"]
        cur_rows = self._current_rows()
        if cur_rows:
            c = self.table.iloc[cur_rows[0]]
            lines.append(f"start   {format_values(self.names, self.current)}: NME "
                         f"{format_number(c['nme'])} %, "
                         f"missing {format_number(c['missing_rate'])} %")
        else:
            lines.append(f"start   {format_values(self.names, self.current)} (not among the "
                         "values swept)")
        lines.append(f"best    {format_values(self.names, self.best)}: "
                     f"NME {format_number(best['nme'])} %, "
                     f"missing {format_number(best['missing_rate'])} %, faces found "
                     f"{int(best['faces_found'])}/{int(best['faces'])}")
        return "\n".join(lines)

    def _current_rows(self) -> list[int]:
        cur = self.current if len(self._axes) > 1 else (self.current,)
        out = []
        for r in builtins.range(len(self.table)):
            combo = self._combo(r)
            if all(ax.values[i] == c for ax, i, c in zip(self._axes, combo, cur, strict=True)):
                out.append(r)
        return out

    def plot(self, path: str | Path | None = None) -> np.ndarray:
        """The error curves (one parameter) or heat maps (a grid): :meth:`figure` as an RGB
        image (kaleido); also written to ``path`` when given (``.png``, ``.svg``, ``.pdf`` or
        ``.html``, :func:`facegen.tools.figures.save_figure`). See :func:`plot_curves`."""
        if path is not None and Path(path).suffix.lower() != ".png":
            from facegen.tools.figures import save_figure

            save_figure(self.figure(), path)
        img = plot_curves(self)
        if path is not None and Path(path).suffix.lower() == ".png":
            from facegen.io import save_image

            save_image(path, img)
        return img

    def figure(self):
        """The same as an interactive plotly Figure."""
        return plotly_figure(self)

    def to_html(self, path: str | Path | None = None, *, include_plotlyjs: Any = True) -> str:
        """The plotly figure as a standalone HTML page (plotly.js embedded: it opens offline);
        also written to ``path`` when given."""
        html = self.figure().to_html(include_plotlyjs=include_plotlyjs, full_html=True)
        if path is not None:
            write_text(path, html)
        return html

    def to_csv(self, path: str | Path) -> None:
        """Write :attr:`table` as CSV (atomically)."""
        import io as _io

        buf = _io.StringIO()
        self.table.to_csv(buf, index=False)
        write_text(path, buf.getvalue())


def write_text(path: str | Path, text: str) -> None:
    import os
    import tempfile

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)   # mkstemp makes 0600; an ordinary file instead
        os.replace(tmp, path)
    except OSError as exc:
        raise InvalidParamsError(f"cannot write {path}: {exc.strerror or exc}") from None


def pick_best(keys: Sequence[tuple[float, ...]], start_rows: Sequence[int]) -> int:
    """The row of the smallest key; on ties the start value's row if it ties, else the first."""
    low = min(keys)
    for i in start_rows:
        if keys[i] == low:
            return i
    return keys.index(low)


def criterion_key(criterion: str | Callable) -> Callable[[Mapping[str, Any]], Any]:
    if isinstance(criterion, str):
        if criterion not in CRITERIA:
            raise InvalidParamsError(f"unknown criterion {criterion!r}; choose from "
                                     + ", ".join(CRITERIA))
        return CRITERIA[criterion]
    if not callable(criterion):
        raise InvalidParamsError("criterion must be a name or a callable")
    return criterion
