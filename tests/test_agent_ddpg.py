"""DDPG update: losses, critic fitting, target clamping, Polyak math, gradient isolation, bf16, checkpoints."""

import copy

import numpy as np
import pytest
import torch

from imagine_phys.agent.ddpg import (
    Batch,
    DDPGConfig,
    act,
    bootstrap_target,
    critic_target,
    ddpg_update,
    explore,
    make_learner,
    polyak_update,
    update_targets,
)

B = 128


def make_batch(seed: int = 0, positive: float = 0.5) -> Batch:
    g = torch.Generator().manual_seed(seed)
    obs = 0.3 * torch.randn(B, 240, generator=g)  # roughly the scale of real observations
    return Batch(
        obs=obs,
        goal_emb=torch.randn(B, 100, generator=g),
        action=torch.rand(B, 3, generator=g) * 2 - 1,
        reward=(torch.rand(B, generator=g) < positive).float() - 1.0,
        next_obs=obs + 0.1 * torch.randn(B, 240, generator=g),
    )


def _shift_target_critic(learner, value: float) -> None:
    """Make Q' ≡ value (zero last-layer weights, bias = value)."""
    last = learner.critic_target.head[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(value)


@pytest.mark.parametrize("arch", ["ma", "fa"])
def test_critic_loss_decreases_on_a_fixed_batch(arch: str) -> None:
    config = DDPGConfig(architecture=arch)
    learner = make_learner(config, seed=0)
    batch = make_batch()
    losses = [ddpg_update(learner, batch, config).critic_loss.item() for _ in range(30)]
    assert np.mean(losses[-5:]) < 0.25 * losses[0]
    assert np.isfinite(losses).all()


def test_update_moves_q_toward_the_clamped_target() -> None:
    config = DDPGConfig()
    learner = make_learner(config, seed=1)
    batch = make_batch(1)
    target = critic_target(learner, batch, config)
    before = (learner.critic(batch.obs, batch.goal_emb, batch.action) - target).abs().mean()
    for _ in range(30):  # Adam at lr 1e-3 overshoots for a few steps from He init, then settles
        ddpg_update(learner, batch, config)
    with torch.no_grad():
        after = (learner.critic(batch.obs, batch.goal_emb, batch.action) - target).abs().mean()
    assert after < before


@pytest.mark.parametrize(("q_value", "expected"), [(100.0, 0.0), (-1000.0, -50.0)])
def test_target_is_clamped_to_minus_50_zero(q_value: float, expected: float) -> None:
    config = DDPGConfig()
    learner = make_learner(config, seed=2)
    _shift_target_critic(learner, q_value)
    batch = make_batch(2)
    raw = bootstrap_target(learner, batch, config)
    torch.testing.assert_close(raw, batch.reward + 0.98 * q_value)
    target = critic_target(learner, batch, config)
    assert torch.all(target == expected)
    info = ddpg_update(learner, batch, config)
    assert info.target_clamped.item() == 1.0
    assert info.target_mean.item() == expected


def test_target_inside_the_clamp_is_r_plus_gamma_q() -> None:
    config = DDPGConfig()
    learner = make_learner(config, seed=3)
    _shift_target_critic(learner, -10.0)
    batch = make_batch(3)
    torch.testing.assert_close(critic_target(learner, batch, config), batch.reward - 9.8)
    assert ddpg_update(learner, batch, config).target_clamped.item() == 0.0


def test_losses_are_the_spec_formulas() -> None:
    config = DDPGConfig(action_l2=1.0)
    learner = make_learner(config, seed=4)
    batch = make_batch(4)
    with torch.no_grad():
        y = critic_target(learner, batch, config)
        q = learner.critic(batch.obs, batch.goal_emb, batch.action)
        pi = learner.actor(batch.obs, batch.goal_emb)
        pi_q = learner.critic(batch.obs, batch.goal_emb, pi)
    info = ddpg_update(learner, batch, config)
    torch.testing.assert_close(info.critic_loss, ((q - y) ** 2).mean())
    torch.testing.assert_close(info.actor_loss, -pi_q.mean() + (pi**2).mean())
    torch.testing.assert_close(info.action_l2, (pi**2).mean())
    torch.testing.assert_close(info.reward_mean, batch.reward.mean())


def test_actor_step_raises_q_of_its_actions() -> None:
    """With the critic frozen (lr 0), actor steps increase Q(s, π(s)) − mean π²."""
    config = DDPGConfig(critic_lr=0.0, action_l2=0.0)
    learner = make_learner(config, seed=5)
    for group in learner.critic_optim.param_groups:
        group["lr"] = 0.0
    batch = make_batch(5)
    first = -ddpg_update(learner, batch, config).actor_loss.item()
    for _ in range(10):
        last = -ddpg_update(learner, batch, config).actor_loss.item()
    assert last > first


def test_no_gradient_reaches_goal_embeddings_or_targets() -> None:
    config = DDPGConfig()
    learner = make_learner(config, seed=6)
    batch = make_batch(6)
    goal = batch.goal_emb.clone().requires_grad_(True)
    targets_before = copy.deepcopy(learner.critic_target.state_dict())
    ddpg_update(learner, batch._replace(goal_emb=goal), config)
    assert goal.grad is None
    for key, value in learner.critic_target.state_dict().items():
        assert torch.equal(value, targets_before[key])


def test_critic_gradient_ignores_the_actor_loss() -> None:
    """The critic step equals a pure-MSE step: the actor's −Q term must not leak into critic gradients."""
    config = DDPGConfig()
    learner = make_learner(config, seed=7)
    reference = make_learner(config, seed=7)
    batch = make_batch(7)
    y = critic_target(reference, batch, config)
    loss = ((reference.critic(batch.obs, batch.goal_emb, batch.action) - y) ** 2).mean()
    reference.critic_optim.zero_grad()
    loss.backward()
    reference.critic_optim.step()
    ddpg_update(learner, batch, config)
    for p, r in zip(learner.critic.parameters(), reference.critic.parameters(), strict=True):
        torch.testing.assert_close(p, r)


def test_polyak_math() -> None:
    source, target = torch.nn.Linear(4, 3), torch.nn.Linear(4, 3)
    expected = [
        0.95 * t.detach() + 0.05 * s.detach() for t, s in zip(target.parameters(), source.parameters(), strict=True)
    ]
    polyak_update(target, source, 0.95)
    for t, e in zip(target.parameters(), expected, strict=True):
        torch.testing.assert_close(t, e)
    polyak_update(target, source, 0.0)
    for t, s in zip(target.parameters(), source.parameters(), strict=True):
        assert torch.equal(t, s)
    with pytest.raises(ValueError):
        polyak_update(target, source, 1.5)


def test_update_targets_moves_both_by_five_percent() -> None:
    config = DDPGConfig()
    learner = make_learner(config, seed=8)
    ddpg_update(learner, make_batch(8), config)
    online = learner.actor.head[0].weight.detach().clone()
    old = learner.actor_target.head[0].weight.detach().clone()
    old_q = learner.critic_target.head[0].weight.detach().clone()
    update_targets(learner, config)
    torch.testing.assert_close(learner.actor_target.head[0].weight, 0.95 * old + 0.05 * online)
    assert not torch.equal(learner.critic_target.head[0].weight, old_q)


def test_updates_are_deterministic_and_checkpoints_resume_exactly() -> None:
    config = DDPGConfig()
    a, b = make_learner(config, seed=9), make_learner(config, seed=9)
    batches = [make_batch(s) for s in range(4)]
    for batch in batches[:2]:
        ddpg_update(a, batch, config)
        ddpg_update(b, batch, config)
    resumed = make_learner(config, seed=123)
    resumed.load_state_dict(copy.deepcopy(a.state_dict()))
    for batch in batches[2:]:
        info_a = ddpg_update(a, batch, config)
        info_r = ddpg_update(resumed, batch, config)
        ddpg_update(b, batch, config)
        assert info_a.critic_loss.item() == info_r.critic_loss.item()
    for p, q, r in zip(a.critic.parameters(), b.critic.parameters(), resumed.critic.parameters(), strict=True):
        assert torch.equal(p, q) and torch.equal(p, r)


def test_bf16_update_tracks_fp32() -> None:
    fp32, bf16 = DDPGConfig(), DDPGConfig(bf16=True)
    a, b = make_learner(fp32, seed=10), make_learner(bf16, seed=10)
    batch = make_batch(10)
    info_a, info_b = ddpg_update(a, batch, fp32), ddpg_update(b, batch, bf16)
    assert info_b.critic_loss.dtype == torch.float32
    assert info_b.critic_loss.item() == pytest.approx(info_a.critic_loss.item(), rel=0.05)
    assert info_b.actor_q.item() == pytest.approx(info_a.actor_q.item(), rel=0.05, abs=0.02)


def test_explore_and_act() -> None:
    rng = np.random.default_rng(0)
    greedy = np.zeros((20_000, 3), dtype=np.float32)
    noisy = explore(greedy, rng)
    assert noisy.dtype == np.float32 and np.abs(noisy).max() <= 1.0
    beyond = np.abs(noisy).max(axis=1) > 0.8  # Gaussian noise of 0.2 exceeds 0.8 with probability ~1e-4
    assert beyond.mean() == pytest.approx(0.3 * (1 - 0.8**3), abs=0.015)  # uniform rows: 30%, 48.8% beyond 0.8
    assert np.std(explore(greedy, rng, random_prob=0.0)) == pytest.approx(0.2, rel=0.03)
    assert np.var(explore(greedy, rng, random_prob=1.0)) == pytest.approx(1 / 3, rel=0.03)
    learner = make_learner(DDPGConfig(), seed=0)
    obs = np.random.default_rng(1).standard_normal((5, 240)).astype(np.float32)
    actions = act(learner.actor, obs, torch.zeros(5, 100))
    assert actions.shape == (5, 3) and actions.dtype == np.float32
