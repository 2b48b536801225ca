"""Kinematic dynamics, rule by rule, with hand-built scenes (docs/kinematic_quirks.md)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imagine_phys.envs.kinematic import GROWTH_CAP, GROWTH_STEP, KinematicBackend
from imagine_phys.scene.kinds import GROWS_WITH, Kind

A, P, F, FOOD, W = Kind.ANIMAL, Kind.PLANT, Kind.FURNITURE, Kind.FOOD, Kind.WATER
FAR = [(F, 0.9, -0.9, 0.2), (F, -0.9, -0.9, 0.2)]
LIVING_SUPPLY = [(P, W), (A, FOOD), (A, W)]
LIVING_SUPPLY_IDS = ["plant-water", "animal-food", "animal-water"]


def make(objects):
    """A one-arena backend with objects [(kind, x, y, size), ...]."""
    b = KinematicBackend(1, len(objects))
    kinds = np.array([[o[0] for o in objects]])
    pos = np.array([[[o[1], o[2]] for o in objects]], dtype=float)
    b.reset_arenas(np.arange(1), pos, np.array([[o[3] for o in objects]], dtype=float), kinds)
    return b


def act(b, dx=0.0, dy=0.0, grip=-1.0):
    b.step(np.array([[dx, dy, grip]]))


def test_reset_state():
    b = make([(A, 0.5, 0.5, 0.25), *FAR])
    assert b.agent_pos.tolist() == [[0.0, 0.0]] and b.held.tolist() == [-1] and not b.gripper_closed[0]
    assert b.obj_pos[0, 0].tolist() == [0.5, 0.5] and b.obj_size[0, 0] == 0.25


def test_move_scale_and_edge_clipping():
    b = make([(A, 0.5, 0.5, 0.25), *FAR])
    act(b, 1.0, -0.5)
    assert b.agent_pos[0] == pytest.approx([0.15, -0.075])
    for _ in range(20):
        act(b, 1.0, 1.0)
    assert b.agent_pos[0].tolist() == [1.2, 1.2]  # clipped at the arena edge
    for _ in range(30):
        act(b, -1.0, 0.0)
    assert b.agent_pos[0].tolist() == [-1.2, 1.2]


def test_gripper_is_a_level_not_a_toggle():
    b = make([(F, 0.9, 0.9, 0.2), *FAR])
    for grip, closed in [(0.3, True), (0.3, True), (-0.1, False), (0.0, False), (1.0, True)]:
        act(b, grip=grip)
        assert b.gripper_closed[0] == closed


def test_agent_passes_through_objects_with_the_gripper_open():
    b = make([(F, 0.3, 0.0, 0.3), *FAR])
    for _ in range(4):
        act(b, 1.0, 0.0)
    assert b.agent_pos[0] == pytest.approx([0.6, 0.0])
    assert b.obj_pos[0, 0].tolist() == [0.3, 0.0] and b.held[0] == -1


def test_grasp_when_in_contact_and_the_held_object_follows():
    b = make([(A, 0.1, 0.0, 0.2), *FAR])  # contact radius (0.2 + 0.05) / 2 = 0.125
    act(b, grip=1.0)
    assert b.held[0] == 0
    assert b.obj_pos[0, 0].tolist() == [0.0, 0.0]  # jumps to the hand
    act(b, 0.0, 1.0, grip=1.0)
    assert b.obj_pos[0, 0] == pytest.approx([0.0, 0.15])


def test_no_grasp_out_of_contact():
    b = make([(A, 0.13, 0.0, 0.2), *FAR])  # 0.13 > 0.125
    act(b, grip=1.0)
    assert b.held[0] == -1


def test_walking_into_an_object_with_the_gripper_closed_grasps_it():
    b = make([(F, 0.4, 0.0, 0.3), *FAR])
    act(b, 1.0, grip=1.0)  # at 0.15: distance 0.25 > 0.175
    assert b.held[0] == -1
    act(b, 1.0, grip=1.0)  # at 0.30: distance 0.10
    assert b.held[0] == 0


def test_first_slot_wins_and_at_most_one_is_held():
    b = make([(F, 0.05, 0.1, 0.3), (A, 0.05, -0.05, 0.3), (F, 0.9, 0.9, 0.2)])
    act(b, grip=1.0)
    assert b.held[0] == 0
    b = make([(F, 0.9, 0.9, 0.2), (A, 0.05, -0.05, 0.3), (F, 0.05, 0.1, 0.3)])
    act(b, grip=1.0)
    assert b.held[0] == 1
    act(b, 1.0, 0.0, grip=1.0)
    for _ in range(5):  # carrying slot 1 across slot 0 with the gripper closed does not swap
        act(b, 1.0, 1.0, grip=1.0)
    assert b.held[0] == 1


def test_release_when_opening_in_contact():
    b = make([(A, 0.0, 0.1, 0.25), *FAR])
    act(b, grip=1.0)
    act(b, 0.5, 0.0, grip=-1.0)  # moves 0.075 < contact radius 0.15: released
    assert b.held[0] == -1
    assert b.obj_pos[0, 0].tolist() == [0.0, 0.0]  # stays where it was
    act(b, 1.0, 0.0)
    assert b.obj_pos[0, 0].tolist() == [0.0, 0.0]


def test_release_fails_on_a_long_move():
    """The quirk: opening while moving further than the contact radius keeps the object held."""
    b = make([(A, 0.0, 0.1, 0.2), *FAR])  # contact radius 0.125
    act(b, grip=1.0)
    act(b, 1.0, 1.0, grip=-1.0)  # moves 0.212 > 0.125: release fails
    assert b.held[0] == 0 and not b.gripper_closed[0]
    assert b.obj_pos[0, 0] == pytest.approx([0.15, 0.15])  # and it still follows
    act(b, grip=-1.0)  # standing still with the gripper open: released
    assert b.held[0] == -1


@pytest.mark.parametrize(("living", "supply", "grows"), [(P, W, True), (P, FOOD, False), (A, W, True), (A, FOOD, True),
                                                         (F, W, False), (W, FOOD, False)])
def test_growth_biology(living, supply, grows):
    b = make([(living, 0.5, 0.5, 0.2), (supply, 0.5, 0.71, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b)
    assert b.obj_size[0, 0] == 0.2  # centre distance 0.21 is not < mean size 0.2: no contact, no growth
    b = make([(living, 0.5, 0.5, 0.2), (supply, 0.5, 0.69, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b)
    assert b.obj_size[0, 0] == pytest.approx(0.24 if grows else 0.2)
    assert b.obj_size[0, 1] == 0.2  # supplies never grow and are not consumed


def test_growth_adds_per_supply_and_is_capped():
    b = make([(A, 0.5, 0.5, 0.2), (W, 0.5, 0.65, 0.2), (FOOD, 0.65, 0.5, 0.2)])
    act(b)
    assert b.obj_size[0, 0] == pytest.approx(0.28)  # +0.04 per contacting supply
    for _ in range(5):
        act(b)
    assert b.obj_size[0, 0] == GROWTH_CAP


@pytest.mark.parametrize(("living", "supply"), LIVING_SUPPLY, ids=LIVING_SUPPLY_IDS)
def test_carried_supply_in_a_lower_slot_grows_on_arrival(living, supply):
    """Slot order: the supply (slot 0) has followed the hand before the living object (slot 1) checks contact."""
    b = make([(supply, 0.0, 0.05, 0.2), (living, 0.45, 0.0, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b, grip=1.0)
    assert b.held[0] == 0
    act(b, 1.0, 0.0, grip=1.0)  # supply at x = 0.15: distance 0.30 to the living object, no contact
    assert b.obj_size[0, 1] == 0.2
    act(b, 1.0, 0.0, grip=1.0)  # supply at x = 0.30: distance 0.15, contact, and growth on this very step
    assert b.object_contacts()[0, 0, 1] and b.obj_size[0, 1] == pytest.approx(0.24)
    act(b, 0.0, 0.0, grip=1.0)
    assert b.obj_size[0, 1] == pytest.approx(0.28)
    act(b, -1.0, 0.0, grip=1.0)  # carried away (x = 0.15): no contact where it is now, no growth
    assert b.obj_size[0, 1] == pytest.approx(0.28)


@pytest.mark.parametrize(("living", "supply"), LIVING_SUPPLY, ids=LIVING_SUPPLY_IDS)
def test_carried_supply_in_a_higher_slot_lags_one_step(living, supply):
    """Slot order: the living object (slot 0) checks contact before the supply (slot 1) follows the hand."""
    b = make([(living, 0.45, 0.0, 0.2), (supply, 0.0, 0.05, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b, grip=1.0)
    assert b.held[0] == 1
    act(b, 1.0, 0.0, grip=1.0)
    act(b, 1.0, 0.0, grip=1.0)  # supply now at x = 0.30 (contact), but growth saw it at x = 0.15
    assert b.object_contacts()[0, 0, 1] and b.obj_size[0, 0] == 0.2
    act(b, 0.0, 0.0, grip=1.0)  # one step late
    assert b.obj_size[0, 0] == pytest.approx(0.24)
    act(b, -1.0, 0.0, grip=1.0)  # carried away: growth still saw it at x = 0.30
    assert b.obj_size[0, 0] == pytest.approx(0.28)


def test_supply_grasped_in_a_lower_slot_is_at_the_hand_for_higher_slots_on_the_grasp_step():
    # water 0.1 from the agent (grasped), plant 0.25 from the water's start but 0.15 from the hand
    b = make([(W, -0.1, 0.0, 0.2), (P, 0.15, 0.0, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b, grip=1.0)
    assert b.held[0] == 0 and b.obj_size[0, 1] == pytest.approx(0.24)
    b = make([(P, 0.15, 0.0, 0.2), (W, -0.1, 0.0, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b, grip=1.0)
    assert b.held[0] == 1 and b.obj_size[0, 0] == 0.2
    act(b, grip=1.0)
    assert b.obj_size[0, 0] == pytest.approx(0.24)


@pytest.mark.parametrize("living_slot", [0, 1])
def test_carried_living_object_lags_one_step_in_either_slot(living_slot):
    """A held living object tests from where it started the step (it follows only after its growth check)."""
    objects = [(FOOD, 0.45, 0.0, 0.2), (F, -0.9, -0.9, 0.2)]
    objects.insert(living_slot, (A, 0.0, 0.05, 0.2))
    b = make(objects)
    act(b, grip=1.0)
    assert b.held[0] == living_slot
    act(b, 1.0, 0.0, grip=1.0)
    act(b, 1.0, 0.0, grip=1.0)  # the animal is at x = 0.30 (contact), but was at x = 0.15 when it checked
    assert b.obj_size[0, living_slot] == 0.2
    act(b, 0.0, 0.0, grip=1.0)
    assert b.obj_size[0, living_slot] == pytest.approx(0.24)


def test_supplies_are_tested_in_slot_order_with_the_size_grown_so_far():
    """A supply just out of reach (0.21 >= 0.2) is reached once an earlier slot's supply has grown the animal."""
    b = make([(A, 0.5, 0.5, 0.2), (FOOD, 0.5, 0.69, 0.2), (W, 0.71, 0.5, 0.2)])
    act(b)
    assert b.obj_size[0, 0] == pytest.approx(0.28)  # food (slot 1): 0.24, then water within (0.24 + 0.2) / 2
    b = make([(A, 0.5, 0.5, 0.2), (W, 0.71, 0.5, 0.2), (FOOD, 0.5, 0.69, 0.2)])
    act(b)
    assert b.obj_size[0, 0] == pytest.approx(0.24)  # water (slot 1) tested first, at size 0.2: out of reach


def test_held_living_object_grows_against_a_resting_supply():
    b = make([(A, 0.0, 0.05, 0.2), (FOOD, 0.5, 0.0, 0.2), (F, -0.9, -0.9, 0.2)])
    act(b, grip=1.0)
    for _ in range(3):
        act(b, 1.0, 0.0, grip=1.0)
    act(b, grip=1.0)
    assert b.obj_size[0, 0] > 0.2


def test_object_contacts_symmetric_without_diagonal():
    b = make([(A, 0.0, 0.0, 0.3), (W, 0.2, 0.0, 0.2), (F, 0.9, 0.9, 0.2)])
    c = b.object_contacts()[0]
    assert c[0, 1] and c[1, 0] and not c[0, 2] and not c.diagonal().any()


def test_arenas_are_independent_and_match_single_runs():
    rng = np.random.default_rng(0)
    n, k, steps = 16, 3, 60
    kinds = rng.integers(0, 5, size=(n, k))
    pos = rng.uniform(-0.4, 0.4, size=(n, k, 2))
    size = rng.uniform(0.2, 0.3, size=(n, k))
    actions = rng.uniform(-1, 1, size=(steps, n, 3))
    batch = KinematicBackend(n, k)
    batch.reset_arenas(np.arange(n), pos, size, kinds)
    singles = [KinematicBackend(1, k) for _ in range(n)]
    for i, s in enumerate(singles):
        s.reset_arenas(np.arange(1), pos[i : i + 1], size[i : i + 1], kinds[i : i + 1])
    grew = held = 0
    for t in range(steps):
        batch.step(actions[t])
        for i, s in enumerate(singles):
            s.step(actions[t, i : i + 1])
            assert np.array_equal(s.obj_pos[0], batch.obj_pos[i]) and np.array_equal(s.obj_size[0], batch.obj_size[i])
            assert s.held[0] == batch.held[i]
        held += int((batch.held >= 0).sum())
    grew = int((batch.obj_size > size + 1e-9).sum())
    assert held > 0 and grew > 0  # the comparison exercised grasps and growth


def test_partial_reset_leaves_other_arenas_alone():
    b = KinematicBackend(3, 3)
    pos = np.tile(np.array([[0.05, 0.0], [0.6, 0.6], [-0.6, -0.6]]), (3, 1, 1))
    b.reset_arenas(np.arange(3), pos, np.full((3, 3), 0.25), np.full((3, 3), int(A)))
    b.step(np.tile([0.5, 0.0, 1.0], (3, 1)))
    assert b.held.tolist() == [0, 0, 0]
    b.reset_arenas(np.array([1]), pos[:1], np.full((1, 3), 0.25), np.full((1, 3), int(A)))
    assert b.held.tolist() == [0, -1, 0] and b.agent_pos[1].tolist() == [0.0, 0.0]
    assert b.agent_pos[0].tolist() == [0.075, 0.0]


class SlotBySlot:
    """One arena stepped object by object in slot order, as the original's step loop does (the rule, plainly)."""

    def __init__(self, kinds, pos, size):
        self.kinds = [int(c) for c in kinds]
        self.pos = [complex(x, y) for x, y in pos]
        self.size = [float(v) for v in size]
        self.limit = [max(v, GROWTH_CAP) for v in self.size]
        self.agent, self.held = 0j, -1
        self.events: list[str] = []  # "lower" / "higher": a living object grew while a supply in that slot was held

    def step(self, action):
        x = min(max(self.agent.real + action[0] * 0.15, -1.2), 1.2)
        y = min(max(self.agent.imag + action[1] * 0.15, -1.2), 1.2)
        self.agent, closed = complex(x, y), action[2] > 0
        for i, kind in enumerate(self.kinds):
            for j, other in enumerate(self.kinds):  # growth against every supply as it is at this moment
                if j == i or not GROWS_WITH[kind, other]:
                    continue
                if abs(np.complex128(self.pos[j] - self.pos[i])) < (self.size[i] + self.size[j]) / 2:
                    self.size[i] = min(self.size[i] + GROWTH_STEP, self.limit[i])
                    if self.held == j:
                        self.events.append("lower" if j < i else "higher")
            if abs(np.complex128(self.pos[i] - self.agent)) < (self.size[i] + 0.05) / 2:  # grasp / release
                if self.held == i and not closed:
                    self.held = -1
                elif self.held < 0 and closed:
                    self.held = i
            if self.held == i:
                self.pos[i] = self.agent


def compare_with_slot_by_slot(seed: int, arenas: int, steps: int) -> list[str]:
    """Run the batched backend and the slot-by-slot reference on crowded random scenes; assert they agree exactly
    at every step; return the reference's growth events."""
    rng = np.random.default_rng(seed)
    kinds = rng.choice([A, P, FOOD, W, F], p=[0.3, 0.2, 0.2, 0.2, 0.1], size=(arenas, 3))
    pos = rng.uniform(-0.4, 0.4, size=(arenas, 3, 2))
    size = rng.uniform(0.2, 0.3, size=(arenas, 3))
    batch = KinematicBackend(arenas, 3)
    batch.reset_arenas(np.arange(arenas), pos, size, kinds)
    refs = [SlotBySlot(kinds[n], pos[n], size[n]) for n in range(arenas)]
    for _ in range(steps):
        actions = rng.uniform(-1, 1, size=(arenas, 3))
        actions[:, :2] *= rng.uniform(0, 1, size=(arenas, 1)) < 0.7  # stand still 30% of the time
        actions[:, 2] += 0.5  # the gripper mostly closed
        actions = np.clip(actions, -1, 1)
        batch.step(actions)
        for n, ref in enumerate(refs):
            ref.step(actions[n])
            assert batch.held[n] == ref.held
            assert batch.obj_size[n].tolist() == ref.size
            assert (batch.obj_pos[n, :, 0] + 1j * batch.obj_pos[n, :, 1]).tolist() == ref.pos
            assert complex(*batch.agent_pos[n]) == ref.agent
    return [e for ref in refs for e in ref.events]


def test_batched_matches_slot_by_slot_reference_with_held_supplies_in_both_orders():
    events = compare_with_slot_by_slot(seed=0, arenas=64, steps=60)
    assert events.count("lower") > 5 and events.count("higher") > 5  # both orders were exercised


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_batched_matches_slot_by_slot_reference_on_random_episodes(seed):
    compare_with_slot_by_slot(seed, arenas=6, steps=40)
