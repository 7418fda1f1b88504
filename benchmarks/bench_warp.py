"""Warp speed: facegen.generate beside scikit-image, the common OpenCV recipe, and the floor.

Run by hand: ``.venv/bin/python benchmarks/bench_warp.py [--repeat N] [--skimage-repeat N]
[--modes-only]``.

On one thread (cv2.setNumThreads(1)), for the same image, triangles and displacements (the
"happy" preset on a face resized to 640x800 and 1280x1600), it prints the time of

- ``facegen.generate`` (everything: points, correction points, mesh, checks, warp), and of
  ``facegen.deformation.warp.warp_mesh`` alone (kernel a = -1, the paper's Eq. 13, and a = -0.75);
- (a) ``skimage.transform.PiecewiseAffineTransform`` + ``skimage.transform.warp(order=3)``
  with the same source and target points (scikit-image triangulates them itself);
- (b) the common OpenCV recipe: per moved triangle, ``cv2.warpAffine`` of its bounding box
  with INTER_CUBIC, then a mask;
- the floor: one ``cv2.remap`` INTER_CUBIC over the bounding box of the moved triangles with a
  ready map,

and the ratios; then ``warp_mesh`` a = -1 with the numpy/scipy exact sampler (the fallback
without numba) beside the numba one, and the first call's time (numba's import and compile)
in a fresh process, without and with numba's disk cache; last, each mode's faded field
(the default, ``WarpParams.fade > 0``) beside the paper's mesh in both modes in the same run
("happy", "sad" and "angry": thread CPU time, the ratios to the same mode's paper mesh and
to the paper's triangles, the band measure, the crease, and the smooth mode's pixel map
against the exact field; :func:`smooth_rows`). The face is
``../shared/dev_faces/df_img13.jpg`` with its 68 points when present, else the synthetic face
``facegen.synthetic.render_face(0)``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

import facegen
from facegen.deformation.warp import warp_mesh
from facegen.points import FeaturePoints

REPO = Path(__file__).resolve().parent.parent
DEV = REPO.parent / "shared" / "dev_faces" / "df_img13"


def face() -> tuple[np.ndarray, FeaturePoints, str]:
    jpg, ref = DEV.with_suffix(".jpg"), DEV.with_name(DEV.name + ".ibug68.json")
    if jpg.exists() and ref.exists():
        img = facegen.load_image(jpg)
        return img, np.asarray(json.loads(ref.read_text())["points68"], float), jpg.name
    from facegen.tools.synthetic import render_face

    f = render_face(0)
    return f.image, f.points, "synthetic seed 0"


def scaled(img, pts, w, h):
    sy, sx = h / img.shape[0], w / img.shape[1]
    out = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    if isinstance(pts, FeaturePoints):
        return out, FeaturePoints({n: (x * sx, y * sy) for n, (x, y) in pts.items()})
    return out, pts * [sx, sy]


def best(fn, repeat):
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def opencv_recipe(img, src, dst, tris):
    out = img.copy()
    h, w = img.shape[:2]
    for t in tris:
        s, d = src[t].astype(np.float32), dst[t].astype(np.float32)
        x, y, bw, bh = cv2.boundingRect(d)
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + bw, w), min(y + bh, h)
        if x1 <= x0 or y1 <= y0:
            continue
        m = cv2.getAffineTransform(s, (d - [x0, y0]).astype(np.float32))
        patch = cv2.warpAffine(img, m, (x1 - x0, y1 - y0), flags=cv2.INTER_CUBIC,
                               borderMode=cv2.BORDER_REFLECT_101)
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(mask, np.rint(d - [x0, y0]).astype(np.int32), 1)
        roi = out[y0:y1, x0:x1]
        np.copyto(roi, patch, where=mask[..., None].astype(bool))
    return out


_FIRST_CALL = """
import time
import numpy as np
from facegen.deformation.warp import sample
t = time.perf_counter()
import numba
t1 = time.perf_counter()
sample(np.zeros((8, 8, 3), np.uint8), np.array([2.5]), np.array([3.5]), backend="numba")
print(t1 - t, time.perf_counter() - t)
"""


def first_call_times() -> tuple[float, float, float] | None:
    """Seconds of a fresh process's first exact sample (import numba, compile or load):
    with an empty numba cache directory, then with the cache that run left; and of the
    import of numba alone."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return None
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        times = [[float(v) for v in subprocess.run(
            [sys.executable, "-c", _FIRST_CALL], env=env, check=True, capture_output=True,
            text=True).stdout.split()] for _ in range(2)]
    return times[0][1], times[1][1], min(times[0][0], times[1][0])


def best_cpu(fns, repeat):
    """The least thread CPU time (time.thread_time) of each of ``fns`` over ``repeat``
    rounds, the functions taking turns within each round: on a shared machine the CPU time
    does not count the time the process waits for a core, and the turns share whatever the
    machine does."""
    for fn in fns:
        fn()
    out = [float("inf")] * len(fns)
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t = time.thread_time()
            fn()
            out[k] = min(out[k], time.thread_time() - t)
    return out


def map_error(field, shape) -> float:
    """Largest distance between the smooth mode's pixel map (the field on a grid, Keys'
    cubic, exact where that would miss) and the field summed exactly at every pixel."""
    from facegen.deformation.mesh.field import pixel_map

    h, w = shape[:2]
    maps = []
    for kw in ({}, {"exact": True}):
        m = np.stack([np.arange(h * w) % w, np.arange(h * w) // w], axis=1).astype(float)
        flat, sx, sy = pixel_map(field, shape, **kw)
        m[flat, 0], m[flat, 1] = sx, sy
        maps.append(m)
    return float(np.abs(maps[0] - maps[1]).max())


def smooth_rows(img0, pts0, repeat) -> None:
    """Each warp mode beside the paper's (``WarpParams.fade = 0``: the paper's triangles, and
    the C1 Clough-Tocher map over them) in the same run: generate's thread CPU time (the
    four configurations taking turns, best of ``repeat``), the faded field's ratio to the
    paper mesh in the same mode and to the paper's triangles (``Params.paper()``'s warp:
    the target, within 1.2x), the moved pixels, the band measure
    (:func:`facegen.deformation.measures.outline_seam`, target <= 4), the crease (the
    largest Jacobian jump across an interior edge of the mesh the warp used) and, for the
    smooth mode, how far its pixel map is from the exact field (target < 0.05 px)."""
    from facegen.deformation.measures import outline_seam
    from facegen.deformation.mesh.smooth import crease

    print(f"{'mode':>20} {'':>5} {'paper':>7} {'faded':>7} {'/same':>6} {'/tri':>5} | "
          f"{'moved:faded':>11} {'paper':>7} | seam: {'paper':>5} {'faded':>5} | crease: "
          f"{'paper':>7} {'faded':>7} | map err")
    params = {(m, f): facegen.Params().replace(warp={"mode": m, **({} if f else {"fade": 0.0})})
              for m in ("triangles", "smooth") for f in (False, True)}
    facegen.generate(img0, pts0, expression="happy")   # compile / load
    for w, h in ((640, 800), (1280, 1600)):
        img, pts = scaled(img0, pts0, w, h)
        for e in ("happy", "sad", "angry"):
            keys = list(params)
            times = dict(zip(keys, best_cpu(
                [lambda p=params[k], img=img, pts=pts, e=e: facegen.generate(
                    img, pts, expression=e, params=p) for k in keys], repeat), strict=True))
            for mode in ("triangles", "smooth"):
                rp = facegen.generate(img, pts, expression=e, params=params[(mode, False)])
                rf = facegen.generate(img, pts, expression=e, params=params[(mode, True)])
                t_p, t_f = times[(mode, False)], times[(mode, True)]
                t_tri = times[("triangles", False)]
                s_p, s_f = outline_seam(img, rp.image), outline_seam(img, rf.image)
                n_f = int((rf.image != img).any(axis=2).sum())
                n_p = int((rp.image != img).any(axis=2).sum())
                c_p = crease(rp.transforms["face"], smooth=mode == "smooth")
                c_f = crease(rf.transforms["face"])
                err = (f"{map_error(rf.faded, img.shape):.3f} px" if mode == "smooth"
                       and rf.faded is not None else "")
                print(f"{mode:>10} {w}x{h:<5} {e:>5} {t_p * 1e3:>6.1f}m {t_f * 1e3:>6.1f}m "
                      f"{t_f / t_p:>6.2f} {t_f / t_tri:>5.2f} | {n_f:>11} {n_p:>7} | "
                      f"{s_p:>11.1f} {s_f:>5.1f} | {c_p:>15.3g} {c_f:>7.3g} | {err}")
    print("times: thread CPU ms; /same: the faded field's time over the paper mesh's in the "
          "same mode; /tri: over the paper's triangles (Params.paper()'s warp); moved: pixels "
          "changed; seam in grey "
          "levels; crease in pixels per pixel (for the faded smooth mode: of the field "
          "sampled on its drawing mesh, an upper bound); map err: the smooth mode's pixel "
          "map against the exact field")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--skimage-repeat", type=int, default=1)
    ap.add_argument("--modes-only", action="store_true",
                    help="only the faded field beside the paper's mesh per mode")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.modes_only:
        img0, pts0, name = face()
        print(f"face: {name}; one thread; best of {args.repeat}")
        smooth_rows(img0, pts0, args.repeat)
        return
    from skimage.transform import PiecewiseAffineTransform, warp

    img0, pts0, name = face()
    first = first_call_times()
    # compile (or load) the exact sampler before timing anything
    facegen.generate(img0, pts0, expression="happy")
    print(f"face: {name}; one thread; best of {args.repeat} (skimage: {args.skimage_repeat})")
    print(f"{'size':>10} {'moved px':>9} {'generate':>9} {'warp a=-1':>9} {'a=-.75':>8} "
          f"{'skimage':>9} {'cv recipe':>9} {'floor':>7} | {'sk/gen':>7} {'cv/gen':>7} "
          f"{'gen/floor':>9} {'warp/floor':>10}")
    extra: list[str] = []
    for w, h in ((640, 800), (1280, 1600)):
        img, pts = scaled(img0, pts0, w, h)
        r = facegen.generate(img, pts, expression="happy")
        tr = r.transforms["face"]
        moved = tr.triangles[tr.moved]
        t_gen = best(lambda img=img, pts=pts: facegen.generate(img, pts, expression="happy"),
                     args.repeat)
        p75 = facegen.Params().replace(warp={"cubic_a": -0.75})
        t_gen75 = best(lambda img=img, pts=pts, p=p75: facegen.generate(
            img, pts, expression="happy", params=p), args.repeat)
        t_w1 = best(lambda img=img, tr=tr: warp_mesh(img, tr, a=-1.0), args.repeat)
        t_w75 = best(lambda img=img, tr=tr: warp_mesh(img, tr, a=-0.75), args.repeat)
        tf = PiecewiseAffineTransform.from_estimate(tr.dst, tr.src)  # output -> input
        t_sk = best(lambda img=img, tf=tf: warp(img, tf, order=3, preserve_range=True),
                    args.skimage_repeat)
        t_cv = best(lambda img=img, tr=tr, moved=moved: opencv_recipe(img, tr.src, tr.dst,
                                                                       moved), args.repeat)
        # the floor: one remap over the bounding box of the moved triangles, map ready
        d = tr.dst[moved].reshape(-1, 2)
        x0, y0 = np.floor(d.min(0)).astype(int)
        x1, y1 = np.ceil(d.max(0)).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
        yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float32)
        mx, my = xx + 0.37, yy - 0.21
        t_floor = best(lambda img=img, mx=mx, my=my: cv2.remap(img, mx, my, cv2.INTER_CUBIC,
                                                               borderMode=cv2.BORDER_REPLICATE),
                       args.repeat)
        t_np = best(lambda img=img, tr=tr: warp_mesh(img, tr, a=-1.0, backend="numpy"),
                    args.repeat)
        n_px = int((r.image != img).any(axis=2).sum())
        ms = 1e3
        extra.append(f"{w}x{h}: generate with a = -0.75 (OpenCV's kernel, cv2.remap) "
                     f"{t_gen75 * ms:.2f} ms = {t_gen75 / t_floor:.2f} x the floor, "
                     f"{t_sk / t_gen75:.0f} x faster than skimage, "
                     f"{t_cv / t_gen75:.2f} x the OpenCV recipe; a = -1 stages: "
                     + ", ".join(f"{k} {v * ms:.2f}" for k, v in r.timings.items()) + " ms; "
                     f"warp a = -1 with the numpy/scipy sampler {t_np * ms:.2f} ms = "
                     f"{t_np / t_w1:.2f} x the default")
        print(f"{w}x{h:<5} {n_px:>9} {t_gen * ms:>8.2f}m {t_w1 * ms:>8.2f}m {t_w75 * ms:>7.2f}m "
              f"{t_sk * ms:>8.0f}m {t_cv * ms:>8.2f}m {t_floor * ms:>6.2f}m | "
              f"{t_sk / t_gen:>7.0f} {t_cv / t_gen:>7.2f} {t_gen / t_floor:>9.2f} "
              f"{t_w1 / t_floor:>10.2f}")
    for line in extra:
        print(line)
    smooth_rows(img0, pts0, args.repeat)
    if first is None:
        print("numba is not installed: the exact sampler is the numpy/scipy one")
    else:
        print(f"first exact sample in a fresh process (import numba + compile): "
              f"{first[0]:.2f} s with an empty disk cache, {first[1]:.2f} s with the cache "
              f"(of which import numba {first[2]:.2f} s)")
    print("m = milliseconds; sk/gen and cv/gen: how many times faster generate is; "
          "gen/floor and warp/floor: how many times the floor")


if __name__ == "__main__":
    main()
