"""The one table of Playground envs and backends, registered with gymnasium when ``imagine_phys`` is imported."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from imagine_phys.envs.backend import Backend

#: Episode length T (docs/playground.md, Episode).
EPISODE_STEPS = 50
ENTRY_POINT = "imagine_phys.envs.playground:PlaygroundEnv"
VECTOR_ENTRY_POINT = "imagine_phys.envs.vector:PlaygroundVectorEnv"


@dataclass(frozen=True)
class EnvEntry:
    """One registered env: its id, the backend it runs on, and extra constructor kwargs."""

    id: str
    backend: str
    max_episode_steps: int = EPISODE_STEPS
    kwargs: dict[str, Any] = field(default_factory=dict)


ENVS: tuple[EnvEntry, ...] = (
    EnvEntry("ImaginePhys/PlaygroundKinematic-v0", "kinematic"),
    EnvEntry("ImaginePhys/PlaygroundPhysics-v0", "physics"),
)


def _kinematic(num_arenas: int, num_objects: int, physics: Any) -> Backend:
    from imagine_phys.envs.kinematic import KinematicBackend

    if physics is not None:
        raise ValueError("the kinematic backend takes no physics config (physics=None)")
    return KinematicBackend(num_arenas, num_objects)


def _physics(num_arenas: int, num_objects: int, physics: Any) -> Backend:
    from imagine_phys.envs.physics_sim import PhysicsSim  # imported lazily: pymunk only when asked for

    if physics is None:
        return PhysicsSim(num_arenas, num_objects=num_objects)
    return PhysicsSim(num_arenas, num_objects=num_objects, config=physics)


#: Backend factories by name: ``factory(num_arenas, num_objects, physics_config_or_None)``.
BACKENDS: dict[str, Callable[[int, int, Any], Backend]] = {"kinematic": _kinematic, "physics": _physics}


def make_backend(name: str, num_arenas: int, num_objects: int = 3, physics: Any = None) -> Backend:
    """A backend by name (``kinematic`` or ``physics``) simulating ``num_arenas`` arenas."""
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}: backends are {', '.join(BACKENDS)}")
    return BACKENDS[name](num_arenas, num_objects, physics)


def register_envs() -> None:
    """Register every env of the table (idempotent)."""
    for entry in ENVS:
        if entry.id in gym.registry:
            continue
        gym.register(
            id=entry.id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            max_episode_steps=entry.max_episode_steps,
            kwargs={"backend": entry.backend, **entry.kwargs},
        )
