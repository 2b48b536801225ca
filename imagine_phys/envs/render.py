"""A pure-numpy rasteriser of one Playground arena: the frames of ``env.render()`` (H×W×3 uint8, no display).

Top view, +y up: the walls as a light band around the arena floor, every object as a filled disc of its true
diameter and RGB, the agent on top (light while the gripper is open, orange while it is closed, the colours of the
Rerun recorder) with a dark rim so it shows on any object. Only backend arrays are read, so both backends draw
alike. A frame costs a copy of the background and one boolean mask per disc, over the disc's bounding box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imagine_phys.scene.arena import AGENT_SIZE, ARENA_HALF_WIDTH

#: RGB uint8 colours (the agent's match ``imagine_phys.viz.palette``, which core modules must not import).
FLOOR = (48, 48, 48)
WALL = (200, 200, 200)
AGENT_OPEN = (245, 245, 245)
AGENT_CLOSED = (255, 140, 0)
AGENT_RIM = (0, 0, 0)


@dataclass(frozen=True)
class RenderConfig:
    """Frame geometry."""

    size: int = 256  # frame height and width in pixels
    wall_width: float = 0.1  # world units of wall drawn outside the arena's inner faces (±ARENA_HALF_WIDTH)
    min_agent_radius_px: float = 1.5  # the agent disc is drawn at least this large, to stay visible on small frames
    agent_rim_px: float = 1.0  # width of the dark rim around the agent


class Rasteriser:
    """Draws arena states into (size, size, 3) uint8 frames; pixel (row, col) is the world point at its centre."""

    def __init__(self, config: RenderConfig | None = None, half_width: float = ARENA_HALF_WIDTH) -> None:
        self.config = config or RenderConfig()
        n = self.config.size
        if n < 8:
            raise ValueError(f"RenderConfig.size must be at least 8 pixels, got {n}")
        self.extent = half_width + self.config.wall_width  # the frame shows [-extent, extent]²
        self.scale = n / (2.0 * self.extent)  # pixels per world unit
        centres = (np.arange(n) + 0.5) / self.scale - self.extent
        self._x = centres  # world x of each column
        self._y = -centres  # world y of each row (row 0 is the top)
        inside = np.abs(centres) <= half_width
        self._background = np.empty((n, n, 3), dtype=np.uint8)
        self._background[:] = WALL
        self._background[np.ix_(inside, inside)] = FLOOR

    def to_pixel(self, xy: np.ndarray) -> tuple[int, int]:
        """(row, col) of the pixel whose area holds world point ``xy`` (clipped to the frame)."""
        n = self.config.size
        col = int(np.clip(np.floor((xy[0] + self.extent) * self.scale), 0, n - 1))
        row = int(np.clip(np.floor((self.extent - xy[1]) * self.scale), 0, n - 1))
        return row, col

    def frame(
        self,
        agent_pos: np.ndarray,
        gripper_closed: bool,
        obj_pos: np.ndarray,
        obj_size: np.ndarray,
        obj_rgb: np.ndarray,
        held: int,
    ) -> np.ndarray:
        """A new frame of one arena: agent (2,), gripper state, objects (K, 2) centres / (K,) diameters / (K, 3)
        RGB in [0, 1], held slot (-1: none). The held object is drawn above the others, the agent above all."""
        img = self._background.copy()
        colours = np.rint(np.clip(obj_rgb, 0.0, 1.0) * 255.0).astype(np.uint8)
        order = [k for k in range(len(obj_size)) if k != held] + ([held] if held >= 0 else [])
        for k in order:
            self._disc(img, obj_pos[k], 0.5 * float(obj_size[k]), colours[k])
        cfg = self.config
        radius = max(0.5 * AGENT_SIZE, cfg.min_agent_radius_px / self.scale)
        self._disc(img, agent_pos, radius + cfg.agent_rim_px / self.scale, AGENT_RIM)
        self._disc(img, agent_pos, radius, AGENT_CLOSED if gripper_closed else AGENT_OPEN)
        return img

    def _disc(self, img: np.ndarray, centre: np.ndarray, radius: float, colour: object) -> None:
        """Fill the pixels whose centres lie within ``radius`` of ``centre`` (world units)."""
        n, s, e = self.config.size, self.scale, self.extent
        cx, cy = float(centre[0]), float(centre[1])
        c0 = max(0, int(np.ceil((cx - radius + e) * s - 0.5)))
        c1 = min(n, int(np.floor((cx + radius + e) * s - 0.5)) + 1)
        r0 = max(0, int(np.ceil((e - cy - radius) * s - 0.5)))
        r1 = min(n, int(np.floor((e - cy + radius) * s - 0.5)) + 1)
        if c0 >= c1 or r0 >= r1:
            return
        dx = self._x[c0:c1] - cx
        dy = self._y[r0:r1] - cy
        inside = dy[:, None] ** 2 + dx[None, :] ** 2 <= radius * radius
        img[r0:r1, c0:c1][inside] = colour
