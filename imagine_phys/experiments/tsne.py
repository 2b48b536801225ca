"""Exact t-SNE in numpy (van der Maaten & Hinton, 2008) for maps of a few hundred goal embeddings.

O(n²) memory and time per iteration: meant for the ≤ 300 goals of the Playground language, seeded, no extra
dependency. Steps: Gaussian affinities with a per-point bandwidth found by bisection to match the perplexity,
symmetrised; Student-t affinities in 2D; gradient descent with momentum, gains and early exaggeration.
"""

from __future__ import annotations

import numpy as np


def _squared_distances(x: np.ndarray) -> np.ndarray:
    sq = np.einsum("ij,ij->i", x, x)
    d = sq[:, None] + sq[None, :] - 2.0 * x @ x.T
    np.fill_diagonal(d, 0.0)
    return np.maximum(d, 0.0)


def joint_probabilities(x: np.ndarray, perplexity: float, tol: float = 1e-5, steps: int = 64) -> np.ndarray:
    """Symmetric input affinities P (n, n), each row's conditional matching ``perplexity``."""
    n = x.shape[0]
    d = _squared_distances(x)
    target = np.log(perplexity)
    beta = np.ones(n)
    lo, hi = np.full(n, 0.0), np.full(n, np.inf)
    mask = ~np.eye(n, dtype=bool)
    for _ in range(steps):
        logits = -d * beta[:, None]
        logits[~mask] = -np.inf
        logits -= logits.max(axis=1, keepdims=True)
        p = np.exp(logits)
        p /= p.sum(axis=1, keepdims=True)
        entropy = -np.sum(np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0), axis=1)
        diff = entropy - target
        if np.all(np.abs(diff) < tol):
            break
        up = diff > 0  # entropy too high: narrow the kernel
        lo = np.where(up, beta, lo)
        hi = np.where(up, hi, beta)
        beta = np.where(np.isinf(hi), beta * 2.0, (lo + hi) / 2.0)
    p = (p + p.T) / (2.0 * n)
    return np.maximum(p, 1e-12)


def tsne(
    x: np.ndarray, *, perplexity: float = 15.0, iterations: int = 500, learning_rate: float | None = None,
    exaggeration: float = 12.0, exaggeration_iters: int = 100, seed: int = 0,
) -> np.ndarray:
    """(n, d) points → (n, 2) embedding. ``perplexity`` is clipped below n/3 so small sets still work."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    if n < 2:
        return np.zeros((n, 2))
    x = x - x.mean(axis=0)
    scale = np.abs(x).max()
    if scale > 0:
        x = x / scale
    p = joint_probabilities(x, min(perplexity, max((n - 1) / 3.0, 1.0)))
    rng = np.random.default_rng(seed)
    y = rng.normal(0.0, 1e-4, size=(n, 2))
    lr = learning_rate if learning_rate is not None else max(n / exaggeration / 4.0, 50.0)
    velocity = np.zeros_like(y)
    gains = np.ones_like(y)
    for it in range(iterations):
        pe = p * exaggeration if it < exaggeration_iters else p
        num = 1.0 / (1.0 + _squared_distances(y))
        np.fill_diagonal(num, 0.0)
        q = np.maximum(num / num.sum(), 1e-12)
        w = (pe - q) * num
        grad = 4.0 * (np.diag(w.sum(axis=1)) - w) @ y
        momentum = 0.5 if it < 250 else 0.8
        same = np.sign(grad) == np.sign(velocity)
        gains = np.maximum(np.where(same, gains * 0.8, gains + 0.2), 0.01)
        velocity = momentum * velocity - lr * gains * grad
        y = y + velocity
        y -= y.mean(axis=0)
    return y
