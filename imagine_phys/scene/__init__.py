"""The arena's contents, below the envs: geometry, object kinds, the scene model, goal checks and the social partner.

Nothing here imports ``imagine_phys.envs``; the backends and the gymnasium layer build on it (docs/playground.md).
"""
