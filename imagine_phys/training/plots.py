"""Learning-curve figures of a run directory (SR per predicate and per generalization type, reward F1, goals)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

CURVES_FILE = "learning_curves.png"
PAPER_SR = {"sr_train": 0.95, "sr_test": 0.76}


def plot_learning_curves(rows: Sequence[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """Draw the metrics rows of a run (one per epoch) into a 2×2 PNG; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    episodes = [r["episodes"] for r in rows]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    panels = (
        (axes[0, 0], "train goals by predicate", ["sr_go", "sr_grasp", "sr_grow", "sr_train"]),
        (axes[0, 1], "test goals by generalization type", [f"sr_type{i}" for i in range(1, 6)] + ["sr_test"]),
    )
    for ax, name, keys in panels:
        for key in keys:
            values = [r.get(key, float("nan")) for r in rows]
            ax.plot(episodes, values, label=key.removeprefix("sr_"), lw=2.5 if key in PAPER_SR else 1.5)
        for key, value in PAPER_SR.items():
            if key in keys:
                ax.axhline(value, ls=":", color="grey", lw=1)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(f"success rate, {name}")
        ax.legend(fontsize=8, ncol=2)
    axes[1, 0].plot(episodes, [r.get("reward_f1", float("nan")) for r in rows], label="reward F1 (held out)")
    axes[1, 0].plot(episodes, [r.get("her_positive", float("nan")) for r in rows], label="HER positive fraction")
    axes[1, 0].set_ylim(-0.02, 1.02)
    axes[1, 0].legend(fontsize=8)
    axes[1, 0].set_title("reward function and relabelling")
    for key in ("known_train", "imagined", "imagined_test"):
        axes[1, 1].plot(episodes, [r.get(key, float("nan")) for r in rows], label=key)
    axes[1, 1].set_title("goal discovery and imagination")
    axes[1, 1].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("episodes")
    fig.suptitle(title or path.parent.name + " (dotted: the paper's final SR)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
