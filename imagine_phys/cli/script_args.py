"""Argument helpers shared by the experiment scripts under ``scripts/`` (``--set KEY=VALUE`` overrides, seed lists)."""

from __future__ import annotations

import argparse
import json
from typing import Any


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """``["epochs=3", "reward_train.max_epochs=20", "imagination=cgh"]`` → an overrides mapping (values parsed as
    JSON when they are JSON, else kept as strings; a dotted key sets a field of another config section)."""
    overrides: dict[str, Any] = {}
    for item in items or []:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise argparse.ArgumentTypeError(f"--set wants KEY=VALUE, got {item!r}")
        try:
            value: Any = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        section, dot, field = key.partition(".")
        if dot:
            overrides.setdefault(section, {})[field] = value
        else:
            overrides[key] = value
    return overrides


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0,1,2"`` or ``"0-4"`` → seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, dash, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi) + 1)) if dash else [int(lo)]
    return tuple(seeds)
