"""Synthetic final states in the real observation layout with Go / Grasp descriptions, for tests and benchmarks.

Not the environment: objects are sampled independently, nothing moves except the agent (and a held object, which
sits on the agent), and the descriptions follow the rules (docs/playground.md, Descriptions) for Go and Grasp only.
It lets the reward trainer be checked on a known labelling without running env rollouts.
"""

from __future__ import annotations

import numpy as np

from grammar.vocabulary import DEFAULT_VOCABULARY, Vocabulary
from imagine_phys.envs.observation import HELD_INDEX, POS_SLICE, RGB_SLICE, SIZE_INDEX, object_offset
from imagine_phys.envs.state_layout import HALF_DIM, NUM_OBJECTS

#: RGB boxes (low, high) per color and shade (docs/playground.md, Colours); the light-red B = G + noise rule is applied
#: on top.
RGB_BOXES: dict[str, tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]] = {
    "red": (((0.9, 0.4, 0.35), (1.0, 0.6, 0.65)), ((0.5, 0.0, 0.0), (0.7, 0.1, 0.1))),
    "blue": (((0.3, 0.7, 0.9), (0.5, 0.8, 1.0)), ((0.0, 0.0, 0.8), (0.2, 0.2, 0.9))),
    "green": (((0.4, 0.8, 0.4), (0.6, 1.0, 0.5)), ((0.0, 0.4, 0.0), (0.1, 0.6, 0.1))),
}


def go_zones(x: float, y: float) -> list[str]:
    """Zones containing the agent position (x, y) (docs/playground.md, Descriptions)."""
    zones = []
    if -0.25 < x < 0.25 and -0.25 < y < 0.25:
        zones.append("center")
    if y > 0.05:
        zones.append("top")
    if y < -0.05:
        zones.append("bottom")
    if x < -0.05:
        zones.append("left")
    if x > 0.05:
        zones.append("right")
    for vertical, up in (("top", True), ("bottom", False)):
        for horizontal, right in (("left", False), ("right", True)):
            if (y > 0.25 if up else y < -0.25) and (x > 0.25 if right else x < -0.25):
                zones.append(f"{vertical} {horizontal}")
    return zones


def sample_rgb(color: str, rng: np.random.Generator) -> np.ndarray:
    """An RGB triple of a named color (light or dark shade 50/50)."""
    light = rng.random() < 0.5
    low, high = RGB_BOXES[color][0 if light else 1]
    rgb = rng.uniform(low, high)
    if color == "red" and light:
        rgb[2] = rgb[1] + rng.uniform(-0.05, 0.05)
    return rgb


def synthetic_states(
    n: int,
    seed: int,
    *,
    grasp_prob: float = 0.0,
    vocabulary: Vocabulary = DEFAULT_VOCABULARY,
) -> tuple[np.ndarray, list[list[str]]]:
    """``n`` final states (n, 240) float32 and their Go (and, with ``grasp_prob`` > 0, Grasp) descriptions."""
    rng = np.random.default_rng(seed)
    types = vocabulary.types_sorted
    o0 = np.zeros((n, HALF_DIM))
    o0[:, 2] = -1.0  # gripper open at the start
    colors = rng.choice(vocabulary.colors, size=(n, NUM_OBJECTS))
    kinds = rng.integers(len(types), size=(n, NUM_OBJECTS))
    for i in range(NUM_OBJECTS):
        base = object_offset(i)
        o0[np.arange(n), base + kinds[:, i]] = 1.0
        o0[:, base + POS_SLICE.start : base + POS_SLICE.stop] = rng.uniform(-1.0, 1.0, size=(n, 2))
        o0[:, base + SIZE_INDEX] = rng.uniform(0.2, 0.3, size=n)
        o0[:, base + RGB_SLICE.start : base + RGB_SLICE.stop] = [sample_rgb(c, rng) for c in colors[:, i]]
        o0[:, base + HELD_INDEX] = -1.0
    ot = o0.copy()
    agent = rng.uniform(-1.1, 1.1, size=(n, 2))
    ot[:, 0:2] = agent
    ot[:, 2] = rng.choice([-1.0, 1.0], size=n)
    held = np.where(rng.random(n) < grasp_prob, rng.integers(NUM_OBJECTS, size=n), -1)
    descriptions: list[list[str]] = []
    for row in range(n):
        said = [f"Go {z}" for z in go_zones(agent[row, 0], agent[row, 1])]
        slot = held[row]
        if slot >= 0:
            base = object_offset(slot)
            ot[row, 2] = 1.0
            ot[row, base + POS_SLICE.start : base + POS_SLICE.stop] = agent[row]
            ot[row, base + HELD_INDEX] = 1.0
            color = colors[row, slot]
            for name in vocabulary.names_of(types[kinds[row, slot]]):
                said += [f"Grasp {color} {name}", f"Grasp any {name}"]
            said.append(f"Grasp any {color} thing")
        descriptions.append(said)
    states = np.concatenate([ot, ot - o0], axis=1).astype(np.float32)
    return states, descriptions
