"""imagine-phys: IMAGINE agents on a kinematic and a physics-grounded (pymunk) Playground."""

__version__ = "0.1.0"

from imagine_phys.envs.registry import register_envs

register_envs()
