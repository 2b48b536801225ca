"""scripts/bench_physics_gil.py: the solver's share of a step is a fraction, and the timing hook is removed."""

from __future__ import annotations

import pymunk
from script_loader import load_script

bench = load_script("bench_physics_gil")


def test_the_solver_share_is_a_fraction_and_space_step_is_restored() -> None:
    original = pymunk.Space.step
    row = bench.measure(16, 8, steps=2)
    assert pymunk.Space.step is original
    assert 0.0 < row["solver_share"] < 1.0
    assert 1.0 < row["amdahl_2_threads"] < 2.0
    assert row["us_per_arena_step"] > 0 and row["num_arenas"] == 16 and row["arenas_per_space"] == 8
