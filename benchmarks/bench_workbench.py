"""Workbench latency at any photo size: every threshold slider and the expression slider on a
12 MP photo beside the same moves on a 640x480 photo, in one run, with the ratios.

The two photos have the same content (scikit-image's astronaut, scaled: 480x480 padded to
640x480, and 3000x3000 padded to 4000x3000 by reflection), so each slider move asks the same
of both (the Expression page deforms both with the points found on the small one, scaled);
the target is a ratio of at most 2 (issue 14: "instant at any size"). The analysis
runs on a working copy scaled to the face (``Params.work``), the deformation on the full
photo, and the pages draw what they show at screen size.

Measured under Streamlit's AppTest (the full page script, as the server runs it). For each
slider: one warm-up move (its first value: the stages after it rerun; on the Expression page
the warp's one-time set-up), then ``--moves`` moves to new values (each a cache miss for the
stages the slider feeds, hits for the stages before), reported as the median of

* "server": the page's own ``server_ms`` (``workbench/state.py``): from the top of the page
  script to its timings table, i.e. everything a slider move makes the page compute and send
  except that last collapsed table;
* "round trip": AppTest's ``run()`` around it (adds Streamlit's own work, recompiling the page,
  and AppTest's polling).

``--browser`` also times the real thing in chromium (``workbench/browser.py``): from the key
press on a slider to the new picture loaded in the page, for the same sliders, both photos.

Run: ``.venv/bin/python benchmarks/bench_workbench.py [--moves 5] [--browser]``.
The machine may be shared: compare the ratios of one run, not numbers across runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "workbench"))

import facegen  # noqa: E402
from facegen.points import FeaturePoints  # noqa: E402

#: (page, widget key, label on the page, values to move to; the first is the warm-up)
SLIDERS = [
    ("skin", "w.skin.white_radius", "White radius",
     [0.025, 0.0225, 0.03, 0.0175, 0.0275, 0.015, 0.0325, 0.02]),
    ("cleanup", "w.cleanup.min_area_fraction", "Smallest component",
     [0.001, 0.0015, 0.002, 0.0025, 0.003, 0.0035, 0.004, 0.0045]),
    ("face", "w.face.min_skin_ratio", "Least skin ratio",
     [0.3, 0.32, 0.28, 0.34, 0.26, 0.36, 0.24, 0.38]),
    ("eyes", "w.eyes.canny_low", "Canny low threshold",
     [30.0, 35.0, 40.0, 45.0, 25.0, 50.0, 20.0, 55.0]),
    ("mouth", "w.mouth.eta_factor", "eta factor",
     [0.9, 0.92, 0.94, 0.96, 0.98, 1.02, 1.04, 1.06]),
    ("expression", "w.intensity", "Intensity",
     [0.15, 0.25, 0.5, 0.75, 1.0, 0.35, 0.65, 0.9]),
]
SIZES = {"640x480": (480, 640), "4000x3000 (12 MP)": (3000, 4000)}


def photo(height: int, width: int) -> np.ndarray:
    """The astronaut scaled to ``height`` and padded (reflected) to ``width``."""
    img = facegen.default_face()
    sq = cv2.resize(img, (height, height), interpolation=cv2.INTER_AREA if height < 512
                    else cv2.INTER_CUBIC)
    pad = width - height
    return cv2.copyMakeBorder(sq, 0, 0, pad // 2, pad - pad // 2, cv2.BORDER_REFLECT_101)


def same_points(width: int) -> FeaturePoints:
    """The points found on the 640x480 photo, scaled to the photo ``width`` wide: the
    Expression page deforms both photos with the same points (the detections on the two
    differ by a pixel here and there; this measures the sizes, not the detections)."""
    h, w = SIZES["640x480"]
    pts = facegen.analyze(photo(h, w), partial=True).points
    f = width / w
    return pts.mapped(lambda q: ((q[0] + 0.5) * f - 0.5, (q[1] + 0.5) * f - 0.5),
                      image={"width": width, "height": round(h * f)})


def apptest_moves(path: Path, moves: int, pts: FeaturePoints) -> dict[str, dict[str, float]]:
    """{page: {"server": median s, "trip": median s, "warm": s}} for one photo."""
    from streamlit.testing.v1 import AppTest

    os.environ["FACEGEN_IMAGE"] = str(path)
    at = AppTest.from_file(str(REPO / "workbench" / "app.py"), default_timeout=600)
    at.run()
    out = {}
    for page, key, _label, values in SLIDERS:
        if page == "expression":
            at.session_state["points_override"] = pts
            at.session_state["points_origin"] = "the 640x480 photo's points, scaled"
        at.switch_page(f"app_pages/{page}.py")
        at.run()
        assert not at.exception, (page, [e.value for e in at.exception])
        server, trip = [], []
        for i, v in enumerate(values[:moves + 1]):
            t = time.perf_counter()
            at.slider(key=key).set_value(v).run()
            dt = time.perf_counter() - t
            assert not at.exception, (page, [e.value for e in at.exception])
            if i == 0:
                warm = dt
                continue
            trip.append(dt)
            server.append(at.session_state["server_ms"] / 1000)
        out[page] = {"server": statistics.median(server), "trip": statistics.median(trip),
                     "warm": warm}
    os.environ.pop("FACEGEN_IMAGE", None)
    return out


def browser_moves(path: Path, moves: int, pts: FeaturePoints) -> dict[str, tuple]:
    """{page: (median s from the key press on the slider to the first new picture loaded,
    median s to the whole page shown again)}, in chromium; each move one key press (a step
    of the slider), alternately right and left. The Expression page deforms with ``pts``."""
    import browser as wb

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        pfile = Path(tmp) / "points.json"
        pfile.write_text(pts.to_json())
        with wb.serve(env={"FACEGEN_IMAGE": str(path)}, timeout=120) as url, \
                wb.browser(1440, 1400) as page:
            wb.open_page(page, url, "input")
            for name, _key, label, _values in SLIDERS:
                if name == "expression":   # the same points as the AppTest part
                    wb.goto(page, "input")
                    page.locator('[data-testid="stFileUploader"]').filter(
                        has_text="parameters JSON").locator('input[type="file"]') \
                        .set_input_files(str(pfile))
                    wb.wait_idle(page)
                wb.goto(page, name)
                firsts, whole = [], []
                for i in range(moves + 1):
                    f, w = wb.time_slider_key(page, label,
                                              "ArrowRight" if i % 2 == 0 else "ArrowLeft")
                    if i:
                        whole.append(w)
                        if f is not None:
                            firsts.append(f)
                out[name] = (statistics.median(firsts) if firsts else None,
                             statistics.median(whole))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=5, help="timed moves per slider (default 5)")
    ap.add_argument("--browser", action="store_true",
                    help="also time the moves in chromium (workbench/browser.py)")
    ap.add_argument("--pages", default="",
                    help="only these pages, comma-separated (default: "
                         f"{','.join(s[0] for s in SLIDERS)})")
    args = ap.parse_args(argv)
    if args.pages:
        keep = set(args.pages.split(","))
        SLIDERS[:] = [s for s in SLIDERS if s[0] in keep]
    from streamlit import config

    config.set_option("browser.gatherUsageStats", False)  # as .streamlit/config.toml serves
    results, browser = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (h, w) in SIZES.items():
            path = Path(tmp) / f"astronaut_{w}x{h}.png"
            facegen.save_image(path, photo(h, w), compress_level=1)
            results[name] = apptest_moves(path, args.moves, same_points(w))
            if args.browser:
                browser[name] = browser_moves(path, args.moves, same_points(w))
    small, big = list(SIZES)
    print(f"Workbench slider moves, median of {args.moves} per slider, the same content at "
          f"{small} and {big} (ratio = {big.split()[0]} / {small}; target <= 2)")
    head = (f"{'page: slider':<34}{'server ms':>11}{'':>8}{'ratio':>7}"
            f"{'round trip ms':>16}{'':>8}{'ratio':>7}")
    print(head)
    print(f"{'':<34}{'small':>11}{'12 MP':>8}{'':>7}{'small':>16}{'12 MP':>8}")
    worst = 0.0
    for page, _key, label, _v in SLIDERS:
        a, b = results[small][page], results[big][page]
        rs, rt = b["server"] / a["server"], b["trip"] / a["trip"]
        worst = max(worst, rs)
        print(f"{page + ': ' + label:<34}{1000 * a['server']:11.1f}{1000 * b['server']:8.1f}"
              f"{rs:7.2f}{1000 * a['trip']:16.1f}{1000 * b['trip']:8.1f}{rt:7.2f}")
    print(f"worst server ratio {worst:.2f} (target <= 2)")
    print("first move of each slider (warm-up: stage reruns, the warp's set-up), round trip ms: "
          + ", ".join(f"{p} {1000 * results[small][p]['warm']:.0f} / "
                      f"{1000 * results[big][p]['warm']:.0f}" for p, *_ in SLIDERS))
    if browser:
        print("\nReal browser (headless chromium, software rendering): key press on the slider "
              "-> the first new picture loaded, and -> the whole page shown again, ms")
        print(f"{'page: slider':<34}{'picture':>9}{'12 MP':>8}{'ratio':>7}"
              f"{'page':>9}{'12 MP':>8}{'ratio':>7}")
        for page, _key, label, _v in SLIDERS:
            (fa, wa), (fb, wb_) = browser[small][page], browser[big][page]
            pic = (f"{1000 * fa:9.0f}{1000 * fb:8.0f}{fb / fa:7.2f}" if fa and fb
                   else f"{'-':>9}{'-':>8}{'':>7}")
            print(f"{page + ': ' + label:<34}{pic}{1000 * wa:9.0f}{1000 * wb_:8.0f}"
                  f"{wb_ / wa:7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
