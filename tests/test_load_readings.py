"""The load benchmark's reading of the server's cache log (benchmarks/bench_load.py with
``FACEGEN_STATS_LOG``): the soak reports how much of the server's memory is the pictures'
cache, so that the cache filling towards its budget is told apart from memory kept
elsewhere. No browser: the readings are written here as the server writes them."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))
sys.path.insert(0, str(REPO / "workbench"))

import bench_load  # noqa: E402
import state  # noqa: E402
from bytecache import ByteLRU  # noqa: E402


def test_the_readings_are_the_servers_lines_and_a_torn_last_line_is_skipped(tmp_path):
    cache = ByteLRU(1 << 20)
    log = tmp_path / "stats.jsonl"
    lines = []
    for i in range(3):
        cache.put(i, bytes(1000 * (i + 1)))
        lines.append(json.dumps(state.stats_line(cache)))
    log.write_text("\n".join(lines) + '\n{"t": 12.5, "entr')   # the server killed mid-line
    got = bench_load.cache_readings(log)
    assert [r["entries"] for r in got] == [1, 2, 3]
    assert got[-1]["bytes"] == cache.nbytes
    assert bench_load.cache_readings(tmp_path / "missing.jsonl") == []


def test_the_cache_mean_takes_the_readings_of_its_window_only():
    readings = [{"t": float(t), "bytes": 100 * t} for t in range(10)]
    assert bench_load.cache_mean(readings, 2, 4) == 300      # 200, 300, 400
    assert bench_load.cache_mean(readings, 8.5, 100) == 900
    assert math.isnan(bench_load.cache_mean(readings, 20, 30))


def test_run_timings_and_cache_readings_are_told_apart(tmp_path):
    log = tmp_path / "stats.jsonl"
    log.write_text("\n".join(json.dumps(x) for x in [
        {"t": 1.0, "run_s": 0.2, "kind": "fragment"},
        {"t": 1.1, "entries": 0, "bytes": 0, "max_bytes": 1, "hits": 0, "misses": 0,
         "evictions": 0},
        {"t": 2.0, "run_s": 1.4, "kind": "app"}]) + "\n")
    assert [r["kind"] for r in bench_load.run_readings(log)] == ["fragment", "app"]
    assert [r["t"] for r in bench_load.cache_readings(log)] == [1.1]
