"""Tuning with reuse against the same sweep rerunning every stage, in one run.

    .venv/bin/python benchmarks/bench_tune.py                          # eyes.max_height_to_width
    .venv/bin/python benchmarks/bench_tune.py --param eyes.canny_low --lo 10 --hi 150
    .venv/bin/python benchmarks/bench_tune.py --rounds 2 --workers 2

The set is the 40 synthetic faces (data_synthetic/easy and hard, masks left out). The anchor
is ``facegen.tune(..., reuse=False)``: every value reruns every stage of every face, which is
what calling ``facegen evaluate`` once per value does (the same analysis, the same scoring;
the two tables are checked equal). The measured run is ``facegen.tune(...)`` with reuse: the
steps before the parameter's first stage (``start``, skin, cleanup, face, maps for an eye-rule
parameter) run once per face. Both score every value the same way, so the ratio measures the
reuse and nothing else. The machine may be shared: the process CPU seconds are printed beside
the wall time (1 worker runs in this process), and the rounds alternate the two (best kept).

Target (issue 15): a 20-value sweep of an eye-stage parameter over the 40 faces costs at most
0.4x the sweep that reruns every stage.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import facegen  # noqa: E402
from facegen.tools.tune import first_stage, sweep_values  # noqa: E402

SYNTH = REPO / "data_synthetic"


def build_set(root: Path, subsets: list[str]) -> int:
    """Symlinks to the faces and their truth (``<subset>_<id>.png/.json``) in ``root``."""
    n = 0
    for sub in subsets:
        for png in sorted((SYNTH / sub).glob("*.png")):
            if png.stem.endswith("_mask"):
                continue
            (root / png.name).symlink_to(png)
            (root / f"{png.stem}.json").symlink_to(png.with_suffix(".json"))
            n += 1
    return n


def one(folder: Path, param: str, values: list, reuse: bool, workers: int) -> dict:
    c0, t0 = time.process_time(), time.perf_counter()
    r = facegen.tune(folder, folder, param, values=values, reuse=reuse, workers=workers)
    return {"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0, "result": r}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--param", default="eyes.max_height_to_width")
    ap.add_argument("--lo", type=float, default=0.2)
    ap.add_argument("--hi", type=float, default=1.0)
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--subsets", default="easy,hard")
    ap.add_argument("--rounds", type=int, default=1, help="runs of each (best kept)")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()

    subsets = [s for s in args.subsets.split(",") if (SYNTH / s).is_dir()]
    if not subsets:
        print("data_synthetic/ is absent", file=sys.stderr)
        return 1
    values = sweep_values(args.param, args.lo, args.hi, args.count)
    with tempfile.TemporaryDirectory(prefix="facegen-bench-tune-") as tmp:
        folder = Path(tmp)
        n = build_set(folder, subsets)
        print(f"{args.param} (first stage: {first_stage(args.param) or 'start'}), "
              f"{len(values)} values {values[0]:g}..{values[-1]:g}, {n} faces "
              f"({', '.join(subsets)}), {args.workers} worker(s), load {os.getloadavg()[0]:.1f}")
        best: dict[bool, dict] = {}
        for k in range(args.rounds):
            for reuse in ((True, False) if k % 2 == 0 else (False, True)):
                m = one(folder, args.param, values, reuse, args.workers)
                label = "reuse       " if reuse else "every stage "
                print(f"  round {k + 1} {label} wall {m['wall']:7.2f} s   cpu {m['cpu']:7.2f} s")
                if reuse not in best or m["wall"] < best[reuse]["wall"]:
                    best[reuse] = m
    a, b = best[True], best[False]
    cols = [c for c in a["result"].table.columns if c != "seconds"]
    same = a["result"].table[cols].equals(b["result"].table[cols])
    per = n * len(values)
    print(f"every stage (anchor): {b['wall']:7.2f} s wall, {b['cpu']:7.2f} s cpu, "
          f"{1e3 * b['wall'] / per:6.1f} ms per face and value")
    print(f"reuse               : {a['wall']:7.2f} s wall, {a['cpu']:7.2f} s cpu, "
          f"{1e3 * a['wall'] / per:6.1f} ms per face and value")
    ratio, cpu_ratio = a["wall"] / b["wall"], a["cpu"] / b["cpu"] if b["cpu"] else float("nan")
    print(f"ratio reuse / every stage: {ratio:.2f}x wall, {cpu_ratio:.2f}x cpu "
          f"(target <= 0.40x); tables identical: {'yes' if same else 'NO'}")
    print(f"best {args.param} = {a['result'].best:g} "
          f"(NME {a['result'].best_row['nme']:.2f} %, "
          f"failure {a['result'].best_row['failure_rate']:.1f} %)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
