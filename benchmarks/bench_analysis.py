"""Time the analysis stages of issue 4 (skin, cleanup, face) and their steps, one thread.

Run by hand::

    .venv/bin/python benchmarks/bench_analysis.py            # 640x480 and 1920x1080
    .venv/bin/python benchmarks/bench_analysis.py --runs 31 --image face.jpg

Prints the median of several runs per stage (and per step inside each stage) at each size,
side by side with the ratio between the sizes, and the total of the three stages against the
target of 15 ms at 640x480. The input is a real photo (skimage's astronaut, or --image)
resized to each size, so that the masks have a realistic amount of skin and components.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import facegen
from facegen.analysis import cleanup, face_region, skin

SIZES = ((640, 480), (1920, 1080))
TARGET_MS = 15.0  # all three stages together at 640x480


def median_ms(fn: Callable[[], object], runs: int) -> float:
    fn()  # warm-up (imports, first allocations)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(times)


def steps(img: np.ndarray) -> dict[str, Callable[[], object]]:
    """The stages through run_stage (what analyze() pays), then their steps alone."""
    a0 = facegen.start(img)
    a1 = facegen.run_stage(a0, "skin")
    a2 = facegen.run_stage(a1, "cleanup")
    region = facegen.run_stage(a2, "face").face
    p = facegen.Params()
    r, g, _ = skin.normalized_rgb(img)
    _, cb, cr = skin.ycbcr(img)
    s = a1.maps["skin"]
    opened = a2.maps["opened"]
    closed = a2.maps["closed"]
    labels = a2.maps["labels"]
    comps = a2.info["components"]
    k = a2.info["kernel_size"]
    comp = cleanup.component_mask(labels, comps[0], fill=True)
    center, axes = face_region.face_ellipse(comp)
    return {
        "stage skin": lambda: facegen.run_stage(a0, "skin"),
        "stage cleanup": lambda: facegen.run_stage(a1, "cleanup"),
        "stage face": lambda: facegen.run_stage(a2, "face"),
        "  skin_masks (all of Eq. 1-6)": lambda: skin.skin_masks(img, p.skin),
        "  Eq. 1 normalized_rgb": lambda: skin.normalized_rgb(img),
        "  Eq. 2 skin_locus_mask": lambda: skin.skin_locus_mask(r, g),
        "  Eq. 3 white_filter_mask": lambda: skin.white_filter_mask(r, g),
        "  Eq. 4 rgb_rule_mask": lambda: skin.rgb_rule_mask(img),
        "  Eq. 5 ycbcr": lambda: skin.ycbcr(img),
        "  Eq. 6 cbcr_mask": lambda: skin.cbcr_mask(cb, cr),
        "  opening 3x3 (the paper)": lambda: cleanup.opening(s),
        "  closing 3x3 (the paper)": lambda: cleanup.closing(opened),
        f"  opening {k}x{k} (scaled, the stage)": lambda: cleanup.opening(s, kernel_size=k),
        "  label_components (8)": lambda: cleanup.label_components(closed),
        "  fill_holes (whole image)": lambda: cleanup.fill_holes(closed),
        "  component_mask + fill": lambda: cleanup.component_mask(labels, comps[0], fill=True),
        "  face_ellipse": lambda: face_region.face_ellipse(comp),
        "  ellipse_mask": lambda: face_region.ellipse_mask(s.shape, center, axes),
        "  skin_ratio": lambda: face_region.skin_ratio(s, center, axes),
        "  FaceRegion.mask (float64)": lambda: region.mask(s.shape),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=21, help="runs per measurement (median)")
    ap.add_argument("--image", help="a face photo (default: skimage's astronaut)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    base = facegen.load_image(args.image) if args.image else facegen.default_face()
    results: dict[str, list[float]] = {}
    for w, h in SIZES:
        img = cv2.resize(base, (w, h), interpolation=cv2.INTER_AREA)
        for name, fn in steps(img).items():
            # the scaled kernel differs between sizes: one row for both
            key = name if "scaled" not in name else "  opening kxk (scaled, the stage)"
            results.setdefault(key, []).append(median_ms(fn, args.runs))
    head = "".join(f"{f'{w}x{h}':>12}" for w, h in SIZES)
    print(f"median of {args.runs} runs, one thread (cv2.setNumThreads(1)), ms")
    print(f"{'':34}{head}{'ratio':>9}")
    for name, ms in results.items():
        print(f"{name:34}" + "".join(f"{v:12.2f}" for v in ms) + f"{ms[1] / ms[0]:9.1f}")
    total = [sum(results[f"stage {s}"][i] for s in ("skin", "cleanup", "face"))
             for i in range(len(SIZES))]
    print(f"{'skin + cleanup + face':34}" + "".join(f"{v:12.2f}" for v in total)
          + f"{total[1] / total[0]:9.1f}")
    verdict = "under" if total[0] < TARGET_MS else "OVER"
    print(f"target at 640x480: {TARGET_MS:.0f} ms -> {total[0]:.2f} ms ({verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
