"""Reward heads and RewardModel: layout, shapes, all-pairs = paired, permutation invariance, binary reward."""

import copy
from pathlib import Path

import numpy as np
import pytest
import torch

from imagine_phys.envs.observation import object_offset
from imagine_phys.envs.state_layout import (
    HALF_DIM,
    object_substates,
    permute_object_slots,
    slot_permutation_table,
)
from imagine_phys.reward.fused import fused_bf16_available, linear_relu
from imagine_phys.reward.models import RewardModel, RewardModelConfig, binary_reward
from imagine_phys.reward.or_net import load_or_net
from imagine_phys.reward.synthetic import synthetic_states

GOALS = ["Go top", "Grasp any red thing", "Grow blue cat", "Go bottom left", "Grasp green flower"]


@pytest.fixture(scope="module")
def or_net(tmp_path_factory: pytest.TempPathFactory) -> torch.nn.Module:
    return load_or_net(path=Path(tmp_path_factory.mktemp("or")) / "or.pt")


@pytest.fixture(scope="module")
def mar(or_net: torch.nn.Module) -> RewardModel:
    return RewardModel(RewardModelConfig(seed=3), or_module=or_net)


@pytest.fixture(scope="module")
def states() -> torch.Tensor:
    return torch.from_numpy(synthetic_states(37, seed=5, grasp_prob=0.5)[0])


def test_substates_pick_body_object_and_deltas() -> None:
    s = torch.arange(240, dtype=torch.float32)[None]
    sub = object_substates(s)
    assert sub.shape == (1, 3, 84)
    for i in range(3):
        o = object_offset(i)
        expected = [*range(3), *range(120, 123), *range(o, o + 39), *range(o + 120, o + 159)]
        assert sub[0, i].tolist() == [float(v) for v in expected]


def test_slot_permutation_moves_whole_blocks_in_both_halves() -> None:
    perms, _ = slot_permutation_table()
    s = torch.randn(len(perms), 240)
    out = permute_object_slots(s, torch.arange(len(perms)))
    for n, perm in enumerate(perms):
        for half in (0, HALF_DIM):
            assert torch.equal(out[n, half : half + 3], s[n, half : half + 3])
            for new, old in enumerate(perm):
                a, b = half + object_offset(new), half + object_offset(old)
                assert torch.equal(out[n, a : a + 39], s[n, b : b + 39])


@pytest.mark.parametrize("architecture", ["mar", "far"])
def test_shapes_and_all_pairs_equal_paired(architecture: str, or_net: torch.nn.Module, states: torch.Tensor) -> None:
    model = RewardModel(RewardModelConfig(architecture=architecture), or_module=or_net)  # type: ignore[arg-type]
    emb = model.encode(GOALS)
    b, g = len(states), len(GOALS)
    out = model.explain(states.repeat_interleave(g, 0), emb.repeat(b, 1))
    assert out.prob.shape == (b * g,)
    assert out.attention.shape == (b * g, 84 if architecture == "mar" else 240)
    assert (out.object_probs is None) == (architecture == "far")
    pairs = model.prob_all(states, emb)
    assert pairs.shape == (b, g)
    # The two paths multiply in different shapes, so kernels round differently: up to 8e-6 apart under the
    # reference kernels (ATEN_CPU_CAPABILITY=default), less under AVX2/AVX-512. Pairing goals one slot off moves
    # these untrained probabilities by up to 1.3e-4 (FAR) and 1e-2 (MAR), well outside the tolerance.
    torch.testing.assert_close(pairs, out.prob.view(b, g), atol=1.5e-5, rtol=1e-5)
    chunked = RewardModel(RewardModelConfig(architecture=architecture, max_chunk_elements=700), or_module=or_net)
    chunked.load_state_dict(model.state_dict())
    torch.testing.assert_close(chunked.prob_all(states, emb), pairs, atol=1.5e-5, rtol=1e-5)


def test_mar_invariant_to_object_slot_permutation(mar: RewardModel, states: torch.Tensor) -> None:
    emb = mar.encode(GOALS)[torch.arange(len(states)) % len(GOALS)]
    base = mar.explain(states, emb)
    perms, _ = slot_permutation_table()
    for p, perm in enumerate(perms):
        permuted = permute_object_slots(states, torch.full((len(states),), p))
        out = mar.explain(permuted, emb)
        torch.testing.assert_close(out.prob, base.prob, atol=1e-6, rtol=0)
        torch.testing.assert_close(out.object_probs, base.object_probs[:, list(perm)], atol=1e-6, rtol=0)
        torch.testing.assert_close(
            mar.prob_all(permuted, mar.encode(GOALS)), mar.prob_all(states, mar.encode(GOALS)), atol=1e-6, rtol=0
        )


def test_far_sees_slots(or_net: torch.nn.Module, states: torch.Tensor) -> None:
    far = RewardModel(RewardModelConfig(architecture="far"), or_module=or_net)
    emb = far.encode(GOALS)
    permuted = permute_object_slots(states, torch.full((len(states),), 3))
    assert not torch.allclose(far.prob_all(permuted, emb), far.prob_all(states, emb))


def test_seeded_initialisation(or_net: torch.nn.Module) -> None:
    a = RewardModel(RewardModelConfig(seed=1), or_module=or_net).state_dict()
    b = RewardModel(RewardModelConfig(seed=1), or_module=or_net).state_dict()
    c = RewardModel(RewardModelConfig(seed=2), or_module=or_net).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["head.hidden.weight"], c["head.hidden.weight"])


def test_judge_pairs_and_binary_reward(mar: RewardModel, states: torch.Tensor) -> None:
    prob = mar.prob_pairs(states.numpy(), GOALS)
    judged = mar.judge_pairs(states.numpy(), GOALS)
    assert judged.dtype == torch.bool and torch.equal(judged, prob > 0.5)
    reward = binary_reward(prob)
    assert set(reward.unique().tolist()) <= {0.0, -1.0}
    assert torch.equal(reward == 0, judged)
    assert binary_reward(torch.tensor([0.5, 0.51])).tolist() == [-1.0, 0.0]


def test_bf16_close_to_float32(mar: RewardModel, states: torch.Tensor) -> None:
    # a smooth OR exposes the bf16 error of the per-object probabilities (the soft-OR net is a near step)
    smooth = RewardModel(RewardModelConfig(or_kind="noisy_or", seed=3))
    fp32 = smooth.prob_pairs(states, GOALS)
    bf16 = smooth.prob_pairs(states, GOALS, bf16=True)
    assert bf16.dtype == torch.float32 and bf16.shape == fp32.shape
    assert 0 < (bf16 - fp32).abs().max() < 0.02
    assert torch.equal(mar.prob_pairs(states, GOALS, bf16=False), mar.prob_pairs(states, GOALS))


@pytest.mark.parametrize("architecture", ["mar", "far"])
def test_empty_calls(architecture: str, or_net: torch.nn.Module, states: torch.Tensor) -> None:
    model = RewardModel(RewardModelConfig(architecture=architecture), or_module=or_net)  # type: ignore[arg-type]
    assert model.judge_pairs(states, []).shape == (len(states), 0)
    assert model.judge_pairs(states[:0], GOALS).shape == (0, len(GOALS))


def test_rejects_bad_shapes(mar: RewardModel) -> None:
    with pytest.raises(ValueError, match="shape"):
        mar.prob_pairs(np.zeros((4, 120), dtype=np.float32), GOALS)
    with pytest.raises(ValueError, match="one embedding per state"):
        mar.prob(np.zeros((4, 240), dtype=np.float32), mar.encode(GOALS[:2]))


def test_fused_linear_relu_matches_plain_ops() -> None:
    g = torch.Generator().manual_seed(0)
    x, w, b = torch.randn(40, 84, generator=g), torch.randn(300, 84, generator=g) / 9, torch.randn(300, generator=g)
    plain = torch.relu(torch.nn.functional.linear(x, w, b))
    torch.testing.assert_close(linear_relu(x, w, b), plain)
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        fast = linear_relu(x, w, b)
    assert fast.dtype == torch.bfloat16 and fast.shape == plain.shape
    assert (fast.float() - plain).abs().max() < 0.05 * plain.abs().max()
    assert ((fast == 0) != (plain == 0)).float().mean() < 0.01  # ReLU applied: same zero pattern up to rounding


def test_fused_probe_does_not_depend_on_the_calling_context() -> None:
    fused_bf16_available.cache_clear()
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        inside = fused_bf16_available()
    fused_bf16_available.cache_clear()
    assert fused_bf16_available() == inside


def test_reused_folded_gates_follow_new_weights_and_new_goals(or_net: torch.nn.Module, states: torch.Tensor) -> None:
    """All-pairs reuses its gate-folded weights only while the embeddings and the weights are the same."""
    head = RewardModel(RewardModelConfig(seed=4), or_module=or_net).head  # its own: the weights are changed below
    h = torch.randn(7, 100, generator=torch.Generator().manual_seed(3))

    def fresh(emb: torch.Tensor) -> torch.Tensor:  # the same call on a copy of the head: nothing reused
        return copy.deepcopy(head).all_pairs(states, emb)

    with torch.no_grad():
        first = head.all_pairs(states, h)
        assert torch.equal(head.all_pairs(states, h), first) and torch.equal(first, fresh(h))
        other = h.clone()
        other[3] += 1.0  # same shape, another goal
        assert torch.equal(head.all_pairs(states, other), fresh(other))
        assert not torch.equal(head.all_pairs(states, other), first)
        head.hidden.weight.add_(0.05)  # an optimiser step, in place
        assert torch.equal(head.all_pairs(states, h), fresh(h))
        assert not torch.equal(head.all_pairs(states, h), first)
