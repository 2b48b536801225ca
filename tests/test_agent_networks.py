"""MA/FA actors and critics: shapes, slot-permutation invariance, sub-state gather, clipping, init, attention."""

import math

import numpy as np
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
from imagine_phys.envs import state_layout as layout
from imagine_phys.envs.observation import frame_size
from imagine_phys.envs.observation import object_substates as numpy_substates
from imagine_phys.envs.state_layout import permute_object_slots, slot_permutation_table

B = 64


@pytest.fixture()
def data() -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return torch.randn(B, 240, generator=g), torch.randn(B, 100, generator=g), torch.rand(B, 3, generator=g) * 2 - 1


def _per_object_substates(obs: torch.Tensor, num_objects: int = 3) -> torch.Tensor:
    """The sub-state definition spelled out object by object: [body, Δbody, obj_i, Δobj_i]."""
    half = frame_size(num_objects)
    rows = [
        torch.cat([obs[:, :3], obs[:, half : half + 3], obs[:, o : o + 39], obs[:, half + o : half + o + 39]], dim=1)
        for o in (3 + 39 * i for i in range(num_objects))
    ]
    return torch.stack(rows, dim=1)


def test_agent_and_reward_share_one_gather(data) -> None:
    obs, _, action = data
    assert object_substates is layout.object_substates
    assert torch.equal(object_substates(obs), _per_object_substates(obs))
    sub = substates_with_action(obs, action)
    assert sub.shape == (B, 3, 87)
    assert torch.equal(sub[..., :84], _per_object_substates(obs))
    assert torch.equal(sub[..., 84:], action[:, None, :].expand(-1, 3, -1))


@pytest.mark.parametrize("num_objects", [3, 2])
def test_numpy_and_torch_gathers_match_the_per_object_definition(num_objects: int) -> None:
    g = torch.Generator().manual_seed(num_objects)
    obs, extra = torch.randn(B, 2 * frame_size(num_objects), generator=g), torch.randn(B, 3, generator=g)
    expected = _per_object_substates(obs, num_objects)
    assert torch.equal(layout.object_substates(obs, num_objects=num_objects), expected)
    assert np.array_equal(numpy_substates(obs.numpy(), num_objects), expected.numpy())
    with_extra = layout.object_substates(torch.cat([obs, extra], dim=1), appended=3, num_objects=num_objects)
    assert torch.equal(with_extra, torch.cat([expected, extra[:, None, :].expand(-1, num_objects, -1)], dim=2))
    assert layout.object_substates(obs[:0], num_objects=num_objects).shape == (0, num_objects, 84)
    with pytest.raises(ValueError, match="width"):
        layout.object_substates(obs, appended=3, num_objects=num_objects)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_gather_on_cuda_matches_cpu(data) -> None:
    obs, _, action = data
    cuda = obs.cuda()
    assert torch.equal(object_substates(cuda).cpu(), object_substates(obs))
    assert torch.equal(substates_with_action(cuda, action.cuda()).cpu(), substates_with_action(obs, action))


def test_modular_nets_read_the_per_object_substates(data) -> None:
    """The networks' outputs equal those computed from the sub-states defined object by object."""
    obs, goal, action = data
    torch.manual_seed(0)
    actor, critic = ModularActor(), ModularCritic()
    sub = _per_object_substates(obs.clamp(-200.0, 200.0))
    assert torch.equal(actor(obs, goal), actor.head(actor.trunk(sub, goal)))
    sub_action = torch.cat([sub, action[:, None, :].expand(-1, 3, -1)], dim=2)
    assert torch.equal(critic(obs, goal, action), critic.head(critic.trunk(sub_action, goal)).squeeze(-1))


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
