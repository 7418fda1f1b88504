"""Tuning: sweep one threshold over a set of faces, see the error curve of every feature group
and the missing rate, open the worst faces, and keep the best value.

Session keys of this page (all ``tune.*``): ``tune.set`` (which faces), ``tune.zip`` (the
uploaded zip), ``tune.n`` (how many faces), ``tune.stage``, ``tune.param``,
``tune.range.<parameter>``, ``tune.count``, ``tune.criterion`` (the sweep's settings),
``tune.run`` (the button),
``tune.result`` (the last sweep: a dict with its settings ``key``, the ``TuneResult``, the face
sources and the set's name), ``tune.chart``, ``tune.faces`` (the per-face table), ``tune.face``,
``tune.open`` (open a face) and ``tune.apply`` (apply the best value).
"""

import ast
import dataclasses
import hashlib
import math
import tempfile
from pathlib import Path

import state
import streamlit as st
import ui

import facegen
from facegen.data import SYNTHETIC_DIR
from facegen.errors import FaceGenError
from facegen.tools.evaluate import match_files
from facegen.tools.tune import (
    CRITERIA,
    MAX_ZIP_BYTES,
    Axis,
    extract_zip,
    first_stage,
    parse_name,
    sweep_values,
)

t0 = ui.page(
    "Tuning",
    "A threshold moved while looking at one photo fits that photo. Here it is judged on a "
    "**set of faces with known points**: the analysis runs on every face once per value, and "
    "each run is scored as `facegen evaluate` scores it, per feature group. Choose a set, a "
    "stage and one of its parameters; the curves show the error of each group and the share "
    "of points not found as the value moves, with the session's value marked. The stages "
    "before the parameter's own run once per face, so an eye threshold sweeps fast. Open a "
    "face from the table to see why it fails, or keep the best value.",
    equations=[
        ("The normalised mean error of a group of N points found, in % of the distance "
         "between the reference's outer eye corners:",
         r"\mathrm{NME}=\frac{100}{N}\sum_{i=1}^{N}\frac{\lVert \hat p_i-p_i\rVert}"
         r"{\lVert p_{\text{eye r outer}}-p_{\text{eye l outer}}\rVert}"),
        ("The missing rate: the share of reference points the analysis does not find.",
         r"\mathrm{fail}=100\,\frac{N_{\text{ref}}-N_{\text{found}}}{N_{\text{ref}}}"),
    ],
    expanded=False,
)

PAGES_DIR = Path(__file__).resolve().parent
#: the stage page where each parameter stage's results are shown
STAGE_PAGE = {"work": "input", "detect": "input", "skin": "skin", "cleanup": "cleanup",
              "face": "face", "eyes": "eyes", "brows": "eyes", "mouth": "mouth", "nose": "mouth",
              "points": "points"}
PAGE_TITLE = {"input": "Input", "skin": "Skin", "cleanup": "Noise filtering",
              "face": "Face region", "eyes": "Eyes and brows", "mouth": "Mouth and nose",
              "points": "Points"}
STAGE_LABEL = {"work": "Working resolution", "detect": "Face candidates", "skin": "Skin",
               "cleanup": "Noise filtering", "face": "Face region", "eyes": "Eyes",
               "brows": "Brows", "mouth": "Mouth", "nose": "Nose", "points": "Points"}
SETS = {"synthetic easy": "easy", "synthetic hard": "hard", "uploaded zip": None}


@st.cache_data(show_spinner=False)
def slider_specs() -> dict:
    """The parameter widgets of the stage pages, read from their source: (stage, field) ->
    ``{"kind", "label", "lo", "hi", "step", "options", "page"}``, so the sweep offers the same
    range as the parameter's slider."""
    out = {}
    for path in sorted(PAGES_DIR.glob("*.py")):
        if path.name == Path(__file__).name:
            continue
        try:
            tree = ast.parse(path.read_text(encoding="utf-8"))
        except (OSError, SyntaxError):
            continue
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "param" and isinstance(node.func.value, ast.Name)
                    and node.func.value.id == "ui" and len(node.args) >= 4):
                continue
            vals = []
            for a in node.args:
                try:
                    vals.append(ast.literal_eval(a))
                except ValueError:
                    vals.append(None)
            kind, label, stage, name, rest = vals[0], vals[1], vals[2], vals[3], vals[4:]
            if not (isinstance(stage, str) and isinstance(name, str)):
                continue
            kw = {}
            for k in node.keywords:
                try:
                    kw[k.arg] = ast.literal_eval(k.value)
                except ValueError:
                    pass
            spec = {"kind": kind, "label": label if isinstance(label, str) else name,
                    "page": path.stem}
            if kind == "slider" and len(rest) >= 2 and all(
                    isinstance(v, (int, float)) for v in rest[:2]):
                spec.update(lo=rest[0], hi=rest[1], step=kw.get("step"))
            elif kind in ("radio", "selectbox", "select_slider") and rest and \
                    isinstance(rest[0], list):
                spec["options"] = list(rest[0])
            out[(stage, name)] = spec
    return out


def declared(stage: str, name: str):
    """facegen.params' declared FieldSpec of a parameter (None when this build has none)."""
    fn = getattr(facegen.params, "field_spec", None)
    if fn is None:
        return None
    try:
        return fn(stage, name)
    except FaceGenError:
        return None


def choices(stage: str, value) -> list[dict]:
    """The sweepable parameters of a stage: ``{"name", "field", "index", "label", "kind",
    "lo", "hi", "step", "options", "source"}`` (a range parameter gives its two bounds)."""
    out = []
    sliders = slider_specs()
    for f in dataclasses.fields(value):
        v = getattr(value, f.name)
        ui_spec = sliders.get((stage, f.name), {})
        spec = declared(stage, f.name)
        label = ui_spec.get("label", f.name.replace("_", " "))
        page = ui_spec.get("page")
        if isinstance(v, bool):
            out.append({"name": f"{stage}.{f.name}", "label": label, "kind": "bool",
                        "options": [False, True], "source": page})
        elif isinstance(v, (int, float)):
            opts = ui_spec.get("options") or (list(spec.choices) if spec is not None and
                                              spec.kind == "choice" else None)
            item = {"name": f"{stage}.{f.name}", "label": label, "source": page,
                    "kind": "int" if isinstance(v, int) else "float"}
            if opts:
                item.update(kind="choice", options=opts)
            else:
                item.update(_numeric_range(ui_spec, spec, v))
            out.append(item)
        elif isinstance(v, str):
            opts = ui_spec.get("options") or (list(spec.choices) if spec is not None and
                                              spec.choices else None)
            if opts:
                out.append({"name": f"{stage}.{f.name}", "label": label, "kind": "choice",
                            "options": opts, "source": page})
        elif isinstance(v, tuple) and len(v) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            for i, side in enumerate(("low", "high")):
                item = {"name": f"{stage}.{f.name}[{i}]", "label": f"{label}: {side} end",
                        "kind": "float", "source": page}
                item.update(_numeric_range(ui_spec, spec, v[i]))
                out.append(item)
    return out


def _numeric_range(ui_spec: dict, spec, v) -> dict:
    """The slider's range when the stage page has one, else the declared range when it is
    finite and not absurdly wide, else a factor of 3 around the value."""
    if "lo" in ui_spec:
        return {"lo": float(ui_spec["lo"]), "hi": float(ui_spec["hi"]),
                "step": ui_spec.get("step"), "range_from": "its slider"}
    lo = hi = None
    if spec is not None and isinstance(spec.lo, (int, float)) and \
            isinstance(spec.hi, (int, float)):
        lo, hi = float(spec.lo), float(spec.hi)
    v = float(v)
    around = (v / 3, v * 3) if v > 0 else ((v * 3, v / 3) if v < 0 else (0.0, 1.0))
    if lo is None or not (math.isfinite(lo) and math.isfinite(hi)) or \
            (v != 0 and hi - lo > 50 * abs(v)):
        a, b = around
        if lo is not None and math.isfinite(lo):
            a = max(a, lo)
        if hi is not None and math.isfinite(hi):
            b = min(b, hi)
        return {"lo": a, "hi": b, "step": None, "range_from": "around the value"}
    return {"lo": lo, "hi": hi, "step": None, "range_from": "its declared range"}


# --- the set of faces -----------------------------------------------------------------------
@st.cache_resource(max_entries=4, show_spinner=False)
def zip_folder(digest: str, data: bytes) -> tuple[str, list[str]]:
    """An uploaded zip unpacked (facegen.tools.tune.extract_zip) into a temporary folder, once per
    content; returns the folder and the entries left out."""
    folder = Path(tempfile.mkdtemp(prefix=f"facegen-tune-{digest[:8]}-"))
    return str(folder), extract_zip(data, folder)


def faces_of(folder: Path) -> dict[str, tuple[Path, Path]]:
    """id -> (image, reference) for the ids that have both."""
    imgs, refs = match_files(folder, "images"), match_files(folder, "points")
    return {k: (imgs[k], refs[k]) for k in imgs if k in refs}


controls, view = st.columns([1, 3], gap="large")
with controls:
    set_name = st.radio("Faces", list(SETS), key="tune.set", horizontal=False,
                        help="The synthetic sets ship with exact points; a zip holds images "
                             "and reference point files (our JSON, iBUG .pts, a JSON list "
                             "of 68 points) with the same names.")
    folder = None
    if SETS[set_name] is not None:
        folder = SYNTHETIC_DIR / SETS[set_name]
        set_label = set_name
    else:
        up = st.file_uploader("A zip of images with their reference point files", type=["zip"],
                              key="tune.zip", max_upload_size=MAX_ZIP_BYTES // 2**20)
        set_label = up.name if up is not None else ""
        if up is not None:
            data = up.getvalue()
            try:
                path, refused = zip_folder(hashlib.sha1(data).hexdigest(), data)
                folder = Path(path)
                if refused:
                    st.caption(f"Left out {len(refused)} entries (hidden files, metadata).")
            except (FaceGenError, OSError) as exc:
                st.error(f"This zip cannot be used: {exc}")
    faces = faces_of(folder) if folder is not None and folder.is_dir() else {}
    if folder is not None and not faces:
        st.warning("No image here has a reference point file with the same name.")
    n = 0
    if faces:
        n = int(st.number_input(f"Faces to use (of {len(faces)})", 1, len(faces),
                                min(len(faces), 20), key="tune.n",
                                help="The first N, in name order: fewer is faster."))

    p = state.params()
    stages = [f.name for f in dataclasses.fields(p) if f.name != "warp"]
    default_stage = stages.index("eyes") if "eyes" in stages else 0
    stage = st.selectbox("Stage", stages, index=default_stage, key="tune.stage",
                         format_func=lambda s: STAGE_LABEL.get(s, s))
    items = choices(stage, getattr(p, stage))
    by_name = {it["name"]: it for it in items}
    # the page's sliders first, in the page's order; the others after them
    order = sorted(items, key=lambda it: (it["source"] is None, 0))
    pname = st.selectbox("Parameter", [it["name"] for it in order], key="tune.param",
                         format_func=lambda nm: f"{by_name[nm]['label']} ({nm})")
    item = by_name[pname]
    st_, fld, idx = parse_name(pname, p)
    current = Axis(pname, st_, fld, idx, ()).current(p)
    values: list = []
    if item["kind"] in ("int", "float"):
        lo, hi = item["lo"], item["hi"]
        lo, hi = min(lo, float(current)), max(hi, float(current))
        if idx is not None:   # one bound of a (low, high) pair: it may not pass the other one
            other = float(getattr(getattr(p, st_), fld)[1 - idx])
            gap = float(item.get("step") or (hi - lo) / 100)
            if idx == 0:
                hi = min(hi, other - gap)
            else:
                lo = max(lo, other + gap)
        step = item.get("step")
        if item["kind"] == "int":
            rng = st.slider("Range", int(lo), int(hi), (int(lo), int(hi)), step=int(step or 1),
                            key=f"tune.range.{pname}")
        else:
            kw = {"step": float(step)} if step else {}
            rng = st.slider("Range", float(lo), float(hi), (float(lo), float(hi)),
                            key=f"tune.range.{pname}", **kw)
        count = st.slider("Number of values", 3, 25, 9, key="tune.count")
        st.caption(f"The range of {item['range_from']}; the session's value "
                   f"({current:g}) is always among the values.")
        if rng[1] > rng[0]:
            values = sweep_values(pname, rng[0], rng[1], count, p)
        else:
            values = [rng[0]]
        if current not in values and rng[0] <= current <= rng[1]:
            values = sorted([*values, current])
    else:
        values = list(item["options"])
        st.caption(f"Every value: {', '.join(map(str, values))}.")
    criterion = st.radio("Best value by", list(CRITERIA), key="tune.criterion",
                         format_func=lambda c: {"mean_nme": "lowest NME (every point)",
                                                "missing_first": "fewest failures, then NME"}
                         .get(c, c))
    fs = first_stage(pname)
    st.caption(f"Reruns from the **{state.STAGE_TITLES.get(fs, 'start').lower()}** stage for "
               "each value; the stages before it run once per face.")
    run = st.button("Run the sweep", type="primary", key="tune.run", disabled=not faces,
                    width="stretch")

key = (set_label, str(folder), n, pname, tuple(values), p.to_json(indent=None), criterion)
if run and faces:
    chosen = dict(list(faces.items())[:n])
    bar = st.progress(0.0, text=f"0 of {len(chosen)} faces")

    def on_face(done, total):
        bar.progress(done / total, text=f"{done} of {total} faces")

    try:
        r = facegen.tune({k: str(v[0]) for k, v in chosen.items()},
                         {k: str(v[1]) for k, v in chosen.items()}, pname, values=values,
                         params=p, criterion=criterion, on_face=on_face)
    except FaceGenError as exc:
        st.error(f"The sweep could not run: {exc}")
    else:
        st.session_state["tune.result"] = {"key": key, "result": r, "faces": chosen,
                                           "set": SETS[set_name] or "upload",
                                           "label": set_label}
    bar.empty()

res = st.session_state.get("tune.result")
with view:
    if res is None:
        st.info("Choose the faces and a parameter, then **Run the sweep**. On the synthetic "
                "hard set an eye threshold over 9 values takes a few seconds.")
    else:
        r = res["result"]
        name = r.names[0]
        if res["key"] != key:
            st.caption("These are the results of the last sweep; the settings have changed "
                       "since: press **Run the sweep** again.")
        stage_r, fld_r, idx_r = parse_name(name, state.params())
        now = Axis(name, stage_r, fld_r, idx_r, ()).current(state.params())
        fig = r.figure()
        if now != r.current and isinstance(now, (int, float)) and not isinstance(now, bool):
            import plotly.graph_objects as go

            fig.add_vline(x=now, line_dash="dot", line_color="green")
            fig.add_trace(go.Scatter(x=[None], y=[None], mode="lines", name=f"session {now:g}",
                                     line={"color": "green", "dash": "dot"}), 1, 1)
        st.plotly_chart(fig, key="tune.chart", width="stretch")
        b = r.best_row
        cur_rows = r._current_rows()
        c = r.table.iloc[cur_rows[0]] if cur_rows else None
        m1, m2, m3, m4 = st.columns(4)
        m1.metric(f"best {name}", f"{r.best:g}" if isinstance(r.best, float) else str(r.best))
        def delta(col: str, fmt: str):
            if c is None or not math.isfinite(b[col] - c[col]) or abs(b[col] - c[col]) < 5e-3:
                return None
            return f"{b[col] - c[col]:{fmt}} vs start"

        m2.metric("NME (every point)", f"{b['nme']:.2f} %", delta("nme", "+.2f"),
                  delta_color="inverse")
        m3.metric("missing rate", f"{b['missing_rate']:.1f} %", delta("missing_rate", "+.1f"),
                  delta_color="inverse")
        m4.metric("faces found", f"{int(b['faces_found'])} / {int(b['faces'])}")
        st.caption(f"{len(r.table)} values x {int(b['faces'])} faces ({res['label']}) in "
                   f"{r.elapsed:.1f} s; best by {r.criterion}. Start value {r.current!s}.")
        if now == r.best:
            st.success(f"The session already uses the best value, {name} = {r.best!s}.")
        elif st.button(f"Use {name} = {r.best!s} in this session", key="tune.apply",
                       type="primary"):
            stage_b, fld_b, _ = parse_name(name, state.params())
            value = getattr(getattr(r.best_params, stage_b), fld_b)
            state.set_param(stage_b, fld_b, value)
            state.forget_widgets(f"w.{stage_b}.{fld_b}")
            st.session_state["notice"] = ("success", f"{name} = {r.best!s} is now the "
                                          "session's value; every page uses it.")
            st.rerun()

        with st.expander("The table, one row per value"):
            st.dataframe(r.table, hide_index=True, width="stretch")

        st.subheader("Per face")
        pf = r.per_face
        best_v = r.best
        at_best = pf[pf[name] == best_v].set_index("image")
        cols = {"nme_all": "NME % at best", "miss_all": "missing % at best", "status": "status"}
        tab = at_best[list(cols)].rename(columns=cols)
        if cur_rows:
            at_cur = pf[pf[name] == r.current].set_index("image")
            tab.insert(0, "NME % at start", at_cur["nme_all"])
            tab.insert(1, "missing % at start", at_cur["miss_all"])
        tab = tab.sort_values(["missing % at best", "NME % at best"], ascending=False)
        tab = tab.reset_index().round(2)
        page = STAGE_PAGE.get(stage_r, "input")

        def open_face(face_id: str) -> None:
            img_path, ref_path = res["faces"][face_id]
            try:
                img = facegen.load_image(img_path)
                truth = facegen.read_points(ref_path)
            except FaceGenError as exc:
                st.error(f"{face_id} cannot be opened: {exc}")
                return
            label = f"{res['set']}/{face_id}" if res["set"] in ("easy", "hard") else face_id
            state.set_image(img, label, "gallery" if res["set"] != "upload" else "upload")
            st.session_state["truth_points"] = truth
            st.session_state["notice"] = ("success", f"Now analysing {label} (from the Tuning "
                                          "page).")
            st.switch_page(f"app_pages/{page}.py")

        st.caption(f"Click a face to open it on the {PAGE_TITLE.get(page, page)} page.")
        event = st.dataframe(tab, hide_index=True, width="stretch", key="tune.faces",
                             on_select="rerun", selection_mode="single-row")
        rows = list(getattr(getattr(event, "selection", None), "rows", []) or [])
        ids = list(tab["image"])
        if rows:
            open_face(ids[rows[0]])
        c1, c2 = st.columns([3, 1], vertical_alignment="bottom")
        face_id = c1.selectbox("Or choose a face (the worst first)", ids, key="tune.face")
        if c2.button(f"Open on the {PAGE_TITLE.get(page, page)} page", key="tune.open",
                     width="stretch"):
            open_face(face_id)

ui.timings(None, [], t0)
