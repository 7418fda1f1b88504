"""Peak resident memory of analyze and generate on large photos, each in a fresh process.

Run by hand::

    .venv/bin/python benchmarks/bench_memory.py                 # 4000x3000 and 40 MP
    .venv/bin/python benchmarks/bench_memory.py --sizes 4000x3000 --mode robust
    .venv/bin/python benchmarks/bench_memory.py --mode full     # no working resolution

Each case runs in its own fresh Python process (``import facegen``, ``load_image`` of a PNG on
disk, then the call) and reports its peak resident set size (``getrusage(RUSAGE_SELF)
.ru_maxrss``: the high-water mark of the whole process, so it includes the interpreter,
numpy/OpenCV/numba and the decoded photo). The anchor is a process that only runs
``import facegen``; the table prints each case's peak beside it and the difference. The
photos are a synthetic face (facegen.synthetic, known to be found) rendered at 1000 px and
enlarged with cv2.INTER_CUBIC to each size, written once to a temporary directory;
``generate`` ("happy", intensity 1) uses the face's exact points, enlarged with it (so it
measures the warp, whatever the detection found); an analysis that ends in a FaceGenError
still counts (the result column names it). The 4000x3000 cases must
stay below 1.5 GB (issue 16); the script exits 1 when one does not.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import cv2

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

LIMIT_MB = 1500.0            # issue 16: the 4000x3000 cases below 1.5 GB
LIMITED = (4000, 3000)
SIZES = ((4000, 3000), (7300, 5470))   # 12 MP, 39.9 MP (load_image's limit is 40 MP)

CHILD = textwrap.dedent("""
    import json, resource, sys, time
    import facegen
    case, path, points, mode = sys.argv[1:5]
    t0 = time.perf_counter()
    out = {}
    if case != "import":
        img = facegen.load_image(path)
        if mode == "full":   # the classic mode without the working resolution
            params = facegen.Params.classic().replace(work={"enabled": False})
        else:
            params = facegen.params_for_mode(mode)
        if case == "analyze":
            try:
                a = facegen.analyze(img, params)
                out["found"] = f"{len(a.points)} points"
            except facegen.FaceGenError as exc:   # the memory it took still counts
                out["found"] = type(exc).__name__
        elif case == "generate":
            pts = json.loads(open(points).read())
            r = facegen.generate(img, pts, expression="happy", intensity=1.0, params=params)
            assert r.image.shape == img.shape
    out["seconds"] = time.perf_counter() - t0
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps(out))
""")


def run_case(case: str, path: str = "-", points: str = "-", mode: str = "classic") -> dict:
    """One case in a fresh interpreter; its JSON report (peak_mb, seconds, ...)."""
    proc = subprocess.run([sys.executable, "-c", CHILD, case, path, points, mode],
                          capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"{case} {path} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def make_photo(folder: Path, size: tuple[int, int]) -> Path:
    from facegen.io import save_image
    from facegen.tools.synthetic import render_face

    w, h = size
    small_w = 1000
    small_h = round(small_w * h / w)
    face = render_face(1, width=small_w, height=small_h, face_width_frac=0.3)
    big = cv2.resize(face.image, (w, h), interpolation=cv2.INTER_CUBIC)
    path = folder / f"face_{w}x{h}.png"
    save_image(path, big, compress_level=1)
    # the exact points of the drawn face, enlarged with it (pixel centres: (x + 0.5) s - 0.5)
    sx, sy = w / small_w, h / small_h
    truth = {n: [(x + 0.5) * sx - 0.5, (y + 0.5) * sy - 0.5] for n, (x, y) in face.points.items()}
    path.with_suffix(".points.json").write_text(json.dumps(truth))
    return path


def parse_size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", nargs="+", type=parse_size, default=list(SIZES),
                    help="WxH sizes (default: 4000x3000 7300x5470)")
    ap.add_argument("--mode", default="default", choices=["paper", "default", "robust", "full"],
                    help="the parameters (facegen.params_for_mode); full: the defaults with "
                         "work.enabled=False (the analysis at full resolution)")
    args = ap.parse_args(argv)

    base = run_case("import")
    rows = [("import facegen (anchor)", "", base["peak_mb"], 0.0, base["seconds"])]
    over = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes:
            photo = make_photo(Path(tmp), size)
            mp = size[0] * size[1] / 1e6
            label = f"{size[0]}x{size[1]} ({mp:.1f} MP)"
            a = run_case("analyze", str(photo), mode=args.mode)
            g = run_case("generate", str(photo), str(photo.with_suffix(".points.json")),
                         mode=args.mode)
            for case, r in (("analyze", a), ("generate", g)):
                rows.append((f"{case} {label}", r.get("found", "happy"), r["peak_mb"],
                             r["peak_mb"] - base["peak_mb"], r["seconds"]))
                if tuple(size) == LIMITED and r["peak_mb"] >= LIMIT_MB:
                    over.append(f"{case} {label}: {r['peak_mb']:.0f} MB")
    print(f"peak resident memory per case, each in a fresh process (mode {args.mode})")
    print(f"{'case':<34} {'peak MB':>8} {'- anchor':>9} {'x anchor':>9} {'seconds':>8}  result")
    for name, found, peak, delta, sec in rows:
        print(f"{name:<34} {peak:8.0f} {delta:9.0f} {peak / base['peak_mb']:9.2f} {sec:8.2f}  "
              f"{found}")
    if over:
        print(f"over the {LIMIT_MB:.0f} MB limit at 4000x3000: " + "; ".join(over))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
