"""Reward memory (FIFO, labels), per-goal examples with implicit negatives, balanced batches, F1 metrics."""

import io
import pickle

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from imagine_phys.reward.memory import GoalExamples, RewardMemory, build_batch
from imagine_phys.reward.metrics import macro_f1, per_goal_f1


def states(n: int, start: int = 0) -> np.ndarray:
    return np.tile(np.arange(start, start + n, dtype=np.float32)[:, None], (1, 240))


def test_fifo_keeps_the_newest_states_and_their_labels() -> None:
    memory = RewardMemory(capacity=5)
    memory.add(states(3), [["Go top"], [], ["Go top", "Go left"]])
    memory.add(states(4, start=3), [["Go left"], [], [], ["Grasp red cat"]])
    assert len(memory) == 5 and memory.total_added == 7
    order = memory.order()
    assert memory.states[order, 0].tolist() == [2, 3, 4, 5, 6]
    labels = memory.labels(["Go top", "Go left", "Grasp red cat", "Go right"])
    assert labels.tolist() == [
        [True, True, False, False],
        [False, True, False, False],
        [False, False, False, False],
        [False, False, False, False],
        [False, False, True, False],
    ]
    memory.add(states(9, start=10), [[f"Go {k}"] for k in range(9)])  # more than capacity at once
    assert memory.states[memory.order(), 0].tolist() == [14, 15, 16, 17, 18]
    assert memory.labels(["Go 4", "Go 8", "Go top"])[[0, 4]].tolist() == [[True, False, False], [False, True, False]]


def test_many_goals_grow_the_label_table() -> None:
    memory = RewardMemory(capacity=50)
    goals = [f"goal {k}" for k in range(40)]
    memory.add(states(40), [[g] for g in goals])
    assert np.array_equal(memory.labels(goals), np.eye(40, dtype=bool))
    assert memory.goals == tuple(goals)


def test_rejects_mismatched_inputs() -> None:
    memory = RewardMemory(capacity=5)
    with pytest.raises(ValueError, match="description lists"):
        memory.add(states(2), [[]])
    with pytest.raises(ValueError, match="shape"):
        memory.add(np.zeros((2, 10)), [[], []])



def _saved_and_loaded(memory: RewardMemory) -> tuple[RewardMemory, int]:
    buffer = io.BytesIO()
    torch.save(memory.state_dict(), buffer)
    restored = RewardMemory(capacity=memory.capacity)
    restored.load_state_dict(torch.load(io.BytesIO(buffer.getvalue()), weights_only=False))
    return restored, buffer.tell()


def test_checkpoint_restores_states_and_labels_bit_for_bit_and_stores_only_filled_slots() -> None:
    rng = np.random.default_rng(0)
    memory = RewardMemory(capacity=1000)
    goals = [f"goal {k}" for k in range(20)]  # more than the 16 initial label columns
    memory.add(rng.normal(size=(30, 240)).astype(np.float32), [list(rng.choice(goals, 2)) for _ in range(30)])
    memory.states[3, 7] = np.nan
    restored, size = _saved_and_loaded(memory)
    # The first format pickled the whole object: every slot, filled or not (1000 × 240 float32 = 960 KB).
    assert size < 30 * 240 * 4 + 50_000 < len(pickle.dumps(memory, protocol=2))
    np.testing.assert_array_equal(restored.states.view(np.uint32), memory.states.view(np.uint32))
    np.testing.assert_array_equal(restored._said, memory._said)
    assert restored.goals == memory.goals and len(restored) == 30 and restored.total_added == 30
    np.testing.assert_array_equal(restored.labels([*goals, "unseen"]), memory.labels([*goals, "unseen"]))
    # A wrapped FIFO keeps its order and goes on from the same slot.
    small = RewardMemory(capacity=5)
    small.add(states(7), [["a"], [], ["b"], ["a", "c"], [], ["c"], ["b"]])
    restored, _ = _saved_and_loaded(small)
    np.testing.assert_array_equal(restored.order(), small.order())
    for m in (small, restored):
        m.add(states(2, start=7), [["d"], []])
    np.testing.assert_array_equal(restored.states, small.states)
    assert restored.labels(["a", "b", "c", "d"]).tolist() == small.labels(["a", "b", "c", "d"]).tolist()
    with pytest.raises(ValueError, match="mismatch"):
        RewardMemory(capacity=6).load_state_dict(small.state_dict())
    empty, _ = _saved_and_loaded(RewardMemory(capacity=4))
    assert len(empty) == 0 and empty.goals == () and not empty._said.any()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 60), st.integers(1, 6))
def test_sampled_examples_have_the_requested_label_and_cover_all(seed: int, n: int, g: int) -> None:
    rng = np.random.default_rng(seed)
    labels = rng.random((n, g)) < rng.random(g)
    slots = rng.permutation(1000)[:n]
    examples = GoalExamples.from_labels(labels, slots)
    assert examples.num_positive.tolist() == labels.sum(0).tolist()
    for goal in range(g):
        for positive in (True, False):
            expected = set(np.flatnonzero(labels[:, goal] == positive))
            if not expected:
                with pytest.raises(ValueError):
                    examples.sample(np.array([goal]), np.array([positive]), rng)
                continue
            got = examples.sample(np.full(400, goal), np.full(400, positive), rng)
            assert set(got) <= expected
            if len(expected) <= 10:
                assert set(got) == expected  # 400 draws cover ≤ 10 items with overwhelming probability


def test_batch_has_every_goal_and_about_20_percent_positives() -> None:
    rng = np.random.default_rng(0)
    n, g = 2000, 150
    labels = rng.random((n, g)) < 0.1
    labels[:, 7] = False  # a goal without any positive
    examples = GoalExamples.from_labels(labels, np.arange(n) + 10)
    fractions = []
    for _ in range(20):
        batch = build_batch(examples, rng, batch_goals=512, positive_ratio=0.2)
        assert len(batch.slots) == 512
        assert set(batch.goal_ids.tolist()) == set(range(g))
        assert np.all(labels[batch.slots - 10, batch.goal_ids] == batch.labels.astype(bool))
        assert not batch.labels[batch.goal_ids == 7].any()
        fractions.append(batch.labels.mean())
    assert 0.18 < np.mean(fractions) < 0.22


def test_more_goals_than_slots_still_covers_every_goal() -> None:
    rng = np.random.default_rng(1)
    labels = rng.random((100, 40)) < 0.5
    labels[:, 3] = True  # a goal with no negative gets positives only
    batch = build_batch(GoalExamples.from_labels(labels, np.arange(100)), rng, batch_goals=16)
    assert sorted(batch.goal_ids.tolist()) == list(range(40))
    assert batch.labels[batch.goal_ids == 3].all()


def test_per_goal_f1_against_hand_counts() -> None:
    label = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=bool)
    pred = np.array([[1, 0, 0, 1], [0, 1, 0, 0], [1, 1, 0, 0], [0, 0, 0, 1]], dtype=bool)
    f1 = per_goal_f1(pred, label)
    # goal 0: TP 1, FP 1, FN 1 → 0.5; goal 1: TP 2 → 1; goal 2: undefined; goal 3: TP 1, FP 1 → 2/3
    np.testing.assert_allclose(f1[[0, 1, 3]], [0.5, 1.0, 2 / 3])
    assert np.isnan(f1[2])
    assert macro_f1(pred, label) == pytest.approx((0.5 + 1 + 2 / 3) / 3)
    assert per_goal_f1(np.ones((2, 1), bool), np.zeros((2, 1), bool)).tolist() == [0.0]
    assert np.isnan(macro_f1(np.zeros((2, 1), bool), np.zeros((2, 1), bool)))
    with pytest.raises(ValueError):
        per_goal_f1(pred, label[:, :2])
