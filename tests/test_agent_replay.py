"""Episode replay: per-goal index, later goals, FIFO overwrite, stratified sampling, checkpoints."""

import copy
import io

import numpy as np
import pytest
import torch

from imagine_phys.agent.replay import EpisodeReplay, ReplayConfig

T = 50


def episodes(first_id: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Episodes whose states carry (episode id, t) in columns 0 and 1 and whose actions carry (id, t, 0)."""
    obs = np.zeros((n, T + 1, 240), dtype=np.float32)
    obs[:, :, 0] = np.arange(first_id, first_id + n)[:, None]
    obs[:, :, 1] = np.arange(T + 1)[None, :]
    actions = np.zeros((n, T, 3), dtype=np.float32)
    actions[:, :, 0] = obs[:, :T, 0]
    actions[:, :, 1] = obs[:, :T, 1]
    return obs, actions


def test_index_lists_each_episode_under_its_goals() -> None:
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=10))
    ids = replay.add_episodes(*episodes(0, 3), [["Go top", "Grasp red cat"], ["Go top"], []])
    assert ids.tolist() == [0, 1, 2]
    assert len(replay) == 3 and replay.num_transitions == 150
    assert replay.episodes_of("Go top").tolist() == [0, 1]
    assert replay.episodes_of("Grasp red cat").tolist() == [0]
    assert replay.episodes_of("Go left").tolist() == []
    assert replay.goal_counts() == {"Go top": 2, "Grasp red cat": 1}
    # Goals added later (e.g. imagined goals judged reached), duplicates ignored.
    assert replay.add_goals([1, 2], ["Grow any plant", "Go top"]) == 3
    assert replay.goals_of(1) == ["Go top", "Grow any plant"]
    assert replay.add_goals([0, 2], [["Go left"], ["Go left", "Go right"]]) == 3
    assert replay.episodes_of("Go left").tolist() == [0, 2]
    np.testing.assert_array_equal(replay.final_obs([2, 0])[:, :2], [[2, T], [0, T]])


def test_overwrite_drops_index_entries() -> None:
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=4))
    replay.add_episodes(*episodes(0, 4), [["a", "b"], ["a"], ["b"], ["c"]])
    replay.add_episodes(*episodes(4, 2), [["c"], ["d"]])  # overwrites episodes 0 and 1
    assert len(replay) == 4 and replay.episodes_inserted == 6
    assert replay.stored_episode_ids().tolist() == [2, 3, 4, 5]
    assert replay.goal_counts() == {"b": 1, "c": 2, "d": 1}
    assert replay.episodes_of("a").tolist() == []
    assert replay.episodes_of("c").tolist() == [3, 4]
    with pytest.raises(KeyError):
        replay.goals_of(0)
    assert replay.add_goals([0, 5], ["e"]) == 1  # episode 0 is gone: skipped
    goal_ids = replay.sample(2000, np.random.default_rng(0)).goal_ids
    names = {replay.goal_names[g] for g in goal_ids}
    assert names == {"b", "c", "d", "e"}  # "a" has no episodes left
    # Many wraps around the ring keep the index consistent with the stored episodes.
    rng = np.random.default_rng(1)
    for first in range(6, 60, 3):
        replay.add_episodes(
            *episodes(first, 3), [[str(g) for g in rng.choice(list("abcdef"), size=2)] for _ in range(3)]
        )
    stored = set(replay.stored_episode_ids().tolist())
    assert stored == set(range(56, 60))
    total = 0
    for goal in replay.goal_names:
        members = replay.episodes_of(goal).tolist()
        assert set(members) <= stored
        total += len(members)
    assert total == sum(len(replay.goals_of(e)) for e in stored)


def test_sampling_is_uniform_over_goals_then_episodes() -> None:
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=100))
    # Goal "common" indexes 90 episodes, "rare" one episode, "mid" 9 episodes.
    goals = [["common"]] * 90 + [["rare"]] + [["mid", "common"]] * 9
    replay.add_episodes(*episodes(0, 100), goals)
    rng = np.random.default_rng(0)
    n = 30_000
    sample = replay.sample(n, rng)
    names = np.asarray(replay.goal_names)[sample.goal_ids]
    for goal in ("common", "rare", "mid"):
        assert np.mean(names == goal) == pytest.approx(1 / 3, abs=0.015)
    # Within a goal, episodes are uniform: "mid" draws spread over its 9 episodes.
    mid_eps = sample.episode_ids[names == "mid"]
    assert set(mid_eps.tolist()) == set(range(91, 100))
    counts = np.bincount(mid_eps - 91, minlength=9)
    assert counts.min() > 0.8 * counts.mean()
    assert (sample.episode_ids[names == "rare"] == 90).all()
    # t uniform in 0..49, and each transition is (s_t, a_t, s_{t+1}) of the episode it names.
    assert sample.t.min() == 0 and sample.t.max() == T - 1
    assert np.bincount(sample.t, minlength=T).min() > 0.8 * n / T
    np.testing.assert_array_equal(sample.obs[:, 0], sample.episode_ids)
    np.testing.assert_array_equal(sample.obs[:, 1], sample.t)
    np.testing.assert_array_equal(sample.next_obs[:, 1], sample.t + 1)
    np.testing.assert_array_equal(sample.action[:, :2], sample.obs[:, :2])
    assert sample.obs.shape == (n, 240) and sample.action.shape == (n, 3)


def test_draw_probabilities_are_what_sampling_draws() -> None:
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=60))
    goals = [["common"]] * 90 + [["rare"]] + [["mid", "common"]] * 9  # the ring keeps the last 60
    replay.add_episodes(*episodes(0, 50), goals[:50])
    replay.add_episodes(*episodes(50, 50), goals[50:])
    stored = replay.stored_episode_ids()
    p = replay.draw_probabilities(stored)
    assert p.sum() == pytest.approx(1.0)
    # 3 goals: "rare" (one episode) gets 1/3, each "mid" episode 1/27 + its share of "common"'s 1/3 over 59.
    assert p[stored == 90][0] == pytest.approx(1 / 3)
    assert p[stored == 95][0] == pytest.approx(1 / 27 + 1 / (3 * 59))
    assert p[stored == 50][0] == pytest.approx(1 / (3 * 59))
    n = 60_000
    drawn = np.bincount(replay.sample(n, np.random.default_rng(3)).episode_ids - 40, minlength=60) / n
    np.testing.assert_allclose(drawn, p, atol=0.01)
    replay.add_episodes(*episodes(100, 1), [["new"]])  # the index changed: the probabilities follow
    assert replay.draw_probabilities(np.array([100]))[0] == pytest.approx(1 / 4)


def test_sampling_needs_an_indexed_goal_and_is_seeded() -> None:
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=8))
    with pytest.raises(ValueError, match="nothing to sample"):
        replay.sample(4, np.random.default_rng(0))
    replay.add_episodes(*episodes(0, 5), [["x"], ["y"], ["x", "z"], [], ["y"]])
    a = replay.sample(256, np.random.default_rng(3))
    b = replay.sample(256, np.random.default_rng(3))
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)
    assert 3 not in a.episode_ids  # an episode with no goal is stored but never drawn


def test_input_validation() -> None:
    replay = EpisodeReplay(ReplayConfig(capacity_episodes=2))
    obs, actions = episodes(0, 3)
    with pytest.raises(ValueError, match="at once"):
        replay.add_episodes(obs, actions, [[], [], []])
    with pytest.raises(ValueError, match="one goal list"):
        replay.add_episodes(obs[:2], actions[:2], [[]])
    with pytest.raises(ValueError, match="expected obs"):
        replay.add_episodes(obs[:2, :T], actions[:2], [[], []])


def test_state_round_trip_resumes_sampling_exactly() -> None:
    config = ReplayConfig(capacity_episodes=6)
    replay = EpisodeReplay(config)
    replay.add_episodes(*episodes(0, 5), [["a"], ["b", "a"], ["c"], ["a", "c"], ["b"]])
    replay.add_episodes(*episodes(5, 4), [["d"], ["a"], ["b"], ["c"]])
    state = copy.deepcopy(replay.state_dict())
    restored = EpisodeReplay(config)
    restored.load_state_dict(state)
    for u, v in zip(
        replay.sample(300, np.random.default_rng(7)), restored.sample(300, np.random.default_rng(7)), strict=True
    ):
        np.testing.assert_array_equal(u, v)
    assert restored.goal_counts() == replay.goal_counts()
    ids = restored.add_episodes(*episodes(9, 1), [["e"]])
    assert ids.tolist() == [9] and restored.stored_episode_ids().tolist() == [4, 5, 6, 7, 8, 9]
    with pytest.raises(ValueError, match="mismatch"):
        EpisodeReplay(ReplayConfig(capacity_episodes=7)).load_state_dict(state)


def kinematic_episodes(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n episodes of the kinematic vector env under random actions (the states a real replay holds)."""
    from imagine_phys.training.evaluation import make_vector_env

    env = make_vector_env("kinematic", n)
    rng = np.random.default_rng(seed)
    obs = np.empty((n, T + 1, 240), dtype=np.float32)
    actions = rng.uniform(-1, 1, size=(n, T, 3)).astype(np.float32)
    obs[:, 0], _ = env.reset(seed=seed)
    for t in range(T):
        step_obs, _, _, _, info = env.step(actions[:, t])
        obs[:, t + 1] = info["final_obs"] if t == T - 1 else step_obs
    env.close()
    return obs, actions


def saved(state: object) -> bytes:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    return buffer.getvalue()


def test_checkpoint_restores_every_array_bit_for_bit_and_is_small() -> None:
    config = ReplayConfig(capacity_episodes=40)
    replay = EpisodeReplay(config)
    obs, actions = kinematic_episodes(48, seed=3)
    obs[5, 10, 200] = np.nan  # not the env's layout: must still come back exactly
    goals = [[f"g{i % 5}", f"h{i % 3}"][: 1 + i % 2] for i in range(48)]
    replay.add_episodes(obs[:24], actions[:24], goals[:24])
    replay.add_episodes(obs[24:], actions[24:], goals[24:])  # wraps: slots 0..7 now hold episodes 40..47
    replay.add_goals([41, 30], [["late"], ["late", "g0"]])
    data = saved(replay.state_dict())
    restored = EpisodeReplay(config)
    restored.load_state_dict(torch.load(io.BytesIO(data), weights_only=False))
    np.testing.assert_array_equal(restored.obs.view(np.uint32), replay.obs.view(np.uint32))
    np.testing.assert_array_equal(restored.actions.view(np.uint32), replay.actions.view(np.uint32))
    np.testing.assert_array_equal(restored.stored_episode_ids(), replay.stored_episode_ids())
    assert restored.goal_names == replay.goal_names and restored.goal_counts() == replay.goal_counts()
    for episode in replay.stored_episode_ids():
        assert restored.goals_of(int(episode)) == replay.goals_of(int(episode))
    for u, v in zip(restored.sample(500, np.random.default_rng(1)), replay.sample(500, np.random.default_rng(1)),
                    strict=True):
        np.testing.assert_array_equal(u, v)
    # The first format pickled (T+1) × 240 float32 per episode as numpy arrays: > 48 KB per episode.
    used = np.flatnonzero(replay._episode_at >= 0)
    old = saved({"obs": replay.obs[used].copy(), "actions": replay.actions[used].copy()})
    per_episode_kb, old_per_episode_kb = len(data) / 40 / 1e3, len(old) / 40 / 1e3
    assert old_per_episode_kb > 48 > 12 > per_episode_kb, (old_per_episode_kb, per_episode_kb)


def test_checkpoint_of_the_first_format_still_loads() -> None:
    config = ReplayConfig(capacity_episodes=6)
    replay = EpisodeReplay(config)
    replay.add_episodes(*episodes(0, 5), [["a"], ["b", "a"], ["c"], [], ["a"]])
    replay.add_episodes(*episodes(5, 3), [["b"], ["c"], ["a", "c"]])
    used = np.flatnonzero(replay._episode_at >= 0)
    first_format = {
        "config": config, "inserted": replay.episodes_inserted, "slots": used, "obs": replay.obs[used].copy(),
        "actions": replay.actions[used].copy(), "episode_at": replay._episode_at[used].copy(),
        "slot_goals": [list(replay._slot_goals[s]) for s in used], "goal_names": list(replay.goal_names),
        "members": [m[:c].copy() for m, c in zip(replay._members, replay._count, strict=True)],
    }
    restored = EpisodeReplay(config)
    restored.load_state_dict(first_format)
    np.testing.assert_array_equal(restored.obs, replay.obs)
    assert restored.goal_counts() == replay.goal_counts()
    for u, v in zip(restored.sample(100, np.random.default_rng(2)), replay.sample(100, np.random.default_rng(2)),
                    strict=True):
        np.testing.assert_array_equal(u, v)
