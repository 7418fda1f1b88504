"""The working resolution: the whole analysis of a 12 MP photo against the same photo at 640x480.

Run by hand::

    .venv/bin/python benchmarks/bench_resolution.py             # 640x480, 12 MP, 40 MP
    .venv/bin/python benchmarks/bench_resolution.py --runs 5 --image face.jpg

The same scene (skimage's astronaut, or --image, padded to 4:3) at each size; decoding is
excluded (the image is in memory), ``facegen.analyze`` is timed whole (find_faces, the
working copy, every stage) in each mode, median of several runs, one OpenCV thread, in one
run side by side. The anchor is the same analysis with the working resolution off
(``work.enabled = False``: every stage at full resolution, as before issue 12). The target:
a 12 MP photo costs at most 2x a 640x480 one.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import facegen

SIZES = {"640x480": (640, 480), "12 MP": (4000, 3000), "40 MP": (7300, 5475)}


def scene(base: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``base`` scaled to the height of ``size`` and padded (edge colours) to its width."""
    w, h = size
    s = h / base.shape[0]
    img = cv2.resize(base, (max(1, round(base.shape[1] * s)), h),
                     interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC)
    pad = max(0, w - img.shape[1])
    return cv2.copyMakeBorder(img, 0, 0, pad // 2, pad - pad // 2, cv2.BORDER_REPLICATE)[:, :w]


def median_s(fn, runs: int) -> float:
    fn()
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="runs per measurement (median)")
    ap.add_argument("--image", help="a face photo (default: skimage's astronaut)")
    ap.add_argument("--no-40mp", action="store_true", help="skip the 40 MP photo")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    base = facegen.load_image(args.image) if args.image else facegen.default_face()
    sizes = {k: v for k, v in SIZES.items() if not (args.no_40mp and k == "40 MP")}
    images = {k: scene(base, v) for k, v in sizes.items()}
    rows = []
    for mode in ("paper", "classic", "robust"):
        p = facegen.params_for_mode(mode)
        t = {k: median_s(lambda img=img, p=p: facegen.analyze(img, p, partial=True), args.runs)
             for k, img in images.items()}
        rows.append((f"{mode}", t))
    off = facegen.Params.robust().replace(work={"enabled": False})
    t_off = {k: median_s(lambda img=img: facegen.analyze(img, off, partial=True), 1)
             for k, img in images.items() if k != "40 MP"}
    rows.append(("robust, working resolution off (anchor)", t_off))
    print(f"facegen.analyze, whole, median of {args.runs} runs, one OpenCV thread, seconds")
    names = list(sizes)
    print(f"{'':42}" + "".join(f"{n:>10}" for n in names)
          + "".join(f"{'x ' + n:>12}" for n in names[1:]))
    for label, t in rows:
        cells = "".join(f"{t[n]:10.3f}" if n in t else f"{'-':>10}" for n in names)
        ratios = "".join(f"{t[n] / t[names[0]]:12.2f}" if n in t else f"{'-':>12}"
                         for n in names[1:])
        print(f"{label:42}{cells}{ratios}")
    worst = max(t["12 MP"] / t["640x480"] for label, t in rows[:3])
    print(f"target: 12 MP at most 2x 640x480 -> worst mode {worst:.2f}x "
          f"({'met' if worst <= 2 else 'NOT met'})")
    a = facegen.analyze(images["12 MP"], facegen.Params.robust(), partial=True)
    print(f"12 MP robust: working copy {a.work_image.shape[1]}x{a.work_image.shape[0]} at "
          f"scale {a.scale:.3f}, origin {a.origin}, {len(a.points)} points")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
