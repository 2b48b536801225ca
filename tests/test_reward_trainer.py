"""Reward trainer: early stopping restores the best weights; a seeded tiny run learns the Go goals."""

from pathlib import Path

import numpy as np
import pytest
import torch

from imagine_phys.reward.memory import GoalExamples, RewardMemory, build_batch
from imagine_phys.reward.metrics import macro_f1
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import load_or_net
from imagine_phys.reward.synthetic import go_zones, synthetic_states
from imagine_phys.reward.trainer import (
    FRAME_DIM,
    GRIPPER,
    RewardTrainConfig,
    RewardTrainer,
    flip_gripper,
    split_recent,
    train_reward,
)

GO_GOALS = [
    f"Go {z}"
    for z in ("center", "top", "bottom", "left", "right", "top left", "top right", "bottom left", "bottom right")
]


@pytest.fixture(scope="module")
def or_net(tmp_path_factory: pytest.TempPathFactory) -> torch.nn.Module:
    return load_or_net(path=Path(tmp_path_factory.mktemp("or")) / "or.pt")


def go_memory(n: int, seed: int) -> RewardMemory:
    memory = RewardMemory(capacity=50_000)
    memory.add(*synthetic_states(n, seed))
    return memory


def test_go_zone_rules() -> None:
    assert go_zones(0.0, 0.0) == ["center"]
    assert set(go_zones(0.3, 0.3)) == {"top", "right", "top right"}
    assert set(go_zones(-0.1, 0.2)) == {"center", "top", "left"}
    assert set(go_zones(-0.3, -0.26)) == {"bottom", "left", "bottom left"}
    assert go_zones(0.25, 0.0) == ["right"]


def test_split_holds_out_a_fraction_of_the_most_recent_states() -> None:
    memory = go_memory(500, seed=0)
    train, val = split_recent(memory, RewardTrainConfig(val_recent=100, val_fraction=0.2), np.random.default_rng(0))
    assert len(val) == 20 and set(val) <= set(range(400, 500))
    assert sorted([*train, *val]) == list(range(500))


def test_early_stopping_restores_the_weights_of_the_best_epoch(or_net: torch.nn.Module) -> None:
    model = RewardModel(or_module=or_net)
    scores = iter([0.1, 0.3, 0.8, 0.5, 0.4, 0.6, 0.7, 0.9, 0.9])
    snapshots: dict[int, dict[str, torch.Tensor]] = {}

    def record(epoch: int, score: float, m: RewardModel) -> None:
        snapshots[epoch] = {k: v.clone() for k, v in m.state_dict().items()}

    cfg = RewardTrainConfig(max_epochs=8, batches_per_epoch=3, patience=3, batch_goals=32)
    result = train_reward(
        model, go_memory(300, seed=1), GO_GOALS, cfg, evaluate=lambda m: next(scores), on_epoch_end=record
    )
    assert result.best_epoch == 2 and result.best_score == 0.8
    assert result.epochs == 5 and result.stopped_early  # epochs 3, 4, 5 did not improve
    assert result.history == (0.1, 0.3, 0.8, 0.5, 0.4, 0.6)
    final = model.state_dict()
    assert all(torch.equal(final[k], snapshots[2][k]) for k in final)
    assert not torch.equal(final["head.hidden.weight"], snapshots[5]["head.hidden.weight"])


def test_early_stopping_on_real_validation_f1(or_net: torch.nn.Module) -> None:
    # Trained on the true zones, validated on recent states with left/right swapped: validation F1 rises while the
    # zones without left/right are learnt, then falls as the swapped ones are; the restored weights must reproduce
    # the peak score.
    memory = go_memory(2000, seed=2)
    recent, said = synthetic_states(200, seed=3)
    mirrored = [[g.replace("left", "LEFT").replace("right", "left").replace("LEFT", "right") for g in d] for d in said]
    memory.add(recent, mirrored)
    model = RewardModel(or_module=or_net)
    trainer = RewardTrainer(
        model,
        RewardTrainConfig(
            max_epochs=60, batches_per_epoch=20, patience=8, val_recent=200, val_fraction=1.0, batch_goals=128
        ),
    )
    result = trainer.fit(memory, GO_GOALS)
    assert result.stopped_early and result.epochs == result.best_epoch + 8
    assert result.best_score == max(result.history) > result.history[-1]
    val = memory.order()[-200:]
    pred = model.judge_pairs(memory.states[val], GO_GOALS).numpy()
    assert macro_f1(pred, memory.labels(GO_GOALS, val)) == pytest.approx(result.best_score)


def test_seeded_runs_are_identical(or_net: torch.nn.Module) -> None:
    memory = go_memory(400, seed=4)
    cfg = RewardTrainConfig(max_epochs=2, batches_per_epoch=4, patience=5, batch_goals=64, shuffle_slots=True)
    results = [train_reward(RewardModel(or_module=or_net), memory, GO_GOALS, cfg) for _ in range(2)]
    assert results[0].losses[1:] == results[1].losses[1:]
    assert results[0].history == results[1].history


def test_far_trains_with_shuffled_slots(or_net: torch.nn.Module) -> None:
    model = RewardModel(RewardModelConfig(architecture="far"))
    cfg = RewardTrainConfig(max_epochs=2, batches_per_epoch=30, batch_goals=64, shuffle_slots=True)
    result = train_reward(model, go_memory(600, seed=5), GO_GOALS, cfg)
    assert result.losses[2] < result.losses[1]


def test_flip_gripper_flips_the_chosen_rows_and_keeps_the_delta_consistent() -> None:
    states = torch.from_numpy(synthetic_states(6, seed=2)[0]).clone()
    closed = torch.tensor([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    states[:, GRIPPER], states[:, FRAME_DIM + GRIPPER] = closed, closed + 1.0  # opened at reset: s_0 gripper = -1
    rows = torch.tensor([True, True, False, False, True, False])
    out = flip_gripper(states, rows)
    assert torch.equal(out[:, GRIPPER], torch.where(rows, -closed, closed))
    assert torch.equal(out[:, GRIPPER] - out[:, FRAME_DIM + GRIPPER], torch.full((6,), -1.0))  # same s_0
    others = torch.ones(states.shape[1], dtype=torch.bool)
    others[[GRIPPER, FRAME_DIM + GRIPPER]] = False
    assert torch.equal(out[:, others], states[:, others])
    assert torch.equal(flip_gripper(out, rows), states)


def test_gripper_flip_trains_on_flipped_states(or_net: torch.nn.Module) -> None:
    memory = go_memory(200, seed=6)
    memory.states[:, GRIPPER] = np.where(np.arange(len(memory.states)) % 2 == 0, 1.0, -1.0)
    memory.states[:, FRAME_DIM + GRIPPER] = memory.states[:, GRIPPER] + 1.0
    flipped = flip_gripper(torch.from_numpy(memory.states), torch.ones(len(memory.states), dtype=torch.bool))
    examples = GoalExamples.from_labels(memory.labels(GO_GOALS), np.arange(len(memory.states)))
    batch = build_batch(examples, np.random.default_rng(0), 64, 0.2)
    losses = []
    for flip, states in ((1.0, torch.from_numpy(memory.states)), (0.0, flipped)):
        trainer = RewardTrainer(RewardModel(or_module=or_net), RewardTrainConfig(batch_goals=64, gripper_flip=flip))
        onehot = trainer.model.tokenizer.encode(GO_GOALS, "error")
        losses.append([trainer.train_step(states, onehot, batch) for _ in range(3)])
    assert losses[0] == losses[1]


def test_gripper_flip_is_a_probability() -> None:
    with pytest.raises(ValueError, match="gripper_flip"):
        RewardTrainConfig(gripper_flip=1.5)


def test_rejects_empty_inputs() -> None:
    model = RewardModel(RewardModelConfig(or_kind="max"))
    with pytest.raises(ValueError, match="at least one"):
        train_reward(model, RewardMemory(10), GO_GOALS)
    with pytest.raises(ValueError, match="at least one"):
        train_reward(model, go_memory(10, seed=0), [])


def test_tiny_run_learns_go_goals(or_net: torch.nn.Module) -> None:
    memory = go_memory(6000, seed=0)
    model = RewardModel(RewardModelConfig(seed=0), or_module=or_net)
    cfg = RewardTrainConfig(max_epochs=15, batches_per_epoch=100, patience=5, val_recent=2000)
    result = train_reward(model, memory, GO_GOALS, cfg)
    test_states, test_said = synthetic_states(3000, seed=99)
    held_out = RewardMemory(3000)
    held_out.add(test_states, test_said)
    pred = model.judge_pairs(test_states, GO_GOALS).numpy()
    assert result.best_score >= 0.95
    assert macro_f1(pred, held_out.labels(GO_GOALS)) >= 0.95


def test_restarts_keep_the_best_fit_and_its_optimizer(or_net: torch.nn.Module) -> None:
    """Fits from fresh weights are made while the best score stays under the floor; the best fit's weights stay."""
    memory = go_memory(300, seed=1)
    # Scores at epochs 0, 1, ... of each fit, which stops at the first epoch without a better score (patience 1):
    # the first fit 0.2, 0.1 (2 Adam steps); restart 1: 0.0, 0.6, 0.5 (the best, 4 steps); restart 2: 0.3, 0.3 (2).
    scores = iter([0.2, 0.1, 0.0, 0.6, 0.5, 0.3, 0.3])
    snapshots: list[dict[str, torch.Tensor]] = []

    def record(epoch: int, score: float, m: RewardModel) -> None:
        snapshots.append({k: v.clone() for k, v in m.state_dict().items()})

    model = RewardModel(or_module=or_net)
    cfg = RewardTrainConfig(max_epochs=2, batches_per_epoch=2, patience=1, batch_goals=32, restarts=2,
                            restart_below=0.9)
    trainer = RewardTrainer(model, cfg)
    result = trainer.fit(memory, GO_GOALS, evaluate=lambda m: next(scores), on_epoch_end=record)
    assert result.fit_scores == (0.2, 0.6, 0.3) and result.kept_fit == 1
    assert result.best_score == 0.6 and result.history == (0.0, 0.6, 0.5)
    assert len(snapshots) == 7
    assert not torch.equal(snapshots[2]["head.hidden.weight"], snapshots[0]["head.hidden.weight"])  # fresh weights
    final = model.state_dict()
    assert all(torch.equal(final[k], snapshots[3][k]) for k in final)  # restart 1, epoch 1
    assert trainer.optimizer.state_dict()["state"][0]["step"] == 4  # restart 1's own Adam (not 2, nor all 8 steps)


def test_a_restart_without_the_encoder_keeps_the_encoder_the_update_began_with(or_net: torch.nn.Module) -> None:
    """restart_encoder=False: a restart's head is fresh, its encoder is the one from before the update (which the
    policy reads in co-training), not the first fit's trained one nor a fresh one."""
    memory = go_memory(300, seed=1)
    for restart_encoder in (False, True):
        model = RewardModel(or_module=or_net)
        before = {k: v.clone() for k, v in model.state_dict().items()}
        starts: list[dict[str, torch.Tensor]] = []

        def record(epoch: int, score: float, m: RewardModel, starts: list = starts) -> None:
            if epoch == 0:  # each fit's weights before its first epoch
                starts.append({k: v.clone() for k, v in m.state_dict().items()})

        cfg = RewardTrainConfig(max_epochs=2, batches_per_epoch=2, batch_goals=32, restarts=1, restart_below=2.0,
                                restart_encoder=restart_encoder)
        result = RewardTrainer(model, cfg).fit(memory, GO_GOALS, on_epoch_end=record)
        assert len(starts) == 2 and len(result.fit_scores) == 2
        restart = starts[1]
        encoder_keys = [k for k in restart if k.startswith("encoder.")]
        assert encoder_keys and all(k.startswith(("encoder.", "head.")) for k in restart)
        kept = all(torch.equal(restart[k], before[k]) for k in encoder_keys)
        assert kept is (not restart_encoder)
        assert not torch.equal(restart["head.attention.weight"], before["head.attention.weight"])  # a fresh head
        assert torch.equal(restart["head.or_module.net.0.weight"], before["head.or_module.net.0.weight"])  # frozen


def test_no_restart_above_the_floor_and_none_by_default(or_net: torch.nn.Module) -> None:
    memory = go_memory(300, seed=1)
    cfg = RewardTrainConfig(max_epochs=2, batches_per_epoch=2, batch_goals=32, seed=4)
    plain = RewardModel(or_module=or_net)
    result = RewardTrainer(plain, cfg).fit(memory, GO_GOALS)
    assert result.fit_scores == (result.best_score,) and result.kept_fit == 0
    floored = RewardModel(or_module=or_net)
    again = RewardTrainer(floored, RewardTrainConfig(max_epochs=2, batches_per_epoch=2, batch_goals=32, seed=4,
                                                     restarts=3, restart_below=-1.0)).fit(memory, GO_GOALS)
    assert again.fit_scores == result.fit_scores  # the floor is never reached: the same single fit
    floored_weights = floored.state_dict()
    assert all(torch.equal(w, floored_weights[k]) for k, w in plain.state_dict().items())
    with pytest.raises(ValueError, match="restarts"):
        RewardTrainConfig(restarts=-1)
