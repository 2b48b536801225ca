"""Goal memory and sampler: random start, sampling probabilities before/after the onset, imagination schedule,
re-flagging imagined goals as known, checkpoints."""

import json

import numpy as np
import pytest

from imagine_phys.agent.goals import EARLY_IMAGINATION, GoalConfig, GoalMemory, GoalSampler

KNOWN = ["Go top", "Go left", "Grasp red cat", "Grasp any animal"]


class RecordingImaginer:
    """Imagines 'Grow <words after the verb>' for every Grasp goal; records its calls."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, ...]] = []

    def __call__(self, known):
        self.calls.append(tuple(known))
        return [g.replace("Grasp", "Grow") for g in known if g.startswith("Grasp")] + ["Go top"]


def test_random_goal_start_before_anything_is_known() -> None:
    memory, sampler = GoalMemory(), GoalSampler(seed=0)
    draw = sampler.sample(memory, 2000, episode=0)
    assert draw.goals == (None,) * 2000 and not draw.imagined.any()
    assert draw.random_embeddings.shape == (2000, 100) and draw.random_embeddings.dtype == np.float32
    assert abs(draw.random_embeddings.mean()) < 0.01
    assert draw.random_embeddings.std() == pytest.approx(1.0, abs=0.01)
    memory.observe(["Go top"], episode=3)
    draw = sampler.sample(memory, 10, episode=4)
    assert draw.goals == ("Go top",) * 10 and not draw.random_embeddings.any()


def test_uniform_over_known_goals_without_imagination() -> None:
    memory, sampler = GoalMemory(), GoalSampler(seed=1)
    assert memory.observe(KNOWN, episode=5) == KNOWN
    assert memory.observe(["Go top", "Go right"], episode=9) == ["Go right"]
    assert memory.discovered_at == {**dict.fromkeys(KNOWN, 5), "Go right": 9}
    goals = sampler.sample(memory, 50_000, episode=10_000).goals
    freq = {g: goals.count(g) / len(goals) for g in memory.known}
    assert set(freq) == set(goals)
    for f in freq.values():
        assert f == pytest.approx(1 / 5, abs=0.01)


def test_imagined_goals_half_the_time_after_the_onset() -> None:
    imaginer = RecordingImaginer()
    config = GoalConfig(imagination_from_epoch=2, episodes_per_epoch=100)
    memory, sampler = GoalMemory(config, imaginer), GoalSampler(config, seed=2)
    memory.observe(KNOWN, episode=1)
    assert memory.update_imagination(episode=199) == [] and imaginer.calls == []  # before the onset
    before = sampler.sample(memory, 1000, episode=199)
    assert not before.imagined.any()
    assert memory.update_imagination(episode=200) == ["Grow red cat", "Grow any animal"]  # known 'Go top' filtered
    assert imaginer.calls == [tuple(KNOWN)]
    assert memory.imagined_at == {"Grow red cat": 200, "Grow any animal": 200}
    draw = sampler.sample(memory, 40_000, episode=200)
    goals = np.asarray(draw.goals)
    assert draw.imagined.mean() == pytest.approx(0.5, abs=0.01)
    assert set(goals[draw.imagined]) == set(memory.imagined)
    assert set(goals[~draw.imagined]) == set(KNOWN)
    for g in memory.imagined:
        assert np.mean(goals == g) == pytest.approx(0.25, abs=0.01)
    for g in KNOWN:
        assert np.mean(goals == g) == pytest.approx(0.5 / 4, abs=0.01)


def test_imaginer_reruns_only_when_known_grows_and_imagined_goals_become_known() -> None:
    imaginer = RecordingImaginer()
    memory = GoalMemory(GoalConfig(imagination_from_epoch=0), imaginer)
    memory.observe(["Grasp red cat"], episode=0)
    assert memory.update_imagination(episode=1) == ["Grow red cat", "Go top"]
    assert memory.update_imagination(episode=2) == [] and len(imaginer.calls) == 1  # nothing new known
    memory.observe(["Grow red cat", "Grasp blue dog"], episode=7)  # the partner says an imagined goal
    assert memory.is_known("Grow red cat") and "Grow red cat" not in memory.imagined
    assert memory.update_imagination(episode=8) == ["Grow blue dog"]
    assert imaginer.calls[-1] == ("Grasp red cat", "Grow red cat", "Grasp blue dog")  # discovery order
    assert memory.imagined == ("Grow blue dog", "Go top")
    assert memory.imagined_at == {"Grow red cat": 1, "Go top": 1, "Grow blue dog": 8}  # kept after becoming known
    sampler = GoalSampler(GoalConfig(imagination_from_epoch=0), seed=0)
    goals = sampler.sample(memory, 2000, episode=9).goals
    assert "Grow red cat" in goals and "Grow blue dog" in goals


def test_never_onset_and_configuration_errors() -> None:
    memory = GoalMemory(GoalConfig(), RecordingImaginer())
    memory.observe(KNOWN, episode=0)
    assert memory.update_imagination(episode=10**6) == [] and memory.imagined == ()
    with pytest.raises(ValueError, match="imaginer"):
        GoalMemory(EARLY_IMAGINATION)
    assert EARLY_IMAGINATION.imagination_from_epoch == 10
    assert not GoalMemory(EARLY_IMAGINATION, RecordingImaginer()).imagination_active(5999)
    assert GoalMemory(EARLY_IMAGINATION, RecordingImaginer()).imagination_active(6000)


def test_state_round_trip_through_json() -> None:
    config = GoalConfig(imagination_from_epoch=0)
    memory, sampler = GoalMemory(config, RecordingImaginer()), GoalSampler(config, seed=5)
    memory.observe(KNOWN, episode=3)
    memory.update_imagination(episode=4)
    sampler.sample(memory, 17, episode=5)
    state = json.loads(json.dumps({"memory": memory.state_dict(), "sampler": sampler.state_dict()}))
    memory2, sampler2 = GoalMemory(config, RecordingImaginer()), GoalSampler(config, seed=99)
    memory2.load_state_dict(state["memory"])
    sampler2.load_state_dict(state["sampler"])
    assert memory2.known == memory.known and memory2.imagined == memory.imagined
    assert memory2.discovered_at == memory.discovered_at and memory2.imagined_at == memory.imagined_at
    assert memory2.update_imagination(episode=6) == []  # remembers that it already imagined for these goals
    a, b = sampler.sample(memory, 100, episode=6), sampler2.sample(memory2, 100, episode=6)
    assert a.goals == b.goals and np.array_equal(a.imagined, b.imagined)
