"""Per-goal F1 and macro-F1 of binary reward predictions (docs/evaluation.md, Reward F1): pure functions of (N, G)
boolean arrays."""

from __future__ import annotations

import numpy as np


def per_goal_f1(pred: np.ndarray, label: np.ndarray) -> np.ndarray:
    """(G,) F1 = 2TP / (2TP + FP + FN) per goal column; NaN where a goal has no positive and none is predicted."""
    pred = np.asarray(pred, dtype=bool)
    label = np.asarray(label, dtype=bool)
    if pred.shape != label.shape or pred.ndim != 2:
        raise ValueError(f"pred and label must be equal (N, G) arrays, got {pred.shape} and {label.shape}")
    tp = (pred & label).sum(axis=0)
    fp = (pred & ~label).sum(axis=0)
    fn = (~pred & label).sum(axis=0)
    denom = 2 * tp + fp + fn
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, 2 * tp / np.maximum(denom, 1), np.nan)


def macro_f1(pred: np.ndarray, label: np.ndarray) -> float:
    """Mean of the defined per-goal F1 scores (NaN when none is defined)."""
    scores = per_goal_f1(pred, label)
    defined = scores[~np.isnan(scores)]
    return float(defined.mean()) if defined.size else float("nan")
