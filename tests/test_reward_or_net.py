"""Soft-OR net: matches "any input > 0.5", is frozen, cached on disk and regenerated; the ablations."""

from pathlib import Path

import pytest
import torch

from imagine_phys.reward.or_net import (
    CACHE_ENV,
    MaxOr,
    NoisyOr,
    OrNet,
    OrNetConfig,
    default_cache_dir,
    load_or_net,
    make_or,
    or_net_path,
)


@pytest.fixture(scope="module")
def cached(tmp_path_factory: pytest.TempPathFactory) -> tuple[OrNet, Path]:
    path = tmp_path_factory.mktemp("or") / "or_net.pt"
    return load_or_net(path=path), path


@pytest.mark.parametrize("recipe", ["soft", "sharp"])
def test_matches_any_above_half_on_held_out_points(recipe: str, tmp_path: Path) -> None:
    net = make_or(path=tmp_path / f"{recipe}.pt", recipe=recipe)
    g = torch.Generator().manual_seed(1234)  # training used seed 0
    uniform = torch.rand(20000, 3, generator=g)
    saturated = torch.bernoulli(torch.full((5000, 3), 0.3), generator=g) * 0.9 + 0.05 * torch.rand(5000, 3, generator=g)
    # the soft net's boundary is a ramp over inputs 0.45-0.6, so uniform points near 0.5 are its only misses
    for x, floor in ((uniform, 0.98 if recipe == "soft" else 0.99), (saturated, 0.99)):
        accuracy = ((net(x) > 0.5) == (x > 0.5).any(dim=-1)).float().mean().item()
        assert accuracy >= floor


def slope_profile(net: torch.nn.Module) -> tuple[torch.Tensor, torch.Tensor]:
    """The net's output and its derivative along one input swept over [0, 1] (the others at 0.01)."""
    r = torch.linspace(0.0, 1.0, 401)
    x = torch.stack([r, torch.full_like(r, 0.01), torch.full_like(r, 0.01)], dim=1).requires_grad_(True)
    out = net(x)
    (grad,) = torch.autograd.grad(out.sum(), x)
    return out.detach(), grad[:, 0]


def test_the_soft_recipe_ramps_where_the_sharp_one_steps(tmp_path: Path) -> None:
    """The reward learns only through the OR's slope: the soft net's is finite over a band around 0.5, the sharp
    net's is a spike at 0.5 and ~0 elsewhere (docs/results/physics_reward.md)."""
    soft, soft_slope = slope_profile(make_or(path=tmp_path / "soft.pt", recipe="soft"))
    sharp, sharp_slope = slope_profile(make_or(path=tmp_path / "sharp.pt", recipe="sharp"))
    assert soft_slope.max() < 25 < 50 < sharp_slope.max()
    band = lambda slope: int((slope > 0.5).sum())  # noqa: E731  grid points (of 401) where the output still moves
    assert band(soft_slope) >= 2 * band(sharp_slope) and band(soft_slope) >= 40  # at least 0.1 of input width
    for out in (soft, sharp):  # both are ORs: low well below the threshold, high well above
        assert out[:160].max() < 0.05 and out[260:].min() > 0.95  # inputs ≤ 0.4 and ≥ 0.65


def test_an_unknown_recipe_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown OR net recipe 'steep'"):
        make_or(recipe="steep")  # type: ignore[arg-type]


def test_output_range_frozen_and_gradient_reaches_inputs(cached: tuple[OrNet, Path]) -> None:
    net, _ = cached
    x = torch.rand(64, 3, requires_grad=True)
    y = net(x)
    assert y.shape == (64,) and y.min() >= 0.01 - 1e-6 and y.max() <= 0.99 + 1e-6
    assert all(not p.requires_grad for p in net.parameters())
    near = torch.tensor([[0.52, 0.1, 0.1], [0.48, 0.1, 0.1]], requires_grad=True)
    net(near).sum().backward()
    assert near.grad is not None and near.grad.abs().sum() > 0


def test_invariant_to_input_order(cached: tuple[OrNet, Path]) -> None:
    net, _ = cached
    x = torch.rand(100, 3)
    torch.testing.assert_close(net(x), net(x[:, [2, 0, 1]]), rtol=0, atol=0)


def test_cache_file_is_reused_and_regenerated_when_corrupt(cached: tuple[OrNet, Path]) -> None:
    net, path = cached
    assert path.exists()
    again = load_or_net(path=path)
    for a, b in zip(net.state_dict().values(), again.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    bad = path.parent / "corrupt.pt"
    bad.write_bytes(b"not a checkpoint")
    regenerated = load_or_net(path=bad)
    for a, b in zip(net.state_dict().values(), regenerated.state_dict().values(), strict=True):
        assert torch.equal(a, b)  # same seed, same weights
    assert bad.stat().st_size > 100


def test_default_path_depends_on_config(tmp_path: Path) -> None:
    assert or_net_path(OrNetConfig(), tmp_path) != or_net_path(OrNetConfig(seed=1), tmp_path)
    assert or_net_path(OrNetConfig(), tmp_path).name.startswith("or_net_")


def test_cache_dir_override_then_xdg_then_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "mine"
    assert or_net_path(OrNetConfig()).parent == tmp_path / "mine"
    monkeypatch.delenv(CACHE_ENV)
    assert default_cache_dir() == tmp_path / "xdg" / "imagine_phys"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "imagine_phys"


def test_default_load_writes_into_the_overridden_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    config = OrNetConfig(seed=3)
    net = make_or("net", config=config)
    assert (tmp_path / f"or_net_{config.digest()}.pt").is_file() and isinstance(net, OrNet)


def test_ablations_by_name() -> None:
    x = torch.tensor([[0.1, 0.7, 0.2], [0.1, 0.2, 0.3]])
    torch.testing.assert_close(make_or("max")(x), torch.tensor([0.7, 0.3]))
    torch.testing.assert_close(make_or("noisy_or")(x), 1 - (1 - x).prod(-1))
    assert isinstance(make_or("max"), MaxOr) and isinstance(make_or("noisy_or"), NoisyOr)
    with pytest.raises(ValueError, match="unknown OR kind"):
        make_or("and")  # type: ignore[arg-type]
