"""Colors, radii and draw orders shared by every Rerun drawer of the project (one place to restyle the viewer)."""

from __future__ import annotations

import numpy as np

#: RGBA uint8 colors.
WALL = (200, 200, 200, 255)
AGENT = (245, 245, 245, 255)
GRIPPER_CLOSED = (255, 140, 0, 255)
GRASP = (255, 140, 0, 255)
CONTACT = (255, 255, 0, 200)
GOAL_TEXT = (255, 200, 40, 255)
PHYSICS_JOINT = (142, 68, 173, 255)
PHYSICS_DRIVE = (39, 174, 96, 160)
PHYSICS_COLLISION = (231, 76, 60, 255)

#: Line half-widths (arena units).
THIN = 0.004
MEDIUM = 0.008
THICK = 0.014

#: Rerun 2D draw orders (higher is on top).
ORDER_WALLS = 10.0
ORDER_CONTACTS = 35.0
ORDER_OBJECTS = 30.0
ORDER_GRASP = 40.0
ORDER_AGENT = 50.0
ORDER_PHYSICS = 60.0
ORDER_TEXT = 70.0


def rgba_u8(rgb: np.ndarray, alpha: int = 255) -> np.ndarray:
    """(..., 3) floats in [0, 1] → (..., 4) uint8 RGBA."""
    rgb = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, 1.0)
    out = np.empty((*rgb.shape[:-1], 4), dtype=np.uint8)
    out[..., :3] = np.rint(rgb * 255.0)
    out[..., 3] = alpha
    return out


def square_strip(half_width: float) -> np.ndarray:
    """(5, 2) closed line strip of the square [-h, h]²."""
    h = half_width
    return np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]], dtype=np.float32)


def label_rgb(rgb: np.ndarray) -> np.ndarray:
    """Text color of an object's label: its RGB pulled towards mid-grey, readable on light and dark themes."""
    return 0.6 * np.asarray(rgb, dtype=np.float64) + 0.4 * 0.55
