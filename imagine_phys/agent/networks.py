"""Goal-conditioned actors and critics of IMAGINE (docs/agent.md, Policy and critic): modular attention (MA) and flat
attention (FA).

MA networks gate each per-object sub-state ``[body, Δbody, obj_i, Δobj_i]`` (84, plus the action for the critic)
with an attention vector cast from the goal embedding, run one shared per-object MLP, and **sum** over objects, so
they are invariant to the order of object slots. FA networks gate the whole flat state (and action) with one
attention vector and run a plain MLP (three hidden layers of 256, the HER-DDPG baseline's shape). Goal embeddings
come from the reward's language encoder and are treated as constants here.
"""

from __future__ import annotations

from enum import Enum

import torch
from torch import nn

from imagine_phys.envs.state_layout import NUM_OBJECTS, STATE_DIM, SUBSTATE_DIM, object_substates

GOAL_DIM = 100
ACTION_DIM = 3
HIDDEN = 256
#: Inputs are clipped to ±INPUT_CLIP before any layer (the original's ``clip_obs``).
INPUT_CLIP = 200.0

__all__ = [
    "ACTION_DIM",
    "GOAL_DIM",
    "INPUT_CLIP",
    "Architecture",
    "FlatActor",
    "FlatCritic",
    "ModularActor",
    "ModularCritic",
    "he_init",
    "make_actor",
    "make_critic",
    "object_substates",
    "substates_with_action",
]


class Architecture(str, Enum):
    """Policy/critic architecture."""

    MODULAR = "ma"
    FLAT = "fa"

    def __str__(self) -> str:
        return self.value


def he_init(module: nn.Module) -> None:
    """He (kaiming-uniform, ReLU gain) weights and zero biases for every Linear layer of ``module``."""
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.kaiming_uniform_(layer.weight, nonlinearity="relu")
            nn.init.zeros_(layer.bias)


def substates_with_action(obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """(B, 240) states and (B, 3) actions → (B, 3, 87) per-object sub-states with the action appended (one gather)."""
    return object_substates(torch.cat([obs, action.to(obs.dtype)], dim=1), appended=action.shape[1])


class _ModularTrunk(nn.Module):
    """Gated per-object MLP summed over objects: ``Σ_i ReLU(L2(ReLU(L1(x_i ⊙ σ(A g)))))``."""

    def __init__(self, in_dim: int, goal_dim: int, hidden: int, out_dim: int) -> None:
        super().__init__()
        self.attention = nn.Linear(goal_dim, in_dim)
        self.layer1 = nn.Linear(in_dim, hidden)
        self.layer2 = nn.Linear(hidden, out_dim)

    def gate(self, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, goal_dim) → (B, in_dim) attention vector in (0, 1)."""
        return torch.sigmoid(self.attention(goal_emb))

    def forward(self, sub: torch.Tensor, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, K, in_dim) sub-states → (B, out_dim) object-summed features."""
        x = sub * self.gate(goal_emb)[:, None, :]
        return torch.relu(self.layer2(torch.relu(self.layer1(x)))).sum(dim=1)


class ModularActor(nn.Module):
    """MA policy π(s, g): per-object 84→256→252, sum, 252→256→3, tanh."""

    def __init__(self, goal_dim: int = GOAL_DIM, hidden: int = HIDDEN, action_dim: int = ACTION_DIM) -> None:
        super().__init__()
        self.trunk = _ModularTrunk(SUBSTATE_DIM, goal_dim, hidden, NUM_OBJECTS * SUBSTATE_DIM)
        self.head = nn.Sequential(
            nn.Linear(NUM_OBJECTS * SUBSTATE_DIM, hidden), nn.ReLU(), nn.Linear(hidden, action_dim), nn.Tanh()
        )
        he_init(self)

    def attention(self, goal_emb: torch.Tensor) -> torch.Tensor:
        """β_g, (B, 84): the goal's gate over a per-object sub-state (for visualisation)."""
        return self.trunk.gate(goal_emb)

    def forward(self, obs: torch.Tensor, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, 240) states, (B, 100) goal embeddings → (B, 3) actions in [-1, 1]."""
        sub = object_substates(obs.clamp(-INPUT_CLIP, INPUT_CLIP))
        return self.head(self.trunk(sub, goal_emb))


class ModularCritic(nn.Module):
    """MA critic Q(s, a, g): per-object (84+3)→256→261, sum, 261→256→1."""

    def __init__(self, goal_dim: int = GOAL_DIM, hidden: int = HIDDEN, action_dim: int = ACTION_DIM) -> None:
        super().__init__()
        in_dim = SUBSTATE_DIM + action_dim
        self.trunk = _ModularTrunk(in_dim, goal_dim, hidden, NUM_OBJECTS * in_dim)
        self.head = nn.Sequential(nn.Linear(NUM_OBJECTS * in_dim, hidden), nn.ReLU(), nn.Linear(hidden, 1))
        he_init(self)

    def attention(self, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, 87): the goal's gate over a per-object sub-state and the action."""
        return self.trunk.gate(goal_emb)

    def forward(self, obs: torch.Tensor, goal_emb: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(B, 240), (B, 100), (B, 3) → (B,) Q-values."""
        sub = substates_with_action(obs.clamp(-INPUT_CLIP, INPUT_CLIP), action)
        return self.head(self.trunk(sub, goal_emb)).squeeze(-1)


def _mlp(in_dim: int, hidden: int, layers: int, out_dim: int) -> nn.Sequential:
    modules: list[nn.Module] = []
    width = in_dim
    for _ in range(layers):
        modules += [nn.Linear(width, hidden), nn.ReLU()]
        width = hidden
    modules.append(nn.Linear(width, out_dim))
    return nn.Sequential(*modules)


class FlatActor(nn.Module):
    """FA policy: one attention vector σ(A g) over the full state (240), then an MLP (3 × 256) and tanh."""

    def __init__(
        self, goal_dim: int = GOAL_DIM, hidden: int = HIDDEN, layers: int = 3, action_dim: int = ACTION_DIM
    ) -> None:
        super().__init__()
        self.gate = nn.Linear(goal_dim, STATE_DIM)
        self.mlp = _mlp(STATE_DIM, hidden, layers, action_dim)
        he_init(self)

    def attention(self, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, 240): the goal's gate over the flat state."""
        return torch.sigmoid(self.gate(goal_emb))

    def forward(self, obs: torch.Tensor, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, 240), (B, 100) → (B, 3) actions in [-1, 1]."""
        return torch.tanh(self.mlp(obs.clamp(-INPUT_CLIP, INPUT_CLIP) * self.attention(goal_emb)))


class FlatCritic(nn.Module):
    """FA critic: one attention vector over [state, action] (243), then an MLP (3 × 256) → Q."""

    def __init__(
        self, goal_dim: int = GOAL_DIM, hidden: int = HIDDEN, layers: int = 3, action_dim: int = ACTION_DIM
    ) -> None:
        super().__init__()
        self.gate = nn.Linear(goal_dim, STATE_DIM + action_dim)
        self.mlp = _mlp(STATE_DIM + action_dim, hidden, layers, 1)
        he_init(self)

    def attention(self, goal_emb: torch.Tensor) -> torch.Tensor:
        """(B, 243): the goal's gate over the flat state and the action."""
        return torch.sigmoid(self.gate(goal_emb))

    def forward(self, obs: torch.Tensor, goal_emb: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(B, 240), (B, 100), (B, 3) → (B,) Q-values."""
        x = torch.cat([obs.clamp(-INPUT_CLIP, INPUT_CLIP), action], dim=-1) * self.attention(goal_emb)
        return self.mlp(x).squeeze(-1)


def make_actor(architecture: Architecture | str = Architecture.MODULAR, goal_dim: int = GOAL_DIM) -> nn.Module:
    """The actor of ``architecture`` ("ma" or "fa")."""
    arch = Architecture(architecture)
    return ModularActor(goal_dim) if arch is Architecture.MODULAR else FlatActor(goal_dim)


def make_critic(architecture: Architecture | str = Architecture.MODULAR, goal_dim: int = GOAL_DIM) -> nn.Module:
    """The critic of ``architecture`` ("ma" or "fa")."""
    arch = Architecture(architecture)
    return ModularCritic(goal_dim) if arch is Architecture.MODULAR else FlatCritic(goal_dim)
