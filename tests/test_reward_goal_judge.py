"""GoalJudge: all-pairs reward calls by goal strings, each goal's gates folded once per version of the weights."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

import imagine_phys.reward.models as models
from imagine_phys.reward.goal_judge import GoalJudge
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.or_net import load_or_net
from imagine_phys.reward.synthetic import synthetic_states

GOALS = ["Go left", "Grasp red cat", "Grow green tree", "Go top right", "Grasp any animal", "Grow blue dog",
         "Grasp blue thing", "Go bottom"]


@pytest.fixture(scope="module")
def or_net(tmp_path_factory: pytest.TempPathFactory) -> torch.nn.Module:
    return load_or_net(path=Path(tmp_path_factory.mktemp("or")) / "or.pt")


@pytest.fixture(scope="module")
def states() -> torch.Tensor:
    return torch.from_numpy(synthetic_states(41, seed=2, grasp_prob=0.5)[0])


def reference(model: RewardModel, states: torch.Tensor, goals: list[str]) -> torch.Tensor:
    with torch.no_grad():
        return model.prob_all(states, model.encode(goals))


@pytest.mark.parametrize("architecture", ["mar", "far"])
def test_it_gives_the_reward_of_prob_all_for_any_subset_and_order(architecture: str, or_net: torch.nn.Module,
                                                                   states: torch.Tensor) -> None:
    model = RewardModel(RewardModelConfig(architecture=architecture, seed=1), or_module=or_net)  # type: ignore[arg-type]
    judge = GoalJudge(model)
    for goals in (GOALS, GOALS[2:5], GOALS[::-1], [GOALS[3]], [GOALS[1], GOALS[1], GOALS[6]], GOALS):
        probs = judge(states, goals)
        assert probs.shape == (len(states), len(goals))
        # the gates of a subset are computed in another batch than prob_all's: equal up to float rounding
        torch.testing.assert_close(probs, reference(model, states, goals), rtol=0, atol=1e-5)
    assert judge.folds == len(GOALS)  # every goal folded once for these weights, however it was asked for


def test_it_folds_again_whenever_the_weights_change(or_net: torch.nn.Module, states: torch.Tensor) -> None:
    model = RewardModel(RewardModelConfig(seed=2), or_module=or_net)
    judge = GoalJudge(model)
    before = judge(states, GOALS)
    with torch.no_grad():
        model.head.hidden.weight.add_(0.05)  # an optimiser step of the head, in place
    after_head = judge(states, GOALS[:3])
    torch.testing.assert_close(after_head, reference(model, states, GOALS[:3]), rtol=0, atol=1e-5)
    assert not torch.allclose(after_head, before[:, :3])
    with torch.no_grad():
        next(model.encoder.parameters()).add_(0.1)  # the language encoder's weights
    torch.testing.assert_close(judge(states, GOALS), reference(model, states, GOALS), rtol=0, atol=1e-5)
    other = RewardModel(RewardModelConfig(seed=7), or_module=or_net)
    model.load_state_dict(other.state_dict())
    torch.testing.assert_close(judge(states, GOALS), reference(other, states, GOALS), rtol=0, atol=1e-5)
    assert judge.folds == 4 * len(GOALS)  # the known goals are folded again after each of the three changes


def test_unknown_words_are_named(or_net: torch.nn.Module, states: torch.Tensor) -> None:
    judge = GoalJudge(RewardModel(RewardModelConfig(seed=2), or_module=or_net))
    with pytest.raises(ValueError, match="zebra"):
        judge(states, ["Grasp red zebra"])


@pytest.mark.parametrize("architecture", ["mar", "far"])
def test_goal_blocks_change_no_value(architecture: str, or_net: torch.nn.Module, states: torch.Tensor,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """All-pairs calls take goals in cache-sized blocks: bit for bit the same as every goal at once."""
    model = RewardModel(RewardModelConfig(architecture=architecture, seed=3), or_module=or_net)  # type: ignore[arg-type]
    goals = GOALS * 4  # 32 goals: several blocks of 3 below
    blocked_size = 3 * model.config.hidden * (84 if architecture == "mar" else 240)
    with torch.no_grad():
        emb = model.encode(goals)
        monkeypatch.setattr(models, "FOLDED_BLOCK_ELEMENTS", 1 << 40)
        whole = model.head.all_pairs(states, emb)
        monkeypatch.setattr(models, "FOLDED_BLOCK_ELEMENTS", blocked_size)
        blocked = model.head.all_pairs(states, emb)
    assert torch.equal(whole, blocked)
