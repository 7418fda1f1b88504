"""Drawing helpers shared by the pages: headers with the paper's equations, parameter widgets
mirrored into ``st.session_state["params"]``, stage status and timings, images."""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from typing import Any

import logic
import numpy as np
import pandas as pd
import state
import streamlit as st

from facegen import draw

#: Longest side of the pictures sent to the browser (the analysis keeps full size).
DISPLAY_SIDE = logic.DISPLAY_SIDE

_CSS = """
<style>
  div[data-testid="stCaptionContainer"] { text-align: center; }
  div[data-testid="stMetricValue"] { font-size: 1.35rem; }
  .block-container { padding-top: 2.2rem; }
  /* labels wrap between words, never inside one ("mouth_r_corne r dx") */
  div[data-testid="stWidgetLabel"] p, label p { word-break: normal; overflow-wrap: normal;
    hyphens: none; }
  /* an equation in a half-width column at the size of the text (KaTeX's displays are 1.21
     times it): the paper's wider ones fit a 1280 px window's column instead of being cut */
  div[data-testid="stColumn"] .katex-display > .katex { font-size: 1em; }
  /* a segmented control wraps its options onto a second row rather than clipping one */
  div[data-testid="stButtonGroup"] > div { flex-wrap: wrap; }
  /* a button's label wraps instead of ending in "..." */
  div[data-testid="stButton"] button p, div[data-testid="stDownloadButton"] button p {
    white-space: normal; overflow: visible; text-overflow: clip; }
  /* a checkbox label wraps instead of being cut off */
  div[data-testid="stCheckbox"] label, div[data-testid="stCheckbox"] label p {
    white-space: normal; overflow: visible; text-overflow: clip; }
</style>
"""


def page(title: str, intro: str, *, equations: Sequence[tuple[str, str]] = (),
         more: str = "", expanded: bool = True) -> float:
    """Start a page: session defaults, the sidebar summary, the title, a short explanation of
    the stage and its equations (``(label, latex)`` pairs). Returns the start time."""
    t0 = header(title, intro)
    equations_expander(equations, more=more, expanded=expanded)
    return t0


def header(title: str, intro: str = "") -> float:
    """What :func:`page` draws before the equations, and what a :func:`fragment` leaves out:
    session defaults, the upload kept for this run, the sidebar summary, the title, the
    notice, the short explanation. Returns the start time."""
    t0 = time.perf_counter()
    state.init()
    st.markdown(_CSS, unsafe_allow_html=True)
    apply_pending_upload(scan=title != "Input")
    _sidebar()
    st.title(title)
    notice = st.session_state.get("notice")
    if notice:
        getattr(st, notice[0], st.info)(notice[1])
        st.session_state["notice"] = None
    if intro:
        st.markdown(intro)
    return t0


def equations_expander(equations: Sequence[tuple[str, str]] = (), *, more: str = "",
                       expanded: bool = True) -> None:
    """The stage's equations (``(label, latex)`` pairs, written with the current values) in
    an expander."""
    if equations or more:
        with st.expander("The paper's equations for this stage",
                         expanded=expanded and bool(equations)):
            eqs = list(equations)
            cols = st.columns(2) if len(eqs) >= 4 else [st.container()]
            half = (len(eqs) + 1) // 2 if len(cols) == 2 else len(eqs)
            for i, (label, tex) in enumerate(eqs):
                with cols[0 if i < half else 1]:
                    if label:
                        st.markdown(label)
                    st.latex(tex)
            if more:
                st.markdown(more)


def _outside() -> tuple:
    """What :func:`header` and the sidebar show of the session: a :func:`fragment` that
    changes it must rerun the whole page, or they would show the old values."""
    ss = st.session_state
    return (ss.get("mode"), ss.get("image_key"), ss.get("image_name"), ss.get("face_choice"),
            ss.get("notice"), ss.get("upload_pending") is not None)


def _fragment_run() -> bool:
    """Whether this run is a fragment's alone (a widget inside it), not the whole app's."""
    from streamlit.runtime.scriptrunner import get_script_run_ctx

    ctx = get_script_run_ctx()
    return bool(ctx is not None and ctx.fragment_ids_this_run)


def run_start(t0: float) -> float:
    """The start of this run for a page's timings: ``t0`` (the header's) on a whole run, now
    on a fragment's (the header did not run)."""
    return time.perf_counter() if _fragment_run() else t0


def fragment(body):
    """``body`` as an ``st.fragment``: a widget inside it reruns ``body`` alone, not the whole
    script (the navigation, the sidebar, the title). Use it for everything of a page below
    :func:`header` that its widgets change (the controls, the view, the equations that show
    their values, the sections below that read them): the fragment must hold every element
    that a widget in it changes. What the header shows (the mode, the photo, its face, a
    notice: :func:`_outside`) is checked after each fragment run: when ``body`` changed it
    (a threshold that made the chosen face go away, say), the whole page runs again. The
    session is kept for a reload at the end of each run (``state.remember``, which app.py
    calls at the end of a whole run). Returns the decorated function (call it once, where the
    page's body goes)."""
    import functools

    @st.fragment
    @functools.wraps(body)
    def run():
        t0 = time.perf_counter()
        before = _outside()
        try:
            body()
            if _outside() != before and _fragment_run():
                st.rerun(scope="app")
        finally:
            state.remember()
            if _fragment_run():   # in a whole run, app.py times the run
                state.note_run(time.perf_counter() - t0, "fragment")

    return run


@st.cache_resource(max_entries=32, show_spinner=False)
def _thumb(key: str) -> bytes:
    """The sidebar's thumbnail, encoded once per image (not on every rerun)."""
    return logic.encode_image(logic.fit_width(state.image(key), 240), "JPEG")


def _on_mode() -> None:
    mode = st.session_state.get("w_mode")
    if not mode or mode == st.session_state["mode"]:  # a click on the chosen one: no change
        return
    state.set_mode(mode)
    st.session_state["notice"] = (
        "info", f"Mode **{state.MODES[mode]}**: every parameter is now this mode's "
                "(your slider changes were replaced; the points placed by hand stay).")


def _sidebar() -> None:
    ss = st.session_state
    with st.sidebar:
        ss["w_mode"] = ss["mode"]
        st.segmented_control(
            "Mode", list(state.MODES), key="w_mode", format_func=state.MODES.get,
            on_change=_on_mode, width="stretch",
            help="**Paper**: the method as the paper prints it (misprints corrected). "
                 "**Default**: with this project's fixes for real photos (a measured face "
                 "length, scaled structuring elements...). **Robust**: also a face detector "
                 "(OpenCV's cascades), colour constancy, a skin model fitted to this photo, "
                 "and consistent points. Choosing one sets every parameter to its values.")
        st.caption("Current face")
        st.image(_thumb(ss["image_key"]), width="stretch",
                 caption=ss.get("image_name", ""), output_format="JPEG")
        h, w = state.image().shape[:2]
        face = ss.get("face_choice")
        which = "" if face is None else (f", face {face + 1}" if isinstance(face, int)
                                         else ", a face box of your own")
        st.caption(f"{w} x {h} px{which}")


def status(o: state.Outcome, stages: Iterable[str]) -> bool:
    """Say, for each stage, whether it ran, gave up (st.warning with what to try) or is not
    available (st.info). Returns True when every stage in ``stages`` ran."""
    all_ok = True
    for s in stages:
        st_s = o.status.get(s)
        msg = o.messages.get(s, "")
        title = state.STAGE_TITLES[s]
        if st_s == "ok":
            continue
        all_ok = False
        if st_s == "unavailable":
            st.info(f"**{title}: this stage is not available yet.** {msg}")
        elif st_s == "skipped":
            st.info(f"**{title}** did not run: it {msg}. Fix that stage first (see its page).")
        elif st_s == "failed":
            hint = "" if "try" in msg.lower() else (
                " Try the sliders on this page, another photo (frontal, evenly lit, one "
                "face), or load points on the Input page.")
            st.warning(f"**{title} gave up:** {msg.rstrip('.')}.{hint}")
        else:
            st.error(f"**{title} failed unexpectedly:** {msg}. This is a bug in the stage; "
                     "the other pages still show what they can.")
    return all_ok


def timings(o: state.Outcome | None, stages: Iterable[str], t0: float,
            extra: dict[str, float] | None = None) -> None:
    """The stage timings (as computed, before caching) and this page's server time."""
    stages = list(stages)
    rows = []
    if o is not None:
        for s in state.STAGES:
            if s in o.a.timings or s in o.status:
                rows.append({"stage": state.STAGE_TITLES[s],
                             "ms": round(1000 * o.a.timings[s], 1) if s in o.a.timings else None,
                             "status": o.status.get(s, ""),
                             "on this page": "yes" if s in stages else ""})
    for name, sec in (extra or {}).items():
        rows.append({"stage": name, "ms": round(1000 * sec, 1), "status": "ok",
                     "on this page": "yes"})
    server = time.perf_counter() - t0
    st.session_state["server_ms"] = 1000 * server
    with st.expander(f"Stage timings (this page's server time: {1000 * server:.0f} ms)"):
        if rows:
            st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")
        st.caption("Each stage is cached on the image and the parameters it and the stages "
                   "before it use: the times are those of the run that computed it.")


def show(img: np.ndarray, caption: str = "", *, side: int = DISPLAY_SIDE) -> None:
    """An image, downscaled for the browser, as JPEG (photos) or PNG (masks)."""
    show_encoded(encode(img, side=side), caption)


def encode(img: np.ndarray, *, side: int = DISPLAY_SIDE) -> tuple[bytes, str]:
    """What :func:`show` sends for ``img``, as ``(bytes, format)`` (``logic.encode_for_screen``:
    downscaled to ``side``, JPEG for photos, PNG for masks). A page can cache the bytes of a
    picture that does not change."""
    return logic.encode_for_screen(img, side=side)


def show_encoded(encoded: tuple[bytes, str], caption: str = "") -> None:
    """Show the ``(bytes, format)`` of :func:`encode` (Streamlit sends the bytes as they are)."""
    data, fmt = encoded
    st.image(data, caption=caption or None, width="stretch", output_format=fmt)


def fit_mask(mask: np.ndarray, side: int = DISPLAY_SIDE) -> np.ndarray:
    """A bool mask at the size :func:`logic.fit_width` gives its image (nearest neighbour)."""
    m = np.asarray(mask)
    h, w = m.shape[:2]
    if max(h, w) <= side:
        return m
    f = side / max(h, w)
    import cv2

    small = cv2.resize(m.astype(np.uint8), (max(1, round(w * f)), max(1, round(h * f))),
                       interpolation=cv2.INTER_NEAREST)
    return small.astype(bool)


def share(mask: np.ndarray) -> str:
    return f"{100 * float(np.count_nonzero(mask)) / mask.size:.1f} % of pixels"


def param(kind: str, label: str, stage: str, name: str, *args: Any, **kw: Any) -> Any:
    """A widget bound to ``params.<stage>.<name>``: ``kind`` is a Streamlit widget name
    ("slider", "number_input", "checkbox", "select_slider", "radio", "selectbox").

    The widget's key is ``w.<stage>.<name>``; it is primed from the current Params when the
    page draws it, and a change is written back to ``st.session_state["params"]``: by the
    widget's callback, before the page's script runs again, so that a page which reads
    ``state.params()`` before drawing its controls (its equations, its captions, the pictures
    of a value no stage reads) shows the new value on the same run, and again here.
    """
    stage_params = getattr(state.params(), stage)
    if not hasattr(stage_params, name):  # a parameter this build does not have
        return None
    cur = getattr(stage_params, name)
    key = f"w.{stage}.{name}"
    if key not in st.session_state:
        st.session_state[key] = cur
    args, kw = _within_spec(kind, stage, name, args, kw)
    if kind == "slider" and len(args) >= 2 and not isinstance(cur, tuple):
        args = (min(args[0], type(args[0])(cur)), max(args[1], type(args[1])(cur)), *args[2:])
    value = getattr(st, kind)(label, *args, key=key, on_change=_write_back,
                              args=(stage, name, key), **kw)
    value = _as_type(value, cur)
    if value != cur:
        from facegen.errors import InvalidParamsError

        try:
            state.set_param(stage, name, value)
        except InvalidParamsError as exc:   # e.g. a minimum moved above its maximum
            st.warning(str(exc))
    return value


def _as_type(value: Any, cur: Any) -> Any:
    """A widget's value in the type of the parameter's current value."""
    if isinstance(cur, tuple):
        return tuple(type(c)(v) for c, v in zip(cur, value, strict=True))
    if isinstance(cur, bool):
        return bool(value)
    if isinstance(cur, int):
        return int(value)
    if isinstance(cur, float):
        return float(value)
    return value


def _write_back(stage: str, name: str, key: str) -> None:
    """A parameter widget's ``on_change``: its new value into the session's Params (a value
    Params refuses is left to :func:`param`, which says why on the page)."""
    from facegen.errors import InvalidParamsError

    cur = getattr(getattr(state.params(), stage), name)
    try:
        state.set_param(stage, name, _as_type(st.session_state[key], cur))
    except (InvalidParamsError, KeyError, TypeError, ValueError):
        pass


def _within_spec(kind: str, stage: str, name: str, args: tuple, kw: dict) -> tuple[tuple, dict]:
    """Slider and number-input bounds clipped to the field's declared range
    (``facegen.params.field_spec``), so a widget never offers a value Params refuses."""
    from facegen.errors import InvalidParamsError
    from facegen.params import field_spec

    try:
        spec = field_spec(stage, name)
    except InvalidParamsError:
        return args, kw
    if spec.kind not in ("float", "int", "range"):
        return args, kw
    lo, hi = spec.lo, spec.hi
    if kind == "slider" and len(args) >= 2:
        a0, a1 = args[0], args[1]
        n0, n1 = max(a0, type(a0)(lo)), a1 if hi == float("inf") else min(a1, type(a1)(hi))
        if n0 < n1:
            args = (n0, n1, *args[2:])
    elif kind == "number_input" and not args:
        num = int if spec.kind == "int" else float
        kw.setdefault("min_value", num(lo))
        if hi != float("inf"):
            kw.setdefault("max_value", num(hi))
    return args, kw


def other_params(stage: str, shown: Iterable[str], *,
                 title: str = "More parameters (the project's additions to the paper)") -> None:
    """Widgets for the numeric and boolean fields of ``params.<stage>`` that the page does not
    draw itself (so that every threshold of the build is reachable), in an expander."""
    import dataclasses

    shown = set(shown)
    obj = getattr(state.params(), stage)
    fields = [f for f in dataclasses.fields(obj) if f.name not in shown
              and isinstance(getattr(obj, f.name), (bool, int, float))]
    if not fields:
        return
    with st.expander(title):
        for f in fields:
            v = getattr(obj, f.name)
            label = f.name.replace("_", " ")
            if isinstance(v, bool):
                param("checkbox", label, stage, f.name)
            elif isinstance(v, int):
                param("number_input", label, stage, f.name, step=1)
            else:
                param("number_input", label, stage, f.name, step=0.01, format="%.4g")


def reset_stage_button(stages: Sequence[str], label: str = "Reset this page's parameters") -> None:
    """A button that puts the stages' parameters back to the paper's defaults."""
    if st.button(label, key=f"reset.{'.'.join(stages)}",
                 help="Back to the values of the current mode (the sidebar's switch)."):
        d = state.mode_params(st.session_state["mode"])
        st.session_state["params"] = state.params().replace(
            **{s: getattr(d, s) for s in stages})
        for s in stages:
            state.forget_widgets(f"w.{s}.")
        st.rerun()


def trace_table(o: state.Outcome, names: Iterable[str]) -> None:
    """Why each point is where it is: the rule steps of ``a.trace`` for these points."""
    names = set(names)
    rows = [{"point": t.point, "rule": t.rule, "action": t.action,
             "x, y": "" if t.xy is None else f"{t.xy[0]:.1f}, {t.xy[1]:.1f}",
             "before": "" if t.before is None else f"{t.before[0]:.1f}, {t.before[1]:.1f}",
             "note": t.note} for t in o.a.trace if t.point in names]
    manual = {n: xy for n, xy in (st.session_state.get("manual_points") or {}).items()
              if n in names}
    rows += logic.manual_trace(manual, o.a.points)
    if rows:
        st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")
    else:
        st.caption("No rule trace for these points.")


def point_table(pts, names: Iterable[str]) -> None:
    from facegen.points import POINT_SPECS

    rows = [{"point": n, "source": pts.meta[n].source, "x": round(pts[n][0], 1),
             "y": round(pts[n][1], 1), "rule": pts.meta[n].rule,
             "MPEG-4": POINT_SPECS[n].mpeg4 or ""} for n in names if n in pts]
    if rows:
        st.dataframe(pd.DataFrame(rows), hide_index=True, width="stretch")


def other_maps(maps: dict[str, np.ndarray], keys: Sequence[str], view) -> None:
    """An open expander with the stage's remaining maps, three a row; ``view`` crops/zooms."""
    if not keys:
        return
    with st.expander(f"Other maps of these stages: {', '.join(keys)}", expanded=True):
        cols = st.columns(3)
        for i, k in enumerate(keys):
            with cols[i % 3]:
                a = maps[k]
                show(view(a if a.dtype == bool else draw.heat_picture(a)), k, side=360)


def why_points(o: state.Outcome, names: Iterable[str], stages: Iterable[str], t0: float) -> None:
    """The closing section of a point page: the points, their rule trace, the timings."""
    names = list(names)
    st.subheader("Why each point is where it is")
    point_table(logic.merge_manual(o.a.points, st.session_state.get("manual_points") or {}),
                names)
    trace_table(o, names)
    timings(o, stages, t0)


# --- placing points by hand ------------------------------------------------------------------
class _Encoded:
    """Bytes already encoded, handed to ``streamlit_image_coordinates`` as its "image":
    the component asks its source to ``save`` itself, so the page's cached JPEG is sent as it
    is instead of being encoded again by Pillow on every rerun."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def save(self, buf, format=None, **kw) -> None:
        buf.write(self.data)


ZOOMS = {"face": 1.0, "2x": 2.0, "4x": 4.0, "8x": 8.0, "16x": 16.0}


def point_picker(page: str, img: np.ndarray, pts, names: Sequence[str], base: logic.View, *,
                 side: int = DISPLAY_SIDE, caption: str = "", compact: bool = False) -> None:
    """A picture of the points on which a click puts the chosen point: pick a point, click
    its right place (zoom in for sub-pixel precision), undo, or go back to the detected
    points. The points are in full-image coordinates and drawn over the full-size photo
    (``img``), so a click is exact at any zoom; hand-placed points are drawn in a white
    square. Widget keys ``fix.<page>.point``, ``.zoom``, ``.click``, ``.undo``, ``.reset``."""
    from streamlit_image_coordinates import streamlit_image_coordinates

    from facegen.points import POINT_SPECS

    ss = st.session_state
    manual = ss.get("manual_points") or {}
    names = list(dict.fromkeys(names))
    if not names:
        return
    key = f"fix.{page}"

    def label(n: str) -> str:
        s = POINT_SPECS[n]
        extra = " (hand)" if n in manual else ("" if n in pts else " (not found)")
        return f"{n}{' · Table 1' if s.correction else ''}{extra}"

    # the choice survives page switches (Streamlit forgets the state of widgets not drawn)
    kept = ss.setdefault("fix_choice", {}).get(page, (None, "face"))
    if ss.get(f"{key}.point") not in names:
        missing = [n for n in names if n not in pts]
        ss[f"{key}.point"] = kept[0] if kept[0] in names else (
            missing[0] if missing else names[0])
    if f"{key}.zoom" not in ss:
        ss[f"{key}.zoom"] = kept[1]
    c1, c2 = st.columns([1, 1] if compact else [2, 3], vertical_alignment="bottom")
    name = c1.selectbox("Point to place", names, key=f"{key}.point", format_func=label,
                        help="Choose a point, then click its right place on the picture.")
    zoom_help = "Zoom in around the chosen point to place it to a fraction of a pixel."
    if compact:  # a narrow column: a drop-down, not five buttons that do not fit
        zoom = c2.selectbox("Zoom", list(ZOOMS), key=f"{key}.zoom", help=zoom_help)
    else:
        zoom = c2.segmented_control("Zoom", list(ZOOMS), key=f"{key}.zoom",
                                    help=zoom_help) or "face"
    ss["fix_choice"][page] = (name, zoom)
    center = pts[name] if name in pts else None
    view = logic.zoom_view(base, center, ZOOMS[zoom], img.shape, side=side)
    base_rgb = state.view_rgb(view, sharp=True) if img is state.image() else None
    shown = logic.draw_points_view(img, view, pts, manual=manual, selected=name,
                                   sharp=True, shown=base_rgb)
    data = logic.encode_image(shown, "JPEG", quality=92)
    click = streamlit_image_coordinates(_Encoded(data), key=f"{key}.click", width="stretch",
                                        image_format="JPEG", cursor="crosshair")
    c3, c4 = st.columns([2, 3], vertical_alignment="center")[:2] if compact else \
        st.columns([2, 3, 1], vertical_alignment="center")[:2]
    c3.button("Undo", key=f"{key}.undo", on_click=state.undo_points,
              disabled=not ss.get("manual_undo"), icon=":material/undo:", width="stretch")
    c4.button("Detected points" if compact else "Back to the detected points",
              key=f"{key}.reset", on_click=state.reset_points,
              help="Back to the detected points: forget every point placed by hand (and "
                   "points loaded from a file); Undo brings them back.",
              disabled=not manual and ss.get("points_override") is None, width="stretch")
    px = (view.box[2] - view.box[0]) / max(1, shown.shape[1])
    st.caption((caption + " " if caption else "") +
               f"Click where **{name}** belongs; zoom in to place it finer (each pixel of "
               f"this picture is {px:.2g} photo pixels). Points placed by hand are drawn in a "
               "square, marked *manual*, and stay when thresholds change.")
    if click and click.get("unix_time") != ss.get("fix_click_done"):
        ss["fix_click_done"] = click.get("unix_time")
        xy = logic.click_to_image(click, view)
        if xy is not None:
            state.place_point(name, xy)
            st.rerun()


# --- modes side by side ----------------------------------------------------------------------
def compare_modes(page: str, stage: str, render, *, what: str = "") -> None:
    """A "compare with the paper" toggle (key ``compare.<page>``): when on, the page's main
    picture with the current parameters beside the same picture with the paper's (with the
    robust mode's when the paper's are the current mode). ``render(outcome)`` returns
    ``(rgb, caption)`` or None when that analysis has nothing to show."""
    ss = st.session_state
    mode = ss["mode"]
    other = "paper" if mode != "paper" else "robust"
    label = "the paper" if other == "paper" else "the robust mode"
    if not st.toggle(f"Compare with {label}", key=f"compare.{page}",
                     help=f"The same {what or 'map'} computed with the parameters of "
                          f"{label}, beside yours."):
        return
    theirs = state.mode_params(other)
    cols = st.columns(2)
    for col, p, title in ((cols[0], None, f"Yours ({state.MODES[mode]} mode, as set)"),
                          (cols[1], theirs, f"{state.MODES[other]} mode")):
        with col:
            o = state.outcome(stage, p)
            shown = None if o.blocked else render(o)
            if shown is None:
                first = next((s for s in state.STAGES if o.status.get(s) not in (None, "ok")),
                             stage)
                st.info(f"**{title}**: nothing to show; the "
                        f"{state.STAGE_TITLES[first].lower()} stage did not finish "
                        f"({o.messages.get(first, 'no result')}).")
            else:
                show(shown[0], f"{title}: {shown[1]}")


def points_render(names: Iterable[str], *, margin: float = 0.12):
    """A ``render`` for :func:`compare_modes`: these points of an analysis (full-image
    coordinates) over the photo, zoomed to its face."""
    names = set(names)

    def render(o):
        img = state.image()
        found = {n: o.a.points[n] for n in o.a.points if n in names}
        if not found or o.a.face is None:
            return None
        v = logic.face_view(o.a.face, img.shape, side=DISPLAY_SIDE, margin=margin,
                            points_xy=np.array(list(found.values())))
        return (logic.draw_points_view(img, v, found, shown=state.view_rgb(v)),
                f"{len(found)} points found")

    return render


# --- a stage page ------------------------------------------------------------------------------
class StagePage:
    """The scaffold of every analysis stage page (Skin, Noise filtering, Face region, Eyes
    and brows, Mouth and nose): :func:`header` (title, explanation); then, in the page's
    :func:`fragment`, :meth:`begin` (the equations, the controls column and the view column)
    and :meth:`finish`, which says what later steps did to the stage's points
    (:func:`later_changes`), the points and their trace, and the timings.

    ``key`` names the page in widget keys (``later.<key>``, ``compare.<key>``)."""

    def __init__(self, key: str, title: str, intro: str, *,
                 ratio: Sequence[float] = (1, 3)) -> None:
        self.key = key
        self.title = title
        self.ratio = list(ratio)
        self.t0 = header(title, intro)

    def begin(self, equations: Sequence[tuple[str, str]] = (), *, more: str = "",
              expanded: bool = True) -> None:
        """The body's start, in the page's :func:`fragment`: the equations (with the current
        values) and the controls and view columns. On a fragment's run (the header did not
        run) the timings count from here."""
        self.t0 = run_start(self.t0)
        equations_expander(equations, more=more, expanded=expanded)
        self.controls, self.view = st.columns(self.ratio, gap="large")

    def finish(self, o: state.Outcome, stages: Iterable[str], *,
               names: Iterable[str] = (), stage_title: str | None = None,
               extra: dict[str, float] | None = None) -> None:
        """The closing sections: later changes to ``names`` (when the page has points), the
        points with their rule trace, the timings of ``stages``."""
        names = list(names)
        if names:
            later_changes(self.key, o, names, stage_title or self.title)
            why_points(o, names, stages, self.t0)
        else:
            timings(o, stages, self.t0, extra)


def later_changes(key: str, o: state.Outcome, names: Sequence[str], stage_title: str) -> list:
    """Say which of this stage's points a later step (the consistency check, the face-shape
    fit, the deformable mesh) replaced or moved, by which step, how far (px and % of the eye
    distance) and why, and offer the stage's points beside the final ones (toggle
    ``later.<key>``). Returns the rows of ``logic.later_changes``."""
    final = state.outcome("corrections")
    if o.blocked or final.blocked:
        return []
    later = final.a.trace[len(o.a.trace):] if len(final.a.trace) >= len(o.a.trace) else []
    rows = logic.later_changes(o.a.points, final.a.points, later,
                               [n for n in names if not _is_correction(n)])
    st.subheader("What the later steps did with these points")
    if not rows:
        st.caption(f"No later step moved or replaced the points of the {stage_title.lower()} "
                   "stage: the Points page, the deformation and the exports use them as "
                   "found here.")
        return rows
    st.info(logic.changes_sentence(rows, stage_title))
    if st.toggle("Show what this stage found beside the points the deformation uses",
                 key=f"later.{key}",
                 help="Left: the points as this stage's rules found them. Right: the final "
                      "points, with an arrow from each replaced point to where it went."):
        img = state.image()
        xy = [r[k] for r in rows for k in ("found", "final") if r[k] is not None]
        v = logic.face_view(o.a.face, img.shape, side=DISPLAY_SIDE, margin=0.15,
                            points_xy=np.array(xy))
        base = state.view_rgb(v)
        located = [n for n in names if not _is_correction(n)]
        here = {n: o.a.points[n] for n in located if n in o.a.points}
        there = {n: final.a.points[n] for n in located if n in final.a.points}
        c1, c2 = st.columns(2)
        with c1:
            show(logic.draw_points_view(img, v, here, shown=base),
                 f"As the {stage_title.lower()} stage found them ({len(here)} points)")
        with c2:
            shown = logic.draw_points_view(img, v, there, shown=base)
            show(logic.draw_changes(shown, v, rows),
                 "As the deformation uses them: red rings where the stage had them, "
                 "arrows to where a later step put them")
    st.dataframe(pd.DataFrame([{
        "point": r["point"], "by": r["by"] + ("" if r["what"] == "moved" else f" ({r['what']})"),
        "px": None if r["px"] is None else round(r["px"], 1),
        "% eye dist.": None if r["eye_pct"] is None else round(r["eye_pct"], 1),
        "why": r["why"],
        "found": "" if r["found"] is None else f"{r['found'][0]:.1f}, {r['found'][1]:.1f}",
        "final": "" if r["final"] is None else f"{r['final'][0]:.1f}, {r['final'][1]:.1f}",
        } for r in rows]), hide_index=True, width="stretch",
        column_config={"px": st.column_config.NumberColumn("px", width="small"),
                       "% eye dist.": st.column_config.NumberColumn(
                           "% eye dist.", width="small",
                           help="The move in % of the distance between the eye centres"),
                       "why": st.column_config.TextColumn("why", width="large")})
    return rows


def _is_correction(name: str) -> bool:
    from facegen.points import POINT_SPECS

    return POINT_SPECS[name].correction


# --- uploads, never dropped --------------------------------------------------------------------
def stash_upload(widget_key: str = "upload") -> None:
    """The upload widget's ``on_change``: keep the file's bytes in the session at once (a
    callback runs before any page script), so that leaving the Input page while the photo
    is being applied does not lose it: :func:`apply_pending_upload` applies it on whichever
    page runs next."""
    up = st.session_state.get(widget_key)
    if up is None:
        return
    st.session_state["upload_pending"] = (up.name, up.getvalue())
    st.session_state.setdefault("uploads_seen", set()).add(getattr(up, "file_id", None))


def _session_uploads() -> dict:
    """``file_id -> UploadedFileRec`` of the files this browser session sent to the server
    (Streamlit's uploaded-file store; empty when it cannot be read). A file sent while the
    user switched pages reaches the store, but no widget hands it to a script: Streamlit
    drops the upload widget's state on a page change."""
    try:
        from streamlit.runtime.scriptrunner import get_script_run_ctx

        ctx = get_script_run_ctx()
        storage = getattr(ctx.uploaded_file_mgr, "file_storage", None)
        return dict(storage.get(ctx.session_id, {})) if storage is not None else {}
    except Exception:  # another Streamlit build, or no script context (AppTest)
        return {}


def mark_uploads_seen() -> None:
    """Every file this session sent so far has been handed to its widget (the Input page
    calls this at the end of its run, after its upload widgets)."""
    st.session_state.setdefault("uploads_seen", set()).update(_session_uploads())


def _dropped_upload() -> tuple[str, bytes] | None:
    """A photo this session sent that no widget handed over (the page was left while it was
    on its way), newest last; None when there is none."""
    seen = st.session_state.setdefault("uploads_seen", set())
    allowed = tuple(f".{e}" for e in logic.ALLOWED_UPLOAD_TYPES)
    found = None
    for fid, rec in _session_uploads().items():
        if fid in seen:
            continue
        seen.add(fid)
        if str(rec.name).lower().endswith(allowed):
            found = (rec.name, bytes(rec.data))
    return found


def apply_pending_upload(*, scan: bool = True) -> None:
    """Apply the upload :func:`stash_upload` kept (on any page), or one that reached the
    server while the user left the Input page (:func:`_dropped_upload`), and say so: "Now
    analysing ..." or why it was refused (the previous photo stays). Forgotten only once
    applied or refused, so a run interrupted while decoding it tries again on the next
    one. ``scan``: look for such a photo (not on the Input page, whose widgets hand over
    what they hold)."""
    ss = st.session_state
    pending = ss.get("upload_pending")
    if not pending:
        dropped = _dropped_upload() if scan else None
        if dropped is None:
            return
        ss["upload_pending"] = pending = dropped
    name, data = pending
    import facegen
    from facegen.errors import FaceGenError

    try:
        logic.check_upload(name, len(data))
        img = facegen.load_image(data, max_pixels=logic.MAX_UPLOAD_PIXELS)
        facegen.io.require_color(img)
    except FaceGenError as exc:
        ss["upload_pending"] = None
        ss["upload_error"] = (name, str(exc))
        ss["notice"] = ("error", f"The upload {name} was refused: {exc}. Still analysing "
                                 f"{ss.get('image_name', 'the previous photo')}.")
        return
    ss["upload_error"] = None
    ss["upload_done"] = logic.image_key(img)
    new_photo(img, name.rsplit(".", 1)[0], "upload",
              done=f"Now analysing your upload {name} ({img.shape[1]} x {img.shape[0]} px).",
              encoded=(bytes(data), logic.MAX_UPLOAD_PIXELS))
    ss["upload_pending"] = None


# --- a new photo, and the thresholds tuned on the last one ---------------------------------------
KEEP_PARAMS = {"keep": "Keep my tuned thresholds", "reset": "Reset them to the mode's values"}


def new_photo(rgb: np.ndarray, name: str, source: str, *, done: str = "", **kw: Any) -> None:
    """Make ``rgb`` the session's photo (``state.set_image``) and apply the choice of the
    Input page's *A new photo* switch (``new_photo_params``: keep the thresholds tuned on the
    last photo, or reset them to the mode's values); the notice says which it did, and how
    many values differ from the mode's."""
    ss = st.session_state
    state.set_image(rgb, name, source, **kw)
    mode = ss.get("mode", state.DEFAULT_MODE)
    base = state.mode_params(mode)
    diff = logic.params_diff(state.params(), base)
    how = ss.get("new_photo_params", "keep")
    text = done or f"Now analysing {name}."
    if diff and how == "reset":
        state.set_params(base)
        text += (f" Your {len(diff)} tuned value{'s' if len(diff) != 1 else ''} "
                 f"({_few(diff)}) went back to the {state.MODES[mode]} mode's, as the Input "
                 "page's *A new photo* switch says.")
        ss["params_kept"] = None
    elif diff:
        text += (f" Your {len(diff)} tuned value{'s' if len(diff) != 1 else ''} "
                 f"({_few(diff)}) {'were' if len(diff) != 1 else 'was'} kept for it; the Input "
                 "page can reset them.")
        ss["params_kept"] = diff
    else:
        ss["params_kept"] = None
    ss["notice"] = ("success", text)


def _few(names: Sequence[str], n: int = 4) -> str:
    return ", ".join(names[:n]) + (f" and {len(names) - n} more" if len(names) > n else "")
