"""Feature maps + feature points: time per face at 640x480 and 1920x1080, one core.

    .venv/bin/python benchmarks/bench_features.py            # easy synthetic face 0 + astronaut
    .venv/bin/python benchmarks/bench_features.py --runs 50

Each input is a face letterboxed into the target frame (the face keeps about the share of the
frame it has in its source), analysed once up to the face region; then the five stages of
issue 5 (``maps``, ``eyes``, ``brows``, ``mouth``, ``nose``) are timed together, median of
``--runs`` runs, with ``cv2.setNumThreads(1)``. Beside them: the maps alone, the same maps
computed on the whole frame instead of the face box (what the face-box restriction saves),
and the non-flat 7x7 grey dilation as two 1-D passes against the 49 shifted copies.

Target (issue 5): maps + points < 30 ms at 640x480 on one core.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from facegen.analysis.features import maps as fmaps  # noqa: E402
from facegen.analysis.pipeline import run_stage, start  # noqa: E402

STAGES = ("maps", "eyes", "brows", "mouth", "nose")


def letterbox(img: np.ndarray, size: tuple[int, int], face_share: float) -> np.ndarray:
    """``img`` scaled so that its height is ``face_share`` of the frame's, centred on a grey
    frame of ``size`` = (width, height)."""
    w, h = size
    s = face_share * h / img.shape[0]
    small = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA if s < 1
                       else cv2.INTER_CUBIC)
    out = np.full((h, w, 3), 128, np.uint8)
    sh, sw = small.shape[:2]
    y0, x0 = max(0, (h - sh) // 2), max(0, (w - sw) // 2)
    out[y0:y0 + min(sh, h), x0:x0 + min(sw, w)] = small[:h, :w]
    return out


def median_ms(fn, runs: int) -> float:
    fn()
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1000 * statistics.median(ts)


def dilate_49(img: np.ndarray, se: np.ndarray) -> np.ndarray:
    """Reference: the max over the 49 shifted copies (what the library avoids)."""
    h, w = img.shape
    p = np.pad(img, 3, constant_values=-np.inf)
    out = np.full((h, w), -np.inf, np.float32)
    for i in range(7):
        for j in range(7):
            np.maximum(out, p[i:i + h, j:j + w] + se[i, j], out=out)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    cv2.setNumThreads(1)

    from facegen.data import default_face
    from facegen.tools.synthetic import render_face

    faces = {"synthetic easy 0": (render_face(seed=0).image, 0.9),
             "astronaut": (default_face(), 1.0)}
    print(f"load average {os.getloadavg()[0]:.2f} (2 shared cores); median of {args.runs} runs")
    print(f"{'input':18s} {'frame':>10s} {'face box':>10s} {'maps+points':>12s} "
          f"{'maps':>8s} {'maps on frame':>14s} {'ratio':>6s}")
    for name, (img, share) in faces.items():
        for size in ((640, 480), (1920, 1080)):
            frame = letterbox(img, size, share)
            a = start(frame)
            for s in ("skin", "cleanup", "face"):
                a = run_stage(a, s)

            def points(a=a):
                b = a
                for s in STAGES:
                    b = run_stage(b, s)

            t_all = median_ms(points, args.runs)
            t_maps = median_ms(lambda a=a: run_stage(a, "maps"), args.runs)
            whole = a.copy()
            h, w = frame.shape[:2]
            whole.face = type(a.face)(bbox=(0, 0, w, h), center=a.face.center,
                                      axes=a.face.axes, top=a.face.top, bottom=a.face.bottom,
                                      width=a.face.width, length=a.face.length)
            t_frame = median_ms(lambda whole=whole: fmaps.maps_stage(whole.copy()),
                                max(3, args.runs // 4))
            x0, y0, x1, y1 = a.face.bbox
            print(f"{name:18s} {w:>4d}x{h:<5d} {x1 - x0:>4d}x{y1 - y0:<5d} {t_all:>9.1f} ms "
                  f"{t_maps:>5.1f} ms {t_frame:>11.1f} ms {t_frame / t_maps:>5.1f}x")
    y = fmaps.luma(letterbox(default_face(), (640, 480), 1.0))
    t2 = median_ms(lambda: fmaps.grey_dilate(y), args.runs)
    t49 = median_ms(lambda: dilate_49(y, fmaps.EYEMAP_SE), max(3, args.runs // 4))
    print(f"7x7 non-flat dilation of a 640x480 luma: two 1-D passes {t2:.1f} ms, "
          f"49 shifted copies {t49:.1f} ms ({t49 / t2:.1f}x)")
    print("target: maps + points < 30 ms at 640x480")


if __name__ == "__main__":
    main()
