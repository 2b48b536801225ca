"""scripts/bench_physics_parallel.py: every layout times real steps in its workers, and bad layouts are refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from script_loader import load_script

bench = load_script("bench_physics_parallel")


@pytest.mark.parametrize("layout", bench.LAYOUTS)
@pytest.mark.parametrize("work", bench.WORKS)
def test_each_layout_times_its_steps(work: str, layout: str) -> None:
    cost = bench.measure(work, layout, 16, 8, steps=2)
    assert 0.0 < cost < 1e5  # µs per arena-step: a worker that stepped nothing or hung would fail


def test_bad_layouts_are_refused_before_any_worker_starts() -> None:
    with pytest.raises(ValueError, match="layout one of"):
        bench.measure("env", "3 threads", 16, 8, steps=1)
    with pytest.raises(ValueError, match="do not split over 2 processes"):
        bench.measure("env", "2 processes", 15, 8, steps=1)


def test_main_writes_one_row_per_work_with_speedups(tmp_path: Path) -> None:
    out = tmp_path / "parallel.json"
    assert bench.main(["--sizes", "16", "--arenas-per-space", "8", "--steps", "2", "--repeats", "1",
                       "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["work"] for r in rows] == list(bench.WORKS)
    for r in rows:
        assert r["speedup"]["1 thread"] == 1.0
        assert set(r["us_per_arena_step"]) == set(bench.LAYOUTS)
