"""Geometry of the square arena and the agent, shared by the scene sampler, both backends and the renderers
(docs/playground.md, Arena and agent)."""

from __future__ import annotations

#: Agent disc diameter.
AGENT_SIZE = 0.05
#: Half-width of the square arena the agent lives in.
ARENA_HALF_WIDTH = 1.2
#: Displacement per step at full action.
MOVE_SCALE = 0.15
