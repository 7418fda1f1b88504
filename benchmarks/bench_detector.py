"""facegen's robust analysis against a trained landmark detector, side by side in one run.

Run by hand::

    .venv/bin/pip install dlib-bin face-recognition-models     # the anchor (benchmark only)
    .venv/bin/python benchmarks/bench_detector.py                # 640x480, 1000x1000, 12 MP
    .venv/bin/python benchmarks/bench_detector.py --runs 7 --scenes 4

The anchor is dlib's HOG face detector (``get_frontal_face_detector``, no upsampling) plus its
68-point shape predictor (``shape_predictor_68_face_landmarks.dat`` from
face-recognition-models) on the largest face found: what people reach for instead of facegen.
Both get the same scenes (skimage's astronaut and the dev photos in ../shared/dev_faces when
present, each scaled to the height of the size and padded to its width) as decoded RGB arrays
(decoding is excluded), one OpenCV thread, best of ``--runs`` calls per scene, the two taking
turns call by call (so that a shared machine's load falls on both alike); the figure of a size
is the median over its scenes of those bests, in wall time and in the thread's CPU time (the
steadier ratio on a loaded machine: dlib's detector and predictor run in the calling thread).
facegen's call is the whole ``facegen.analyze(img)`` in the default (robust) mode:
find_faces, the working copy, every stage. Each call does the whole work: no result is kept
from one call to the next. Every functools cache of facegen (listed at the start: the organ
meshes that the robust mode's consistency step builds, ``face_meshes``, which a repeated call
on the same photo would otherwise find built, and the decoded astronaut) is emptied before
every facegen call; only the cascade files stay loaded (once per thread, as dlib's models are
loaded once). ``--cold`` also drops the loaded cascades before every call (timing their
loading too, as dlib's row would be if its models were loaded in each call); ``--warm``
keeps the caches (the figures this benchmark gave before it emptied them).

The issue's targets: robust at most 0.5x dlib at 640x480 and 1000x1000, 0.05x at 12 MP.
Without dlib the benchmark prints facegen's times alone and says so.
"""

from __future__ import annotations

import argparse
import functools
import gc
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import facegen

ROOT = Path(__file__).resolve().parent.parent
DEV_FACES = ROOT.parent / "shared" / "dev_faces"
SIZES = {"640x480": (640, 480), "1000x1000": (1000, 1000), "12 MP": (4000, 3000)}
TARGETS = {"640x480": 0.5, "1000x1000": 0.5, "12 MP": 0.05}


def scene(base: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``base`` scaled to fit ``size`` and padded with its edge colours to exactly ``size``."""
    w, h = size
    s = min(h / base.shape[0], w / base.shape[1])
    img = cv2.resize(base, (max(1, round(base.shape[1] * s)), max(1, round(base.shape[0] * s))),
                     interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_CUBIC)
    ph, pw = h - img.shape[0], w - img.shape[1]
    return np.ascontiguousarray(cv2.copyMakeBorder(img, ph // 2, ph - ph // 2, pw // 2,
                                                   pw - pw // 2, cv2.BORDER_REPLICATE))


def facegen_caches() -> list:
    """Every functools cache in the loaded facegen modules (what could remember a call)."""
    out = []
    for name, mod in sorted(sys.modules.items()):
        if not (name == "facegen" or name.startswith("facegen.")) or mod is None:
            continue
        for attr, obj in vars(mod).items():
            if callable(obj) and hasattr(obj, "cache_info") and hasattr(obj, "cache_clear"):
                out.append((f"{name}.{attr}", obj))
    return out


def best_of(fn, runs: int, before=None) -> float:
    """The fastest of ``runs`` calls (after one warm-up call), in milliseconds."""
    return best_side_by_side([fn], runs, [before])[0][0]


def best_side_by_side(fns, runs: int, befores=None) -> list[tuple[float, float]]:
    """Each of ``fns`` called in turn, ``runs`` rounds (after one warm-up round): per
    function the fastest call's wall time and the least thread CPU time, in ms. Taking turns
    call by call exposes every function to the same load of a shared machine (timing one
    after the other lets the load change between them: ratios moved 2x from run to run)."""
    befores = befores or [None] * len(fns)
    for fn in fns:
        fn()
    wall = [[] for _ in fns]
    cpu = [[] for _ in fns]
    for _ in range(runs):
        for i, (fn, before) in enumerate(zip(fns, befores, strict=True)):
            if before is not None:
                before()
            gc.collect()
            t0, c0 = time.perf_counter(), time.thread_time()
            fn()
            cpu[i].append(time.thread_time() - c0)
            wall[i].append(time.perf_counter() - t0)
    return [(1000.0 * min(w), 1000.0 * min(c)) for w, c in zip(wall, cpu, strict=True)]


def load_dlib():
    import importlib.util

    try:
        import dlib
    except ImportError:
        return None
    # the model file, found without importing face_recognition_models (which needs
    # setuptools' pkg_resources only to say where it is)
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or not spec.submodule_search_locations:
        return None
    model = Path(list(spec.submodule_search_locations)[0]) / "models" / \
        "shape_predictor_68_face_landmarks.dat"
    if not model.is_file():
        return None
    detector = dlib.get_frontal_face_detector()
    predictor = dlib.shape_predictor(str(model))

    def landmarks(img: np.ndarray):
        rects = detector(img, 0)
        if len(rects) == 0:
            return None
        r = max(rects, key=lambda r: r.width() * r.height())
        shape = predictor(img, r)
        return [(shape.part(i).x, shape.part(i).y) for i in range(68)]

    return landmarks


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="calls per scene (best of)")
    ap.add_argument("--scenes", type=int, default=3, help="dev photos used (besides the astronaut)")
    ap.add_argument("--cold", action="store_true",
                    help="also drop the loaded cascades before every call")
    ap.add_argument("--warm", action="store_true",
                    help="keep facegen's result caches from call to call (not the issue's rule)")
    ap.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    ap.add_argument("--dev-faces", default=str(DEV_FACES), help="folder of the dev photos")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    bases = {"astronaut": facegen.default_face()}
    if Path(args.dev_faces).is_dir():
        for p in sorted(Path(args.dev_faces).glob("*.jpg"))[:args.scenes]:
            bases[p.stem] = facegen.load_image(p)
    facegen.analyze(bases["astronaut"], partial=True)     # import and load everything once
    caches = facegen_caches()
    print("facegen's caches (emptied before every call" + (", but not with --warm" if args.warm
          else "") + "):", ", ".join(f"{n} ({c.cache_info().currsize})" for n, c in caches)
          or "none")

    def clear() -> None:
        for _, c in caches:
            c.cache_clear()
        if args.cold:
            from facegen.analysis import candidates
            candidates._THREAD_CASCADES.by_name = {}      # loaded again on first use

    before = None if args.warm and not args.cold else clear
    dlib_fn = load_dlib()
    if dlib_fn is None:
        print("dlib / face-recognition-models are not installed: facegen's times alone "
              "(pip install dlib-bin face-recognition-models for the anchor)")
    params = facegen.Params.robust()          # = facegen.Params(), the default
    rows = []
    for size in args.sizes:
        fg, dl, fg_cpu, dl_cpu, found = [], [], [], [], []
        for name, base in bases.items():
            img = scene(base, SIZES[size])
            img.flags.writeable = False
            fns = [functools.partial(facegen.analyze, img, params, partial=True)]
            if dlib_fn is not None:
                fns.append(functools.partial(dlib_fn, img))
            times = best_side_by_side(fns, args.runs, [before, None][:len(fns)])
            fg.append(times[0][0])
            fg_cpu.append(times[0][1])
            a = facegen.analyze(img, params, partial=True)
            ok = len(a.points) > 0 and not a.errors
            d_ok = None
            if dlib_fn is not None:
                dl.append(times[1][0])
                dl_cpu.append(times[1][1])
                d_ok = dlib_fn(img) is not None
            found.append((name, ok, d_ok))
        med = statistics.median
        rows.append((size, med(fg), med(dl) if dl else None, med(fg_cpu),
                     med(dl_cpu) if dl_cpu else None, found))
    print(f"\nbest of {args.runs} calls per scene (facegen and dlib taking turns), median "
          f"over {len(bases)} scenes ({', '.join(bases)}), one OpenCV thread, ms of wall "
          "time (and of the thread's CPU time)"
          + (", result caches kept (--warm)" if args.warm else
             ", result caches emptied before every call")
          + (", cascades loaded in every call (--cold)" if args.cold else ""))
    print(f"{'size':>10} {'facegen robust':>15} {'dlib HOG+68':>12} {'ratio':>7} "
          f"{'cpu ratio':>9} {'target':>7}  result")
    worst = True
    for size, t_fg, t_dl, c_fg, c_dl, _found in rows:
        if t_dl is None:
            print(f"{size:>10} {t_fg:15.1f} {'-':>12} {'-':>7} {'-':>9} "
                  f"{TARGETS[size]:7.2f}")
            continue
        ratio = t_fg / t_dl
        ok = ratio <= TARGETS[size]
        worst &= ok
        print(f"{size:>10} {t_fg:8.1f} ({c_fg:5.1f}) {t_dl:5.1f} ({c_dl:6.1f}) {ratio:7.3f} "
              f"{c_fg / c_dl:9.3f} {TARGETS[size]:7.2f}  {'met' if ok else 'NOT met'}")
    print("\nfaces found (facegen every point / dlib a face):")
    for size, *_, found in rows:
        print(f"  {size:>10}: " + ", ".join(
            f"{n} {'y' if ok else 'n'}/{'-' if d is None else ('y' if d else 'n')}"
            for n, ok, d in found))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
