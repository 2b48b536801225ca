"""The random-action invariant checks of the pymunk backend (``imagine_phys.envs.physics_invariants``) and the
command line around them (``scripts/physics_invariants.py``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from imagine_phys.envs import physics_invariants as inv
from imagine_phys.envs.physics_sim import PhysicsSim
from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH
from imagine_phys.scene.kinds import Kind

ROOT = Path(__file__).resolve().parents[1]


def test_random_scenes_are_spread_out_with_sizes_and_kinds_in_range() -> None:
    pos, size, kind = inv.random_scenes(np.random.default_rng(0), 50)
    assert pos.shape == (50, 3, 2) and size.shape == (50, 3) and kind.shape == (50, 3)
    gaps = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + 10 * np.eye(3)
    assert gaps.min() >= 0.3 and np.abs(pos).max() <= 1.0
    assert size.min() >= 0.2 and size.max() <= 0.3 and set(kind.ravel()) <= set(range(len(Kind)))


def test_random_actions_persist_or_change_with_p_change() -> None:
    rng = np.random.default_rng(1)
    prev = np.full((200, 3), 0.5)
    np.testing.assert_array_equal(inv.random_actions(rng, prev, 0.0), prev)
    fresh = inv.random_actions(rng, prev, 1.0)
    assert (fresh != 0.5).all(axis=1).all() and np.abs(fresh).max() <= 1.0
    corners = np.abs(fresh).min(axis=1) == 1.0
    assert 0.3 < corners.mean() < 0.7  # about half full-speed corners of the action cube, half uniform


def test_overlaps_measure_each_contact_type() -> None:
    sim = PhysicsSim(1)
    positions = np.array([[[0.5, 0.5], [0.7, 0.5], [-0.5, -0.75]]])
    sizes = np.array([[0.3, 0.3, 0.2]])
    sim.reset_arenas(np.arange(1), positions, sizes, np.zeros((1, 3), dtype=np.int64))
    found = inv.overlaps(sim, sizes)
    assert found["object_object"] == pytest.approx(0.3 - 0.2)
    assert found["object_wall"] == pytest.approx(0.75 + 0.1 - ARENA_HALF_WIDTH)
    assert found["agent_wall"] == pytest.approx(AGENT_SIZE / 2 - ARENA_HALF_WIDTH)
    nearest = (0.3 + AGENT_SIZE) / 2 - np.hypot(0.5, 0.5)  # the agent starts at the centre; object 0 is nearest
    assert found["agent_object"] == pytest.approx(nearest)
    assert inv.overlaps(sim, sizes, settled=np.array([False]))["agent_object"] == -np.inf


def test_short_run_reports_its_figures() -> None:
    figures = inv.run(400, num_arenas=8, episode=10, seed=2)
    assert figures["env_steps"] == 400 and figures["resets"] == 40 and figures["ok"]
    assert figures["penetration_bound"] == inv.PENETRATION_BOUND and figures["nan_count"] == 0


def test_script_prints_and_writes_the_figures(tmp_path: Path) -> None:
    out = tmp_path / "inv.json"
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "physics_invariants.py"), "--steps", "200",
                          "--arenas", "4", "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    figures = json.loads(out.read_text())
    assert figures["env_steps"] == 200 and figures["ok"] is True and f"wrote {out}" in run.stdout
    assert "max_penetration" in run.stdout and "penetration object_wall" in run.stdout
