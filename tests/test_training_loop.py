"""The training loop (Algorithm 1): a seeded learning threshold, exact resume, and what one cycle stores."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
import torch

from grammar.split import make_split
from imagine_phys.training.config import PRESETS, TrainConfig, go_sanity_config
from imagine_phys.training.loop import Trainer
from imagine_phys.training.runner import train

TIMING_KEYS = {"seconds", "episodes_per_hour", "updates_per_s", "collect_seconds", "update_seconds", "reward_seconds"}


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def tiny(**overrides: object) -> TrainConfig:
    base = dict(epochs=2, episodes_per_epoch=24, updates_per_cycle=3, batch_size=64, reward_update_every=24,
                eval_episodes_per_goal=1, eval_predicates=("Go",), imagination_from_epoch=1)
    base.update(overrides)
    config = PRESETS["quick"].with_overrides(**base)
    from dataclasses import replace

    return replace(config, reward_train=replace(config.reward_train, max_epochs=3, batches_per_epoch=5, patience=2))


def _comparable(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING_KEYS}


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a
    )


def test_one_cycle_stores_episodes_and_hears_only_train_goals() -> None:
    trainer = Trainer(tiny())
    try:
        trainer.collect_cycle()
        n = trainer.config.loop.episodes_per_cycle
        assert len(trainer.replay) == n and len(trainer.reward_memory) == n
        known = set(trainer.goals.known)
        assert known and known <= set(make_split().train)  # the social partner never says test goals
        assert any(g.startswith("Go ") for g in known)  # every final position is in some zone
        trainer.update_policy()
        assert trainer.stats.updates == trainer.config.loop.updates_per_cycle
        assert np.isfinite(trainer.stats.critic_loss).all()
    finally:
        trainer.close()


def test_resume_after_a_kill_reproduces_the_next_epoch_exactly(tmp_path) -> None:
    config = tiny()
    straight = train(config, tmp_path / "straight", show_progress=False)
    first = train(config, tmp_path / "killed", show_progress=False, stop_after_epochs=1)
    assert len(first) == 1
    resumed = train(config, tmp_path / "killed", resume=True, show_progress=False)
    assert len(straight) == len(resumed) == 2
    for a, b in zip(straight, resumed, strict=True):
        assert _same(_comparable(a), _comparable(b)), (a, b)


def test_the_metrics_count_reward_fits_and_kept_restarts() -> None:
    """Without restarts one fit per update; with a floor no fit reaches, every update makes 1 + restarts fits."""
    from dataclasses import replace

    for restarts, floor in ((0, 1.0), (2, 1.01)):
        config = tiny(epochs=1)
        config = replace(config, reward_train=replace(config.reward_train, restarts=restarts, restart_below=floor))
        trainer = Trainer(config)
        try:
            row = trainer.train_epoch()
        finally:
            trainer.close()
        assert row["reward_updates"] >= 1
        assert row["reward_fits"] == (1 + restarts) * row["reward_updates"]
        assert 0 <= row["reward_restarts_kept"] <= (row["reward_updates"] if restarts else 0)


def test_training_twice_without_resume_is_refused(tmp_path) -> None:
    from imagine_phys.training.run_dir import RunDirError

    config = tiny(epochs=1, eval_episodes_per_goal=0)
    train(config, tmp_path / "run", show_progress=False)
    with pytest.raises(RunDirError, match="--resume"):
        train(config, tmp_path / "run", show_progress=False)


#: Seeds of the learning test and the bar their mean final Go SR must clear (see the test's docstring).
LEARNING_SEEDS = (0, 1, 2)
LEARNING_THRESHOLD = 0.45


@pytest.mark.slow
def test_agent_learns_go_goals_with_the_oracle_reward() -> None:
    """Three seeds of 480 episodes on Go goals (``go_sanity_config``): their mean final Go SR is ≥ 0.45.

    A seeded curve is not portable across float kernels, and one seed in four stalls near 0.45 at this budget, so the
    bar is on a mean over seeds and was set from ``python scripts/learning_margin.py --seeds 0 1 2 3 4 --kernels
    native avx2 default --epochs 4`` (docs/results/learning_margin.json; Intel Xeon, AVX-512 native). Final Go SR
    after 4 epochs of 120 episodes, seeds 0-4:

    - native (AVX-512): 0.94 0.47 1.00 0.89 0.94; AVX2 caps: 0.94 0.36 0.47 0.97 0.92; reference kernels (default /
      AVX): 0.78 0.44 0.86 0.97 0.67. The mean of any 3 of these 5 seeds under one kernel set is ≥ 0.58; of seeds
      0, 1, 2 (this test): 0.81 / 0.59 / 0.69.
    - broken agents (native): critic frozen 0.08 0.36 0.33 0.39 0.22, actor and critic frozen 0.28 0.31 0.36 0.14
      0.31: any 3-seed mean ≤ 0.36. Every healthy 3-seed mean after the first epoch is ≤ 0.34.
    - 6 epochs do not remove the stalls (docs/results/learning_margin_6epochs.json): a mean over seeds does.
    """
    curves = []
    for seed in LEARNING_SEEDS:
        config = go_sanity_config(seed=seed, epochs=4)
        trainer = Trainer(config)
        try:
            curves.append([trainer.train_epoch()["sr_go"] for _ in range(config.loop.epochs)])
        finally:
            trainer.close()
    first, final = np.mean([c[0] for c in curves]), np.mean([c[-1] for c in curves])
    assert first < LEARNING_THRESHOLD, curves  # the bar is not met before learning
    assert final >= LEARNING_THRESHOLD, curves


def test_a_checkpoint_round_trip_keeps_the_memories_and_reads_the_first_format() -> None:
    trainer = Trainer(tiny())
    restored = Trainer(tiny())
    try:
        trainer.collect_cycle()
        buffer = io.BytesIO()
        torch.save(trainer.state_dict(), buffer)
        restored.load_state_dict(torch.load(io.BytesIO(buffer.getvalue()), weights_only=False))
        for a, b in ((restored.replay.obs, trainer.replay.obs), (restored.reward_memory.states,
                                                                 trainer.reward_memory.states)):
            np.testing.assert_array_equal(a.view(np.uint32), b.view(np.uint32))
        assert restored.reward_memory.goals == trainer.reward_memory.goals
        first_format = trainer.state_dict()
        first_format["reward_memory"] = trainer.reward_memory  # the first format pickled the object itself
        restored.load_state_dict(first_format)
        assert restored.reward_memory is trainer.reward_memory
    finally:
        trainer.close()
        restored.close()


def test_co_training_runs_and_resumes_with_the_bag_encoder(tmp_path) -> None:
    """The word-sum goal encoder (RewardModelConfig.encoder = "bag") trains the reward, feeds the policy its
    embeddings, and survives a resume: the run directory's config keeps it."""
    from dataclasses import replace

    config = tiny()
    config = replace(config, reward_model=replace(config.reward_model, encoder="bag"))
    first = train(config, tmp_path / "run", show_progress=False, stop_after_epochs=1)
    assert len(first) == 1 and first[0]["reward_updates"] >= 1
    resumed = train(config, tmp_path / "run", resume=True, show_progress=False)
    assert len(resumed) == 2 and np.isfinite(resumed[-1]["critic_loss"])
    stored = json.loads((tmp_path / "run" / "config.json").read_text())
    assert stored["reward_model"]["encoder"] == "bag"
    trainer = Trainer(config)
    try:
        assert trainer.reward_model.encoder.kind == "bag" and not hasattr(trainer.reward_model.encoder, "lstm")
    finally:
        trainer.close()
