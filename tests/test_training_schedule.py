"""The co-training schedule fields (docs/training.md, The original's co-training schedule): when the reward first
trains, when the policy starts updating, how many imagined goals a new episode is tested against, one Adam across
reward updates, and which values each preset takes."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from imagine_phys.training.config import PAPER, PRESETS, QUICK, STUDY, TrainConfig
from imagine_phys.training.loop import Trainer
from imagine_phys.training.runner import train


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def schedule(**overrides: object) -> TrainConfig:
    """A tiny run on the study preset's schedule (cycles of 12 episodes)."""
    base: dict[str, object] = dict(epochs=2, episodes_per_epoch=36, updates_per_cycle=2, batch_size=64,
                                   reward_update_every=24, first_reward_update=12, eval_episodes_per_goal=0,
                                   imagination_from_epoch=1)
    base.update(overrides)
    config = STUDY.with_overrides(**base)
    return replace(config, reward_train=replace(config.reward_train, max_epochs=2, batches_per_epoch=3, patience=1))


def test_the_policy_waits_for_the_first_reward_update_which_comes_at_its_own_count() -> None:
    trainer = Trainer(schedule(first_reward_update=24, reward_update_every=12))
    try:
        history = []
        for _ in range(4):
            trainer.collect_cycle()
            trainer.update_policy()
            trainer.maybe_update_reward()
            history.append((trainer.episodes, trainer.stats.updates, trainer.reward_updates))
        # 12 episodes: nothing trained; 24: the reward's first update, still no policy update before it;
        # 36 and 48: policy updates every cycle, reward every 12 episodes from then on
        assert history == [(12, 0, 0), (24, 0, 1), (36, 2, 2), (48, 4, 3)]
    finally:
        trainer.close()


def test_without_waiting_the_policy_updates_on_the_first_cycle() -> None:
    trainer = Trainer(schedule(policy_updates_wait_for_reward=False, first_reward_update=None))
    try:
        trainer.collect_cycle()
        trainer.update_policy()
        trainer.maybe_update_reward()
        assert trainer.stats.updates == 2 and trainer.reward_updates == 0  # first reward update at 24 (the period)
    finally:
        trainer.close()


def test_new_episodes_are_tested_against_at_most_the_cap_of_imagined_goals() -> None:
    trainer = Trainer(schedule(imagined_goals_per_episode=5, imagination="random"))
    try:
        for _ in range(30):
            if len(trainer.goals.imagined) > 5:
                break
            trainer.collect_cycle()
        imagined = trainer.goals.imagined
        assert len(imagined) > 5
        draws = [trainer._imagined_to_test() for _ in range(20)]
        assert all(len(d) == 5 == len(set(d)) and set(d) <= set(imagined) for d in draws)
        assert len({tuple(d) for d in draws}) > 1  # a fresh draw each cycle
        uncapped = Trainer(schedule(imagined_goals_per_episode=0))
        uncapped.goals, uncapped.episodes = trainer.goals, trainer.episodes
        assert uncapped._imagined_to_test() == list(imagined)
        uncapped.close()
    finally:
        trainer.close()


def test_the_replay_is_reindexed_at_imagination_only_when_asked() -> None:
    for reindex in (False, True):
        trainer = Trainer(schedule(reindex_on_imagination=reindex, reward="oracle"))
        calls: list[int] = []

        def counting(goals: object, calls: list[int] = calls, original: object = trainer._index_stored) -> None:
            calls.append(1)
            original(goals)  # type: ignore[operator]

        trainer._index_stored = counting  # type: ignore[method-assign]
        try:
            while not trainer.goals.imagined:
                trainer.collect_cycle()
            assert bool(calls) is reindex
        finally:
            trainer.close()


def test_one_adam_is_kept_across_reward_updates_and_through_a_checkpoint() -> None:
    trainer = Trainer(schedule())
    try:
        assert trainer.reward_trainer is not None
        for _ in range(3):  # reward updates at 12 and 36 episodes
            trainer.collect_cycle()
            trainer.maybe_update_reward()
        assert trainer.reward_updates == 2
        steps = [s["step"] for s in trainer.reward_trainer.optimizer.state_dict()["state"].values()]
        per_update = trainer.config.reward_train.batches_per_epoch
        assert min(steps) > per_update  # the moments carry the steps of both updates
        state = trainer.state_dict()
        restored = Trainer(schedule())
        restored.load_state_dict(state)
        assert restored.reward_updates == 2
        a = trainer.reward_trainer.optimizer.state_dict()["state"]
        b = restored.reward_trainer.optimizer.state_dict()["state"]  # type: ignore[union-attr]
        assert a.keys() == b.keys() and all(torch.equal(a[k]["exp_avg"], b[k]["exp_avg"]) for k in a)
        restored.close()
    finally:
        trainer.close()
    fresh = Trainer(schedule(), None)
    fresh_config = replace(fresh.config, reward_train=replace(fresh.config.reward_train, keep_optimizer=False))
    fresh.close()
    assert Trainer(fresh_config).reward_trainer is None


def test_the_study_schedule_resumes_exactly(tmp_path) -> None:
    config = schedule(epochs=2, eval_episodes_per_goal=1, eval_predicates=("Go",))
    straight = train(config, tmp_path / "straight", show_progress=False)
    train(config, tmp_path / "killed", show_progress=False, stop_after_epochs=1)
    resumed = train(config, tmp_path / "killed", resume=True, show_progress=False)
    timing = {"seconds", "episodes_per_hour", "updates_per_s", "collect_seconds", "update_seconds", "reward_seconds"}
    for a, b in zip(straight, resumed, strict=True):
        for key in a.keys() - timing:
            same = (math.isnan(a[key]) and math.isnan(b[key])) if isinstance(a[key], float) and math.isnan(
                a[key]) else a[key] == b[key]
            assert same, (key, a[key], b[key])


def test_presets_take_the_original_schedule_except_quick() -> None:
    for config in (PAPER, STUDY):
        loop = config.loop
        assert loop.first_reward_update == 600 and loop.policy_updates_wait_for_reward
        assert loop.imagined_goals_per_episode == 50 and not loop.reindex_on_imagination
        assert config.her.relabel_every_row and config.reward_train.keep_optimizer and not config.ddpg.bf16
        episodes = loop.epochs * loop.episodes_per_epoch
        assert config.replay.capacity_episodes >= episodes  # nothing evicted within the run
    assert PAPER.replay.capacity_episodes == 6 * 20_000
    quick = QUICK.loop  # the schedule the learning test's margin was measured on
    assert quick.first_reward_update is None and not quick.policy_updates_wait_for_reward
    assert quick.imagined_goals_per_episode == 0 and quick.reindex_on_imagination
    assert not QUICK.her.relabel_every_row and not QUICK.reward_train.keep_optimizer
    assert set(PRESETS) == {"quick", "study", "paper"}
    # the original's soft OR net; quick and study keep the sharp one their stored results were made on
    assert PAPER.reward_model.or_net == "soft" and QUICK.reward_model.or_net == STUDY.reward_model.or_net == "sharp"


def test_a_config_stored_before_the_schedule_fields_keeps_its_old_schedule() -> None:
    stored = PAPER.to_dict()
    for section, names in {"loop": ("first_reward_update", "policy_updates_wait_for_reward",
                                    "imagined_goals_per_episode", "reindex_on_imagination"),
                           "her": ("relabel_every_row",), "reward_train": ("keep_optimizer",),
                           "reward_model": ("or_net",)}.items():
        for name in names:
            del stored[section][name]
    old = TrainConfig.from_dict(stored)
    assert old.reward_model.or_net == "sharp"  # the OR net runs were made on before the soft recipe
    assert old.loop.first_reward_update is None and not old.loop.policy_updates_wait_for_reward
    assert old.loop.imagined_goals_per_episode == 0 and old.loop.reindex_on_imagination
    assert not old.her.relabel_every_row and not old.reward_train.keep_optimizer
    assert TrainConfig.from_dict(PAPER.to_dict()) == PAPER


@pytest.mark.parametrize("bad", [{"first_reward_update": 0}, {"imagined_goals_per_episode": -1}])
def test_bad_schedule_values_are_refused_with_the_field_named(bad: dict) -> None:
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        STUDY.with_overrides(**bad)


def test_every_row_relabelled_in_a_trained_batch() -> None:
    """On the study schedule the relabelled share is ~1 (rows that reach every candidate keep their goal)."""
    trainer = Trainer(schedule(reward="oracle"))
    try:
        for _ in range(3):
            trainer.collect_cycle()
            trainer.update_policy()
            trainer.maybe_update_reward()
        from imagine_phys.agent.her import relabel

        sample = trainer.replay.sample(256, np.random.default_rng(0))
        _, info = relabel(sample, trainer.replay.goal_names, scorer=trainer.scorer, embed=trainer.embed,
                          known=trainer.goals.known, rng=np.random.default_rng(1), config=trainer.config.her)
        assert info.relabelled.mean() > 0.9
        assert info.positive.mean() <= 0.5 + 1e-9
    finally:
        trainer.close()
