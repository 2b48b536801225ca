"""The OR module that merges per-object reward probabilities (docs/agent.md, OR module), and its ablations.

``"net"`` (the default) is a small frozen network 3→16→16→1 (tanh, tanh, sigmoid, output scaled to [0.01, 0.99])
trained here on synthetic data, label 1 iff any input > 0.5. It is trained once per configuration (seeded, about
a second) and cached on disk; a missing or unreadable cache file is regenerated. How it is trained sets how sharp
it is, and the reward learns only through its slope: ``"soft"`` (the default, the original's recipe: balanced
uniform points, weight decay) rises from 0.02 to 0.99 over inputs 0.45–0.6 (slope ≤ ~13); ``"sharp"`` (this
project's earlier recipe: near-threshold points, no decay) is a step at 0.5 (slope ~110, flat elsewhere), on which
reward training stalls for some seeds (docs/results/physics_reward.md). Inputs are sorted in decreasing
order before the net (``sort_inputs``), which makes the merged reward exactly invariant to object slots — an
unsorted net is only approximately symmetric. ``"max"`` and ``"noisy_or"`` (1 − Π(1 − r_i)) are the ablations.
Every module maps ``(..., K)`` probabilities to ``(...)`` and lets gradients flow to its inputs; the net's own
weights never train.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal, TypeVar

import torch
from torch import nn

logger = logging.getLogger(__name__)

OrKind = Literal["net", "max", "noisy_or"]
OR_KINDS: tuple[str, ...] = ("net", "max", "noisy_or")
OrNetRecipe = Literal["soft", "sharp"]
_UNREADABLE = (RuntimeError, OSError, ValueError, KeyError, EOFError, pickle.UnpicklingError)
_FORMAT = 1  # bump when the network or its training changes, so old cache files are not reused


@dataclass(frozen=True)
class OrNetConfig:
    """How the soft-OR net is built and trained."""

    inputs: int = 3
    """Number of merged probabilities (objects per scene)."""
    hidden: int = 16
    """Width of both hidden layers."""
    low: float = 0.01
    """Output floor (the sigmoid is scaled to [low, high])."""
    high: float = 0.99
    """Output ceiling."""
    sort_inputs: bool = True
    """Sort inputs in decreasing order before the net: exact permutation invariance."""
    seed: int = 0
    """Seed of the synthetic data and the initialisation."""
    samples: int = 8192
    """Synthetic training points."""
    steps: int = 600
    """Full-batch Adam steps."""
    lr: float = 5e-3
    """Adam learning rate."""
    weight_decay: float = 1e-3
    """Adam's L2 penalty (the original's): small weights keep the OR's slope finite around the threshold."""
    data: Literal["balanced", "sharpened"] = "balanced"
    """``balanced``: half positives (uniform points with an input > 0.5), half negatives (uniform in [0, 0.5]^K), as
    the original; ``sharpened``: uniform, saturated and near-threshold thirds (:func:`sharpened_or_data`)."""

    def digest(self) -> str:
        """Short hash identifying the trained weights (config + format version)."""
        blob = json.dumps({**asdict(self), "format": _FORMAT}, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:12]


class OrNet(nn.Module):
    """Frozen soft-OR: (..., K) probabilities → (...) merged probability in [low, high]."""

    def __init__(self, config: OrNetConfig = OrNetConfig()) -> None:
        super().__init__()
        self.config = config
        self.net = nn.Sequential(
            nn.Linear(config.inputs, config.hidden),
            nn.Tanh(),
            nn.Linear(config.hidden, config.hidden),
            nn.Tanh(),
            nn.Linear(config.hidden, 1),
        )

    def forward(self, probs: torch.Tensor) -> torch.Tensor:
        if self.config.sort_inputs:
            probs = torch.sort(probs, dim=-1, descending=True).values
        out = torch.sigmoid(self.net(probs).squeeze(-1))
        return self.config.low + (self.config.high - self.config.low) * out


class MaxOr(nn.Module):
    """Hard OR ablation: the largest per-object probability."""

    def forward(self, probs: torch.Tensor) -> torch.Tensor:
        return probs.amax(dim=-1)


class NoisyOr(nn.Module):
    """Noisy-OR ablation: 1 − Π(1 − r_i) (objects as independent causes)."""

    def forward(self, probs: torch.Tensor) -> torch.Tensor:
        return 1.0 - torch.prod(1.0 - probs, dim=-1)


def balanced_or_data(n: int, inputs: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Synthetic OR points, half positive and half negative: uniform points in [0, 1]^K with an input > 0.5, and
    uniform points in [0, 0.5]^K; label = any > 0.5."""
    draws = torch.rand(4 * n, inputs, generator=generator)  # P(any > 0.5) ≥ 1/2, so 4n draws give n/2 positives
    positives = draws[(draws > 0.5).any(dim=-1)][: n // 2]
    negatives = 0.5 * torch.rand(n - len(positives), inputs, generator=generator)
    x = torch.cat([positives, negatives])
    return x, (x > 0.5).any(dim=-1).float()


def sharpened_or_data(n: int, inputs: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Synthetic OR points in [0, 1]^K: uniform, saturated and near-threshold mixes; label = any > 0.5."""
    third = n // 3
    uniform = torch.rand(third, inputs, generator=generator)
    # Sigmoid outputs are often saturated: push a third of the points towards 0 or 1.
    saturated = torch.rand(third, inputs, generator=generator) ** 4
    flip = torch.rand(third, inputs, generator=generator) < 0.3
    saturated = torch.where(flip, 1.0 - saturated, saturated)
    # Sharpen the decision boundary: the largest coordinate close to 0.5.
    near = torch.rand(n - 2 * third, inputs, generator=generator) * 0.5
    top = torch.randint(inputs, (n - 2 * third,), generator=generator)
    near[torch.arange(len(near)), top] = 0.5 + 0.1 * (torch.rand(len(near), generator=generator) - 0.5)
    x = torch.cat([uniform, saturated, near])
    return x, (x > 0.5).any(dim=-1).float()


def train_or_net(config: OrNetConfig = OrNetConfig()) -> OrNet:
    """Train the soft-OR net on synthetic data (deterministic given ``config.seed``), frozen, in eval mode."""
    generator = torch.Generator().manual_seed(config.seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(config.seed)
        net = OrNet(config)
    data = balanced_or_data if config.data == "balanced" else sharpened_or_data
    x, y = data(config.samples, config.inputs, generator)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    for _ in range(config.steps):
        optimizer.zero_grad(set_to_none=True)
        loss = nn.functional.binary_cross_entropy(net(x), y)
        loss.backward()
        optimizer.step()
    logger.info("trained OR net %s: final BCE %.4f", config.digest(), loss.item())
    return freeze(net)


_M = TypeVar("_M", bound=nn.Module)


def freeze(module: _M) -> _M:
    """Stop a module's parameters from training and put it in eval mode."""
    for p in module.parameters():
        p.requires_grad_(False)
    return module.eval()


#: Environment variable naming the cache directory itself (tests point it at a temporary directory).
CACHE_ENV = "IMAGINE_PHYS_CACHE"


def default_cache_dir() -> Path:
    """``$IMAGINE_PHYS_CACHE`` if set, else ``$XDG_CACHE_HOME/imagine_phys`` (``~/.cache/imagine_phys`` when unset)."""
    if override := os.environ.get(CACHE_ENV):
        return Path(override)
    root = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(root) / "imagine_phys"


def or_net_path(config: OrNetConfig = OrNetConfig(), cache_dir: str | Path | None = None) -> Path:
    """Where the weights of ``config`` are cached."""
    return Path(cache_dir or default_cache_dir()) / f"or_net_{config.digest()}.pt"


def load_or_net(config: OrNetConfig = OrNetConfig(), path: str | Path | None = None) -> OrNet:
    """The trained soft-OR net: read from ``path`` (default: the cache file) or trained and saved there."""
    path = Path(path) if path is not None else or_net_path(config)
    net = OrNet(config)
    if path.exists():
        try:
            net.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
            return freeze(net)
        except _UNREADABLE as error:  # corrupt, truncated or from another architecture
            logger.warning("OR net cache %s unreadable (%s); retraining", path, error)
    net = train_or_net(config)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    torch.save(net.state_dict(), tmp)
    os.replace(tmp, path)  # atomic: concurrent processes never read a half-written file
    return net


#: The OR net's training recipes (module docstring): ``soft`` is the default.
OR_NET_RECIPES: dict[str, OrNetConfig] = {
    "soft": OrNetConfig(),
    "sharp": OrNetConfig(lr=1e-2, weight_decay=0.0, data="sharpened"),
}


def make_or(kind: OrKind = "net", path: str | Path | None = None, config: OrNetConfig | None = None,
            recipe: OrNetRecipe = "soft") -> nn.Module:
    """The OR module named ``kind`` (``"net"``, ``"max"`` or ``"noisy_or"``); the net is trained by ``recipe``
    unless a ``config`` is given."""
    if kind == "net":
        if config is None:
            if recipe not in OR_NET_RECIPES:
                raise ValueError(f"unknown OR net recipe {recipe!r}; expected one of {sorted(OR_NET_RECIPES)}")
            config = OR_NET_RECIPES[recipe]
        return load_or_net(config, path)
    if kind == "max":
        return MaxOr()
    if kind == "noisy_or":
        return NoisyOr()
    raise ValueError(f"unknown OR kind {kind!r}; expected one of {OR_KINDS}")
