"""The judgement cache: relabelled batches are the same with and without it, stale rows are never read, and it
saves reward calls when transitions are sampled again."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from test_agent_her import KNOWN, dot_paired, dot_reward, make_replay, predicate, table

from imagine_phys.agent.her import HERConfig, LearnedRewardScorer, PredicateOracleScorer, relabel
from imagine_phys.agent.judgement_cache import JudgementCache

GOALS = ["a", "b", "c", "d"]


def counting_judge(calls: list[int], offset: float = 0.0):
    """Judge state column 0 (+ offset) > goal index: a deterministic stand-in for the reward."""

    def judge(states: torch.Tensor, goals) -> np.ndarray:
        calls.append(states.shape[0] * len(goals))
        index = np.array([GOALS.index(g) for g in goals], dtype=np.float32)
        return (states[:, :1].numpy() + offset) > index[None, :]

    return judge


def never_reached(calls: list[int]):
    """A judge that counts the goals asked per call and says no to all."""

    def judge(states: torch.Tensor, goals) -> np.ndarray:
        calls.append(len(goals))
        return np.zeros((states.shape[0], len(goals)), dtype=bool)

    return judge


def states_for(episodes: np.ndarray, steps: np.ndarray) -> torch.Tensor:
    """State = (episode + step) mod 5 in column 0, so judgements differ across keys."""
    values = ((episodes + steps) % 5).astype(np.float32)
    return torch.from_numpy(np.repeat(values[:, None], 240, axis=1))


def test_rows_are_judged_once_and_read_back() -> None:
    cache, calls = JudgementCache(capacity_episodes=8, steps=50), []
    episodes, steps = np.array([0, 1, 2, 0]), np.array([3, 3, 3, 3])  # the last key repeats the first
    first = cache.judge(episodes, steps, states_for(episodes, steps), ["a", "c"], counting_judge(calls))
    expected = counting_judge([])(states_for(episodes, steps), ["a", "c"])
    assert (first == expected).all()
    assert sum(calls) == 3 * 2 and len(cache) == 3  # three distinct keys, judged once each
    again = cache.judge(episodes, steps, states_for(episodes, steps), ["c", "a"], counting_judge(calls))
    assert (again == expected[:, ::-1]).all() and sum(calls) == 6  # read back, in the asked order


def test_a_new_goal_completes_the_rows_that_ask_for_it() -> None:
    cache, calls = JudgementCache(capacity_episodes=8, steps=50), []
    episodes, steps = np.array([0, 1]), np.array([0, 0])
    cache.judge(episodes, steps, states_for(episodes, steps), ["a"], counting_judge(calls))
    out = cache.judge(episodes, steps, states_for(episodes, steps), ["a", "d"], counting_judge(calls))
    assert (out == counting_judge([])(states_for(episodes, steps), ["a", "d"])).all()
    assert calls == [2, 4]  # both rows judged again on the asked goals (1 pair spent < the 2 goals known)


def test_a_row_is_judged_on_every_goal_once_it_has_cost_that_much() -> None:
    """Break-even: a row is rented (asked goals) until it has cost the goals' count, then bought (every goal), so a
    row never costs more than twice the best choice in hindsight (plus one rent), however often it is sampled."""
    many = [f"g{i}" for i in range(40)]
    for samples in (1, 3, 4, 5, 30):
        cache, calls, rng = JudgementCache(capacity_episodes=2, steps=50), [], np.random.default_rng(samples)
        cache._columns_for(many)  # the cache knows 40 goals; each sample asks for 10 of them
        state = states_for(np.array([0]), np.array([0]))

        for _ in range(samples):
            asked = list(rng.choice(many, size=10, replace=False))
            assert not cache.judge(np.array([0]), np.array([0]), state, asked, never_reached(calls)).any()
        best = min(10 * samples, 40)
        assert sum(calls) <= 2 * best + 10
        assert calls == ([10] * min(samples, 4) + ([40] if samples > 4 else []))  # rented 4 times, then bought


def test_a_reused_slot_or_a_clear_never_returns_old_judgements() -> None:
    cache, calls = JudgementCache(capacity_episodes=2, steps=50), []
    old = cache.judge(np.array([0]), np.array([1]), states_for(np.array([0]), np.array([1])), GOALS,
                      counting_judge(calls))
    # episode 2 overwrote episode 0's slot in a ring of 2: its rows must be judged anew
    new = cache.judge(np.array([2]), np.array([1]), states_for(np.array([2]), np.array([1])), GOALS,
                      counting_judge(calls))
    assert len(calls) == 2 and not (old == new).all()
    cache.clear()
    shifted = cache.judge(np.array([2]), np.array([1]), states_for(np.array([2]), np.array([1])), GOALS,
                          counting_judge(calls, offset=10.0))  # the reward changed: everything reached now
    assert len(calls) == 3 and shifted.all()


def test_a_row_expected_to_be_asked_often_is_judged_on_every_goal_at_once() -> None:
    many = [f"g{i}" for i in range(40)]
    cache, calls = JudgementCache(capacity_episodes=4, steps=50), []
    cache._columns_for(many)
    episodes, steps = np.array([0, 1]), np.array([0, 0])
    # 10 goals asked: row 0 is expected 4 times (40 pairs: buy), row 1 3.9 times (rent)
    cache.judge(episodes, steps, states_for(episodes, steps), many[:10], never_reached(calls), np.array([4.0, 3.9]))
    assert sorted(calls) == [10, 40]
    calls.clear()
    cache.judge(episodes, steps, states_for(episodes, steps), many[10:20], never_reached(calls), np.array([3.0, 2.9]))
    assert calls == [10]  # row 0 is read back; row 1, rented again
    assert (cache.judge(np.array([0]), np.array([0]), states_for(np.array([0]), np.array([0])), many[30:],
                        counting_judge(calls)) == np.zeros((1, 10), dtype=bool)).all() and calls == [10]


def run_relabel(replay, scorer, embed, *, cache, seed, config, known=KNOWN):
    rng = np.random.default_rng(seed)
    sample = replay.sample(256, rng)
    return relabel(sample, replay.goal_names, scorer=scorer, embed=embed, known=known, rng=rng, config=config,
                   cache=cache)


def test_relabelled_batches_are_the_same_with_the_cache() -> None:
    replay = make_replay(n=6, goals=[["neg 0", "pos 0", "late"]] * 6)  # few episodes: samples repeat
    embed = table(KNOWN)
    learned = LearnedRewardScorer(reward_fn=dot_reward, paired_fn=dot_paired)
    for scorer in (learned, PredicateOracleScorer(predicate)):
        for config in (HERConfig(), HERConfig(relabel_every_row=True)):
            cache = JudgementCache(capacity_episodes=6, steps=50)
            for seed in range(8):
                plain_batch, plain_info = run_relabel(replay, scorer, embed, cache=None, seed=seed, config=config)
                batch, info = run_relabel(replay, scorer, embed, cache=cache, seed=seed, config=config)
                assert (info.goals == plain_info.goals).all() and (info.positive == plain_info.positive).all()
                assert torch.equal(batch.reward, plain_batch.reward)
                assert torch.equal(batch.goal_emb, plain_batch.goal_emb)
            # 6 episodes × 50 steps = 300 distinct transitions at most, asked 4 × ~128-256 × 50 pairs
            assert cache.judged_pairs < cache.looked_up_pairs / 2


def test_the_training_loop_clears_the_cache_when_the_reward_changes() -> None:
    from test_training_schedule import schedule

    from imagine_phys.training.loop import Trainer

    config = schedule(first_reward_update=24, reward_update_every=24, policy_updates_wait_for_reward=False)
    trainer = Trainer(replace(config, her=replace(config.her, cache_judgements=True)))
    try:
        trainer.collect_cycle()
        trainer.update_policy()
        assert trainer.judgements is not None and len(trainer.judgements) > 0
        trainer.collect_cycle()
        trainer.maybe_update_reward()
        assert trainer.reward_updates == 1 and len(trainer.judgements) == 0
    finally:
        trainer.close()


def test_a_trained_run_updates_identically_with_and_without_the_cache(tmp_path) -> None:
    """bench_relabel's two variants from one checkpoint: the same losses, fewer reward pairs with the cache."""
    from script_loader import load_script
    from test_training_schedule import schedule

    from imagine_phys.training.runner import train

    bench = load_script("bench_relabel")
    train(schedule(epochs=1, reward="learned"), tmp_path / "run", show_progress=False)
    plain, cached = (bench.measure(tmp_path / "run", 3, None, cache) for cache in (False, True))
    assert plain["critic_losses"] == cached["critic_losses"] and len(plain["critic_losses"]) > 0
    assert plain["critic_loss_mean"] == cached["critic_loss_mean"]
    assert plain["her_positive_mean"] == cached["her_positive_mean"]
    assert 0 < cached["reward_pairs_per_cycle"] < plain["reward_pairs_per_cycle"]
    alone = bench.relabel_only(tmp_path / "run", 3, None)  # the same relabelled batches, without the updates
    assert alone["her_positive_mean"] == cached["her_positive_mean"]
    assert 0 < alone["judged_pairs"] < alone["looked_up_pairs"] and alone["cpu_seconds_per_cycle"] > 0
    period = bench.simulate_period(tmp_path / "run", None)
    assert period["pairs_with_cache"] > 0 and period["distinct_transitions"] <= period["samples"]
