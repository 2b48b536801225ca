"""Showing a learned reward in recordings: a scorer from a ``RewardModel`` (per-object r_i and the OR output)."""

from __future__ import annotations

from typing import Any

import numpy as np


def reward_model_scorer(model: Any) -> Any:
    """``scorer(states (R, 240), goal) -> (r_i (R, K) or None, OR output (R,))`` from an
    ``imagine_phys.reward.models.RewardModel`` (its ``encode`` and ``explain`` calls, without gradients)."""
    import torch

    def score(states: np.ndarray, goal: str) -> tuple[np.ndarray | None, np.ndarray]:
        with torch.no_grad():
            emb = model.encode([goal])
            out = model.explain(np.asarray(states, dtype=np.float32), emb.expand(len(states), -1))
        objects = None if out.object_probs is None else out.object_probs.float().cpu().numpy()
        return objects, out.prob.float().cpu().numpy()

    return score
