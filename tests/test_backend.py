"""The ``Backend`` protocol's members and the one contact rule (``imagine_phys.envs.backend``)."""

from __future__ import annotations

import numpy as np
import pytest

from imagine_phys.envs.backend import contact_matrix, in_contact
from imagine_phys.envs.physics_config import PhysicsConfig
from imagine_phys.envs.registry import BACKENDS, make_backend
from imagine_phys.scene.arena import ARENA_HALF_WIDTH
from imagine_phys.scene.kinds import Kind


def _pairwise(pos: np.ndarray, size: np.ndarray, margin: float) -> np.ndarray:
    """The contact rule spelled out pair by pair."""
    n, k = size.shape
    out = np.zeros((n, k, k), dtype=bool)
    for a in range(n):
        for i in range(k):
            for j in range(k):
                if i != j:
                    d = float(np.hypot(*(pos[a, i] - pos[a, j])))
                    out[a, i, j] = d < (size[a, i] + size[a, j]) / 2 + margin
    return out


def test_in_contact_is_strict_and_the_margin_widens_it() -> None:
    assert not in_contact(np.array(0.25), 0.25, 0.25)  # exactly the mean diameter: not touching
    assert in_contact(np.array(0.2499), 0.25, 0.25)
    assert in_contact(np.array(0.26), 0.25, 0.25, margin=0.02)
    assert not in_contact(np.array(0.28), 0.25, 0.25, margin=0.02)
    d = np.array([[0.1, 0.3], [0.5, 0.12]])
    np.testing.assert_array_equal(in_contact(d, np.array([0.2, 0.2]), 0.05), [[True, False], [False, True]])


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_contact_matrix_is_the_rule_on_every_pair(margin: float) -> None:
    rng = np.random.default_rng(0)
    pos, size = rng.uniform(-0.5, 0.5, size=(200, 4, 2)), rng.uniform(0.1, 0.5, size=(200, 4))
    touching = contact_matrix(pos, size, margin)
    assert touching.shape == (200, 4, 4) and touching.dtype == bool
    np.testing.assert_array_equal(touching, np.swapaxes(touching, 1, 2))
    assert not touching[:, np.arange(4), np.arange(4)].any()
    assert 0 < touching.sum() < touching.size - 200 * 4  # some pairs touch, some do not
    np.testing.assert_array_equal(touching, _pairwise(pos, size, margin))
    np.testing.assert_array_equal(contact_matrix(pos[3], size[3], margin), touching[3])  # no arena axis


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_backends_carry_the_protocol_members(name: str) -> None:
    backend = make_backend(name, 2)
    assert backend.name == name
    assert backend.solid is (name == "physics")
    expected = PhysicsConfig() if name == "physics" else None
    assert backend.contact_margin == (expected.contact_margin if expected else 0.0)
    assert backend.step_duration == (expected.step_duration if expected else 0.1)
    assert backend.arena_half_width == ARENA_HALF_WIDTH


def test_physics_members_follow_its_config() -> None:
    config = PhysicsConfig(contact_margin=0.03, step_duration=0.05, arena_half_width=1.0)
    backend = make_backend("physics", 1, physics=config)
    assert (backend.contact_margin, backend.step_duration, backend.arena_half_width) == (0.03, 0.05, 1.0)


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_backends_judge_contacts_by_the_rule(name: str) -> None:
    """Object contacts of either backend, in scenes where pairs sit just inside and just outside the rule."""
    backend = make_backend(name, 3)
    margin = backend.contact_margin
    gap = 0.2 + margin  # reach of two discs of diameter 0.2
    pos = np.array([
        [[0.0, 0.0], [gap - 1e-3, 0.0], [-0.9, 0.9]],
        [[0.0, 0.0], [gap + 1e-3, 0.0], [-0.9, 0.9]],
        [[0.0, 0.5], [0.0, 0.5 + gap - 1e-3], [0.0, 0.5 + 2 * gap - 2e-3]],
    ])
    size = np.full((3, 3), 0.2)
    backend.reset_arenas(np.arange(3), pos, size, np.full((3, 3), int(Kind.FURNITURE)))
    expected = contact_matrix(backend.obj_pos, backend.obj_size, margin)
    np.testing.assert_array_equal(backend.object_contacts(), expected)
    assert expected[0, 0, 1] and not expected[1, 0, 1] and expected[2, 0, 1] and expected[2, 1, 2]
