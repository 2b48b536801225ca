"""The state ablations of reward-transfer experiments touch exactly the columns they name."""

from __future__ import annotations

import numpy as np
import pytest

from imagine_phys.envs.observation import NUM_TYPES, frame_size, object_offset
from imagine_phys.reward.ablations import ablate


def test_ablations_change_only_their_columns() -> None:
    half = frame_size(3, NUM_TYPES)
    rng = np.random.default_rng(0)
    states = rng.normal(size=(6, 2 * half)).astype(np.float32)
    for k in (0, 2):
        states[:, object_offset(k, NUM_TYPES) + NUM_TYPES + 6] = -1.0  # never held
    held = object_offset(1, NUM_TYPES) + NUM_TYPES + 6
    states[:, held] = np.where(np.arange(6) % 2 == 0, 1.0, -1.0)  # object 1 held in even rows
    np.testing.assert_array_equal(ablate(states, "none"), states)

    changed = ablate(states, "gripper") != states
    assert set(np.flatnonzero(changed.any(axis=0))) == {2, half + 2}
    grip = states.copy()
    grip[:, 2] = np.where(np.arange(6) < 3, 1.0, -1.0)
    grip[:, half + 2] = grip[:, 2] + 1.0  # opened at reset
    scaled = ablate(grip, "gripper-scaled")
    np.testing.assert_array_equal(scaled[:, 2], [1, 1, 1, 0, 0, 0])
    np.testing.assert_array_equal(scaled[:, half + 2], [1, 1, 1, 0, 0, 0])
    assert set(np.flatnonzero((scaled != grip).any(axis=0))) == {2, half + 2}

    pos = [object_offset(k, NUM_TYPES) + NUM_TYPES for k in range(3)]
    expected = {c for p in pos for c in (p, p + 1, half + p, half + p + 1)}
    assert set(np.flatnonzero((ablate(states, "positions") != states).any(axis=0))) == expected

    centred = ablate(states, "held-centre")
    p = pos[1]
    np.testing.assert_allclose(centred[::2, p : p + 2], states[::2, 0:2], atol=1e-6)  # held: at the agent's centre
    np.testing.assert_allclose(centred[::2, half + p : half + p + 2] - states[::2, half + p : half + p + 2],
                               states[::2, 0:2] - states[::2, p : p + 2], atol=1e-5)  # its delta moved alike
    np.testing.assert_array_equal(centred[1::2], states[1::2])  # rows where nothing is held: untouched


def test_an_unknown_ablation_is_refused_with_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown ablation 'grippers'.*gripper-scaled"):
        ablate(np.zeros((1, 2 * frame_size(3, NUM_TYPES)), dtype=np.float32), "grippers")
