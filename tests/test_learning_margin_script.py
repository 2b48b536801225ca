"""``scripts/learning_margin.py``: the summary the learning test's bar is read from (3-seed means per kernel set)."""

from __future__ import annotations

import pytest
from script_loader import load_script

margin = load_script("learning_margin")


def _run(condition: str, kernel: str, seed: int, curve: list[float]) -> dict:
    return {"condition": condition, "kernel": kernel, "seed": seed, "sr_go": curve}


def test_group_means_are_taken_within_one_kernel_set_and_controls_apart() -> None:
    runs = [_run("healthy", "native", s, [0.3, v]) for s, v in enumerate([1.0, 0.9, 0.8])]
    runs += [_run("healthy", "avx2", s, [0.2, v]) for s, v in enumerate([0.9, 0.3, 0.6])]
    runs += [_run("critic_frozen", "native", s, [0.3, v]) for s, v in enumerate([0.1, 0.4, 0.4])]
    summary = margin.summarise(runs, group=3)
    assert summary["healthy_final_min"] == 0.3
    assert summary["healthy_3_seed_mean_final_min"] == pytest.approx(0.6)  # avx2's three, not a mix of kernels
    assert summary["healthy_3_seed_mean_first_epoch_max"] == pytest.approx(0.3)
    assert summary["control_3_seed_mean_final_max"] == pytest.approx(0.3)
    assert summary["healthy_final_by_kernel"] == {"native": [0.8, 0.9, 1.0], "avx2": [0.3, 0.6, 0.9]}


def test_kernel_sets_pin_every_library_that_picks_an_instruction_set() -> None:
    assert margin.KERNEL_SETS["native"] == {}
    for name in ("avx2", "default"):
        assert set(margin.KERNEL_SETS[name]) == {"ATEN_CPU_CAPABILITY", "MKL_ENABLE_INSTRUCTIONS", "ONEDNN_MAX_CPU_ISA"}
