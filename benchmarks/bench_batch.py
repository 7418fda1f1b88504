"""Batch throughput: images per second with 1 and 2 workers on the synthetic set.

    .venv/bin/python benchmarks/bench_batch.py                  # analyse + 4 expressions
    .venv/bin/python benchmarks/bench_batch.py --points         # truth points, no analysis
    .venv/bin/python benchmarks/bench_batch.py --repeat 3 --expressions happy,sad

Each run is a fresh ``facegen batch`` (``run_batch``) over every face of data_synthetic/ (the
masks left out) into a new temporary OUT_DIR: one job per image (load, analyse once, generate
each expression, save each output atomically, append the manifest). 1 worker runs in this
process; N > 1 runs a pool of N spawned processes started once per run, whose start-up is
included in the time (it is what a user pays). OpenCV runs one thread per worker in both
cases, so the ratio measures the workers and nothing else. ``--repeat`` links the set several
times into the input folder for more work per run. The machine may be shared: the CPU that
other processes used during each run (from /proc/stat, minus this process and its workers)
is printed beside it; 2 workers can only reach 2x when the other processes leave both cores
free. Rounds alternate 1 and 2 workers and the best of each is kept.

Target (issue 9): 2 workers >= 1.7x the images per second of 1 worker on this 2-core machine.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from facegen.tools.batch import FaceGenPipeline, run_batch  # noqa: E402

SYNTH = REPO / "data_synthetic"


class FixedWorkPipeline:
    """The engine alone: instead of analyze + generate, a fixed amount of real image work
    (Gaussian blurs, one OpenCV thread) per image and per expression, so that the scaling of
    the batch machinery can be measured while the library around it changes."""

    def __init__(self, passes: int):
        self.passes = passes

    def check(self, expressions):
        pass

    def fingerprint(self) -> str:
        return f"fixed-{self.passes}"

    def _work(self, image):
        import cv2

        out = image
        for _ in range(self.passes):
            out = cv2.GaussianBlur(out, (9, 9), 2.0)
        return out

    def prepare(self, image, job):
        return self._work(image)

    def render(self, image, state, expression, intensity):
        return self._work(state)


def build_inputs(root: Path, subsets: list[str], repeat: int) -> tuple[Path, Path, int]:
    """A folder of symlinks to the synthetic faces (``rep<k>/<subset>/<id>.png``) and a
    matching points folder, so that --repeat gives distinct inputs with the same pixels."""
    in_dir, pts_dir = root / "in", root / "points"
    n = 0
    for k in range(repeat):
        for sub in subsets:
            for png in sorted((SYNTH / sub).glob("*.png")):
                if png.stem.endswith("_mask"):
                    continue
                for folder, src in ((in_dir, png), (pts_dir, png.with_suffix(".json"))):
                    dst = folder / f"rep{k}" / sub / src.name
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    dst.symlink_to(src)
                n += 1
    return in_dir, pts_dir, n


def _busy_seconds() -> float | None:
    """CPU seconds all processes of the machine have used (from /proc/stat), or None."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    user, nice, system, idle, iowait, irq, softirq, steal = (int(v) for v in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _own_seconds() -> float:
    import resource

    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        r = resource.getrusage(who)
        total += r.ru_utime + r.ru_stime
    return total


def one_run(in_dir: Path, pipeline, exprs: str, workers: int) -> dict:
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="facegen-bench-") as out:
        import resource

        r0 = resource.getrusage(resource.RUSAGE_SELF)
        busy0, own0 = _busy_seconds(), _own_seconds()
        t0 = time.perf_counter()
        s = run_batch(in_dir, out, exprs, workers=workers, pipeline=pipeline, progress=False)
        wall = time.perf_counter() - t0
        busy1, own1 = _busy_seconds(), _own_seconds()
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        driver_cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        # cores the rest of the machine kept busy meanwhile (workers are joined by now)
        others = (max(0.0, (busy1 - busy0) - (own1 - own0)) / wall
                  if busy0 is not None else float("nan"))
        with open(Path(out) / "manifest.csv", newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r["status"] == "ok"]
    per_image = {}
    for r in rows:
        per_image.setdefault(r["input"], []).append(r)
    analyze = [float(v[0]["analyze_s"]) for v in per_image.values()]
    load_ = [float(v[0]["load_s"]) for v in per_image.values()]
    generate = [float(r["generate_s"]) for r in rows]
    save = [float(r["save_s"]) for r in rows]
    return {"workers": workers, "wall": wall, "images": s.images, "ok": s.ok,
            "failed": s.failed, "ips": s.images / wall, "load": load,
            "analyze_ms": 1e3 * statistics.mean(analyze) if analyze else 0.0,
            "generate_ms": 1e3 * statistics.mean(generate) if generate else 0.0,
            "load_ms": 1e3 * statistics.mean(load_) if load_ else 0.0,
            "save_ms": 1e3 * statistics.mean(save) if save else 0.0,
            "pids": len({r["worker"] for r in rows}), "driver_cpu": driver_cpu,
            "others": others}


def _import_everything(_=None) -> int:
    import facegen.analysis
    import facegen.deformation.generate  # noqa: F401

    return os.getpid()


def pool_startup(workers: int) -> float:
    """Seconds to start ``workers`` spawned processes that import facegen (paid once a run)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from facegen.tools.batch.engine import worker_init

    t0 = time.perf_counter()
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                             initializer=worker_init) as ex:
        list(ex.map(_import_everything, range(workers)))
    return time.perf_counter() - t0


def _burn(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def machine_ceiling(pool, n: int = 3_000_000) -> float:
    """What 2 processes give over 1 on pure CPU work right now (the machine is shared: when
    others are busy this is well below 2, and no batch can beat it)."""
    pool.map(_burn, [10, 10])
    t0 = time.perf_counter()
    _burn(n)
    _burn(n)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    pool.map(_burn, [n, n])
    return serial / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--subsets", default="easy,hard")
    ap.add_argument("--expressions", default="happy,sad,angry,tired")
    ap.add_argument("--repeat", type=int, default=5, help="link the set this many times")
    ap.add_argument("--points", action="store_true",
                    help="use the truth points (no analysis): generate only")
    ap.add_argument("--fixed", type=int, default=0, metavar="PASSES",
                    help="measure the engine alone: PASSES 9x9 blurs per image and per "
                         "expression instead of analyze + generate")
    ap.add_argument("--workers", default="1,2", help="worker counts to compare")
    ap.add_argument("--wait-quiet", type=float, default=0, metavar="SECONDS",
                    help="before each round, wait up to this long for the machine ceiling "
                         "to reach 1.8 (on a shared machine)")
    ap.add_argument("--rounds", type=int, default=3, help="runs per worker count (best kept)")
    args = ap.parse_args()

    subsets = [s for s in args.subsets.split(",") if (SYNTH / s).is_dir()]
    if not subsets:
        print(f"no synthetic faces in {SYNTH}; run 'facegen synth' first", file=sys.stderr)
        return 1
    counts = [int(w) for w in args.workers.split(",")]
    with tempfile.TemporaryDirectory(prefix="facegen-bench-in-") as root:
        in_dir, pts_dir, n = build_inputs(Path(root), subsets, args.repeat)
        if args.fixed:
            pipeline = FixedWorkPipeline(args.fixed)
            mode = f"engine only: {args.fixed} blurs per image and per expression"
        else:
            pipeline = FaceGenPipeline(points_dir=str(pts_dir) if args.points else None)
            mode = "truth points + generate" if args.points else "analyze + generate"
        print(f"facegen batch benchmark: {n} images x {len(args.expressions.split(','))} "
              f"expressions ({mode}), subsets {','.join(subsets)}, {os.cpu_count()} CPUs")
        # warm the imports in this process (where 1 worker runs) on one image
        first = next(p for p in sorted(in_dir.rglob("*.png")))
        warm = Path(root) / "warm" / first.relative_to(in_dir)
        warm.parent.mkdir(parents=True)
        warm.symlink_to(first.resolve())
        run_batch(Path(root) / "warm", Path(root) / "warm_out", args.expressions,
                  progress=False, pipeline=pipeline)
        import multiprocessing

        results: dict[int, dict] = {}
        ceilings = []
        with multiprocessing.get_context("spawn").Pool(2) as calib:
            for k in range(args.rounds):          # interleaved, so drift hits both alike
                ceiling = machine_ceiling(calib)
                waited = time.monotonic()
                while ceiling < 1.8 and time.monotonic() - waited < args.wait_quiet:
                    time.sleep(5)                 # others are busy: wait for a quieter moment
                    ceiling = machine_ceiling(calib)
                ceilings.append(ceiling)
                for w in counts:
                    r = one_run(in_dir, pipeline, args.expressions, w)
                    print(f"  round {k + 1} workers={w}: {r['ips']:6.2f} images/s "
                          f"({r['wall']:.2f} s; other processes kept {r['others']:.2f} of "
                          f"the {os.cpu_count()} cores busy meanwhile)")
                    if w not in results or r["ips"] > results[w]["ips"]:
                        results[w] = r
            ceilings.append(machine_ceiling(calib))
        print(f"best of {args.rounds} round(s):")
        for w in counts:
            best = results[w]
            print(f"  workers={w}: {best['images']} images in {best['wall']:6.2f} s = "
                  f"{best['ips']:6.2f} images/s  (ok {best['ok']}, failed {best['failed']}; "
                  f"{best['pids']} process(es), driver CPU {best['driver_cpu']:.2f} s, "
                  f"others busy {best['others']:.2f} cores)\n"
                  f"      mean of the ok rows: load {best['load_ms']:.0f} ms + analyze "
                  f"{best['analyze_ms']:.0f} ms per image, generate {best['generate_ms']:.0f}"
                  f" ms + save {best['save_ms']:.0f} ms per expression")
        print(f"  machine ceiling now (pure CPU, 2 processes / 1): "
              f"{', '.join(f'{c:.2f}' for c in ceilings)}x")
        for w in counts:
            if w > 1:
                print(f"  pool start-up, {w} spawned workers importing facegen: "
                      f"{pool_startup(w):.2f} s (inside each workers={w} time)")
        base = results[counts[0]]["ips"]
        cores = os.cpu_count() or 1
        for w in counts[1:]:
            ratio = results[w]["ips"] / base if base else float("nan")
            verdict = "meets" if (w != 2 or ratio >= 1.7) else "BELOW"
            print(f"  ratio workers={w} / workers={counts[0]}: {ratio:.2f}x"
                  + (f"  ({verdict} the 1.7x target)" if w == 2 else ""))
            # what the other processes left: at most min(w, cores - others) cores for w workers
            left_w = min(w, cores - results[w]["others"])
            left_1 = min(counts[0], cores - results[counts[0]]["others"])
            if left_1 > 0 and left_w == left_w:
                print(f"  CPU left by other processes: {left_w:.2f} cores for workers={w}, "
                      f"{left_1:.2f} for workers={counts[0]}: a ceiling of "
                      f"{left_w / left_1:.2f}x for these two runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
