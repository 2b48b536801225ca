"""MAR's type lookup: all-pairs scores of env states with the type one-hot read as a table row, not 64 columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import imagine_phys.reward.models as models
from imagine_phys.envs.state_layout import HALF_DIM, SUBSTATE_DIM, object_substates
from imagine_phys.reward.goal_judge import GoalJudge
from imagine_phys.reward.models import RewardModel, RewardModelConfig
from imagine_phys.reward.onehot_pairs import (
    DELTA_TYPE_COLUMNS,
    DENSE_COLUMNS,
    TYPE_COLUMNS,
    object_types,
)
from imagine_phys.reward.or_net import load_or_net
from imagine_phys.reward.synthetic import synthetic_states

GOALS = ["Go left", "Grasp red cat", "Grow green tree", "Go top right", "Grasp any animal", "Grow blue dog",
         "Grasp blue thing", "Go bottom", "Grasp any plant", "Grow any thing"]


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> RewardModel:
    or_net = load_or_net(path=Path(tmp_path_factory.mktemp("or")) / "or.pt")
    return RewardModel(RewardModelConfig(seed=5), or_module=or_net)


@pytest.fixture(scope="module")
def states() -> torch.Tensor:
    """Env-layout states whose objects moved and changed since the first frame (deltas non-zero but the type's)."""
    final = torch.from_numpy(synthetic_states(60, seed=4, grasp_prob=0.5)[0])
    noise = 0.3 * torch.randn(final.shape, generator=torch.Generator().manual_seed(0))
    moved = final.clone()
    moved[:, HALF_DIM:] += noise[:, HALF_DIM:]  # deltas of positions, sizes, colours, flags...
    for slot_columns in _delta_type_state_columns():
        moved[:, slot_columns] = 0.0  # ...but never of the type
    return moved


def _delta_type_state_columns() -> list[np.ndarray]:
    """State columns of each object's type delta (where the sub-state's DELTA_TYPE_COLUMNS come from)."""
    from imagine_phys.envs.observation import substate_columns

    return [substate_columns()[k][DELTA_TYPE_COLUMNS] for k in range(3)]


def plain(model: RewardModel, states: torch.Tensor, goals: list[str]) -> torch.Tensor:
    """All pairs through the 84-column matmul (the path with autograd)."""
    with torch.enable_grad():
        return model.prob_all(states, model.encode(goals)).detach()


def test_columns_split_the_substate() -> None:
    columns = np.concatenate([DENSE_COLUMNS, TYPE_COLUMNS, DELTA_TYPE_COLUMNS])
    assert sorted(columns.tolist()) == list(range(SUBSTATE_DIM))
    assert len(DENSE_COLUMNS) == 20 and len(TYPE_COLUMNS) == len(DELTA_TYPE_COLUMNS) == 32


def test_types_are_read_only_from_exact_one_hots(states: torch.Tensor) -> None:
    sub = object_substates(states).reshape(-1, SUBSTATE_DIM)
    types = object_types(sub)
    assert types is not None and torch.equal(types, sub[:, TYPE_COLUMNS].argmax(1))
    for column, value in ((int(TYPE_COLUMNS[3]), 0.5), (int(DELTA_TYPE_COLUMNS[0]), 1e-3)):
        broken = sub.clone()
        broken[7, column] = value
        assert object_types(broken) is None
    two_hot = sub.clone()
    two_hot[2, TYPE_COLUMNS] = 0.0
    two_hot[2, TYPE_COLUMNS[[1, 4]]] = 1.0
    assert object_types(two_hot) is None
    assert object_types(torch.zeros(4, SUBSTATE_DIM)) is None  # no type at all


def test_lookup_equals_the_plain_matmul_and_is_taken(model: RewardModel, states: torch.Tensor,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    expected = plain(model, states, GOALS)
    monkeypatch.setattr(models, "FOLDED_BLOCK_ELEMENTS", 3 * 100 * 20)  # blocks of 3 goals, last one partial
    with torch.no_grad():
        emb = model.encode(GOALS)

        def refuse(*args: object, **kwargs: object) -> torch.Tensor:
            raise AssertionError("env states took the plain path")

        monkeypatch.setattr(models, "_gated_hidden_logits", refuse)
        lookup = model.head.all_pairs(states, emb, max_chunk_elements=5 * 3 * 100)  # chunks of 5 rows
        judged = GoalJudge(model)(states, GOALS[::-1])
    torch.testing.assert_close(lookup, expected, rtol=0, atol=1e-5)
    torch.testing.assert_close(judged, expected.flip(1), rtol=0, atol=1e-5)
    assert expected.std() > 1e-3  # the scores differ across pairs: the comparison is not between constants


def test_other_inputs_take_the_plain_path(model: RewardModel, states: torch.Tensor) -> None:
    odd = states.clone()
    odd[:, _delta_type_state_columns()[1][5]] = 0.25  # a type delta no env produces
    expected = plain(model, odd, GOALS)
    with torch.no_grad():
        torch.testing.assert_close(model.head.all_pairs(odd, model.encode(GOALS)), expected, rtol=0, atol=0)
        torch.testing.assert_close(GoalJudge(model)(odd, GOALS), expected, rtol=0, atol=1e-5)
    assert not torch.allclose(expected, plain(model, states, GOALS))  # the delta entered the plain path's score
