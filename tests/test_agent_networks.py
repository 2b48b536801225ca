"""MA/FA actors and critics: shapes, slot-permutation invariance, sub-state gather, clipping, init, attention."""

import math

import pytest
import torch

from imagine_phys.agent.networks import (
    FlatActor,
    FlatCritic,
    ModularActor,
    ModularCritic,
    make_actor,
    make_critic,
    object_substates,
    substates_with_action,
)
from imagine_phys.reward.layout import object_substates as reference_substates
from imagine_phys.reward.layout import permute_object_slots, slot_permutation_table

torch.set_num_threads(1)
B = 64


@pytest.fixture()
def data() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return torch.randn(B, 240, generator=g), torch.randn(B, 100, generator=g), torch.rand(B, 3, generator=g) * 2 - 1


def test_gather_matches_layout_reference(data) -> None:
    obs, _, action = data
    assert torch.equal(object_substates(obs), reference_substates(obs))
    sub = substates_with_action(obs, action)
    assert sub.shape == (B, 3, 87)
    assert torch.equal(sub[..., :84], reference_substates(obs))
    assert torch.equal(sub[..., 84:], action[:, None, :].expand(-1, 3, -1))


@pytest.mark.parametrize("arch", ["ma", "fa"])
def test_shapes_and_ranges(arch: str, data) -> None:
    obs, goal, action = data
    torch.manual_seed(0)
    actor, critic = make_actor(arch), make_critic(arch)
    pi = actor(obs, goal)
    assert pi.shape == (B, 3) and pi.abs().max() <= 1.0
    assert critic(obs, goal, action).shape == (B,)
    beta = actor.attention(goal)
    assert beta.shape == ((B, 84) if arch == "ma" else (B, 240))
    assert ((beta > 0) & (beta < 1)).all()
    assert critic.attention(goal).shape == ((B, 87) if arch == "ma" else (B, 243))


def test_modular_widths_follow_spec() -> None:
    actor, critic = ModularActor(), ModularCritic()
    assert (actor.trunk.layer1.in_features, actor.trunk.layer1.out_features, actor.trunk.layer2.out_features) == (
        84,
        256,
        252,
    )
    assert [m.out_features for m in actor.head if isinstance(m, torch.nn.Linear)] == [256, 3]
    assert (critic.trunk.layer1.in_features, critic.trunk.layer2.out_features) == (87, 261)
    assert critic.trunk.attention.out_features == 87
    assert [m.out_features for m in critic.head if isinstance(m, torch.nn.Linear)] == [256, 1]


@pytest.mark.parametrize("perm_id", range(1, 6))
def test_modular_nets_are_invariant_to_object_slots(perm_id: int, data) -> None:
    obs, goal, action = data
    torch.manual_seed(1)
    actor, critic = ModularActor(), ModularCritic()
    permuted = permute_object_slots(obs, torch.full((B,), perm_id))
    assert not torch.equal(permuted, obs)
    torch.testing.assert_close(actor(permuted, goal), actor(obs, goal), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(critic(permuted, goal, action), critic(obs, goal, action), rtol=1e-5, atol=1e-4)


def test_flat_nets_see_slot_order(data) -> None:
    """The invariance test above can fail: a flat critic does depend on the order of slots."""
    obs, goal, action = data
    torch.manual_seed(1)
    critic = FlatCritic()
    permuted = permute_object_slots(obs, torch.full((B,), 3))
    assert (critic(permuted, goal, action) - critic(obs, goal, action)).abs().max() > 1e-3
    assert len(slot_permutation_table()[0]) == 6


@pytest.mark.parametrize("cls", [ModularActor, ModularCritic, FlatActor, FlatCritic])
def test_he_init_zero_bias(cls) -> None:
    torch.manual_seed(0)
    net = cls()
    for layer in net.modules():
        if isinstance(layer, torch.nn.Linear):
            assert torch.count_nonzero(layer.bias) == 0
            bound = math.sqrt(2.0) * math.sqrt(3.0 / layer.in_features)
            assert layer.weight.abs().max().item() <= bound
            assert layer.weight.abs().max().item() > 0.9 * bound  # uniform over the full He range
            assert layer.weight.std().item() == pytest.approx(bound / math.sqrt(3.0), rel=0.15)


@pytest.mark.parametrize("arch", ["ma", "fa"])
def test_inputs_are_clipped_to_200(arch: str, data) -> None:
    obs, goal, action = data
    torch.manual_seed(0)
    actor, critic = make_actor(arch), make_critic(arch)
    huge = obs.clone()
    huge[:, 5] = 1e6
    clipped = obs.clone()
    clipped[:, 5] = 200.0
    torch.testing.assert_close(critic(huge, goal, action), critic(clipped, goal, action))
    torch.testing.assert_close(actor(huge, goal), actor(clipped, goal))
    assert not torch.allclose(critic(huge, goal, action), critic(obs, goal, action))


def test_goal_changes_the_action(data) -> None:
    obs, goal, _ = data
    torch.manual_seed(0)
    actor = ModularActor()
    assert (actor(obs, goal) - actor(obs, -goal)).abs().max() > 1e-3
