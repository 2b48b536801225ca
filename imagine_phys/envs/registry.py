"""The one table of Playground envs and backends, registered with gymnasium when ``imagine_phys`` is imported."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import gymnasium as gym

from imagine_phys.envs.backend import Backend
from imagine_phys.envs.physics_config import PhysicsConfig

#: Episode length T (docs/playground.md, Episode).
EPISODE_STEPS = 50
ENTRY_POINT = "imagine_phys.envs.playground:PlaygroundEnv"
VECTOR_ENTRY_POINT = "imagine_phys.envs.vector:PlaygroundVectorEnv"


class BackendName(str, Enum):
    """The simulation backends by the names configs, env entries and the CLI use (``str``-valued: ``"physics"``
    compares equal to ``BackendName.PHYSICS``, and JSON writes the plain string)."""

    KINEMATIC = "kinematic"
    PHYSICS = "physics"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class EnvEntry:
    """One registered env: its id, the backend it runs on, and extra constructor kwargs."""

    id: str
    backend: BackendName
    max_episode_steps: int = EPISODE_STEPS
    kwargs: dict[str, Any] = field(default_factory=dict)


ENVS: tuple[EnvEntry, ...] = (
    EnvEntry("ImaginePhys/PlaygroundKinematic-v0", BackendName.KINEMATIC),
    EnvEntry("ImaginePhys/PlaygroundPhysics-v0", BackendName.PHYSICS),
)


def _kinematic(num_arenas: int, num_objects: int, physics: PhysicsConfig | None) -> Backend:
    from imagine_phys.envs.kinematic import KinematicBackend

    if physics is not None:
        raise ValueError("the kinematic backend takes no physics config (physics=None)")
    return KinematicBackend(num_arenas, num_objects)


def _physics(num_arenas: int, num_objects: int, physics: PhysicsConfig | None) -> Backend:
    from imagine_phys.envs.physics_sim import PhysicsSim  # imported lazily: pymunk only when asked for

    if physics is None:
        return PhysicsSim(num_arenas, num_objects=num_objects)
    return PhysicsSim(num_arenas, num_objects=num_objects, config=physics)


#: Backend factories by name: ``factory(num_arenas, num_objects, physics_config_or_None)``.
BACKENDS: dict[BackendName, Callable[[int, int, PhysicsConfig | None], Backend]] = {
    BackendName.KINEMATIC: _kinematic,
    BackendName.PHYSICS: _physics,
}


def make_backend(
    name: BackendName | str, num_arenas: int, num_objects: int = 3, physics: PhysicsConfig | None = None
) -> Backend:
    """A backend by name (``kinematic`` or ``physics``) simulating ``num_arenas`` arenas."""
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}: backends are {', '.join(BACKENDS)}")
    return BACKENDS[BackendName(name)](num_arenas, num_objects, physics)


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
            kwargs={"backend": entry.backend.value, **entry.kwargs},  # the spec's kwargs stay plain JSON
        )
