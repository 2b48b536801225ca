"""The training loop (Algorithm 1): a seeded learning threshold, exact resume, and what one cycle stores."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch

from grammar.split import make_split
from imagine_phys.training.config import PRESETS, TrainConfig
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


def test_training_twice_without_resume_is_refused(tmp_path) -> None:
    from imagine_phys.training.run_dir import RunDirError

    config = tiny(epochs=1, eval_episodes_per_goal=0)
    train(config, tmp_path / "run", show_progress=False)
    with pytest.raises(RunDirError, match="--resume"):
        train(config, tmp_path / "run", show_progress=False)


@pytest.mark.slow
def test_agent_learns_go_goals_with_the_oracle_reward() -> None:
    """Seeded learning threshold: Go SR ≥ 0.8 after 480 episodes (a random policy scores about 0.3)."""
    config = PRESETS["quick"].with_overrides(
        reward="oracle", imagination="none", predicates=("Go",), eval_predicates=("Go",), epochs=4,
        episodes_per_epoch=120, reward_update_every=120, eval_episodes_per_goal=4, seed=0,
    )
    trainer = Trainer(config)
    try:
        rows = [trainer.train_epoch() for _ in range(config.loop.epochs)]
    finally:
        trainer.close()
    assert rows[0]["sr_go"] < 0.8  # the threshold is not met before learning
    assert rows[-1]["sr_go"] >= 0.8, [r["sr_go"] for r in rows]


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
