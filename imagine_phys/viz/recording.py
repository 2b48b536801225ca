"""Recording episodes of a policy (scripted expert, random, or a trained run) to a Rerun ``.rrd`` file.

What ``imagine-phys record`` (and ``imagine-phys eval --record``) run once their flags are checked. The file is
written beside ``out`` under a temporary name and renamed into place once complete, so a failure leaves an existing
file untouched and no folder made for it. Heavy imports (gymnasium envs, rerun, torch) happen inside the functions,
so importing this module (to list :data:`ENV_IDS` in a parser) stays cheap.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Backend name → the gymnasium id of its Playground env.
ENV_IDS = {"kinematic": "ImaginePhys/PlaygroundKinematic-v0", "physics": "ImaginePhys/PlaygroundPhysics-v0"}
#: The two policies that need no run directory.
BUILTIN_POLICIES = ("expert", "random")

#: ``act(obs (240,), goal) -> action (3,)`` for one env.
Actor = Callable[[Any, str], Any]


@dataclass(frozen=True)
class RecordingSummary:
    """What was recorded: the file, the episodes and steps, and what the social partner said in the last episode."""

    path: Path
    episodes: int
    steps: int
    descriptions: dict[str, list[str]] = field(default_factory=dict)


def make_actor(policy: str, env: Any, seed: int) -> tuple[Actor, Any]:
    """The actor of ``policy`` ('expert', 'random' or a run directory) and, for a run trained with a learned reward,
    that reward model (shown as r_i and the OR output beside the oracle reward), else None."""
    import numpy as np

    if policy == "random":
        rng = np.random.default_rng(seed)
        return (lambda obs, goal: rng.uniform(-1.0, 1.0, size=3).astype(np.float32)), None
    if policy == "expert":
        from imagine_phys.expert import ScriptedExpert

        expert = ScriptedExpert()
        playground = env.unwrapped.playground
        return (lambda obs, goal: expert.act(playground)[0]), None
    from imagine_phys.training.runner import load_trainer

    trainer = load_trainer(policy)
    reward_model = trainer.reward_model if trainer.config.loop.reward != "oracle" else None
    trainer.close()  # its vector env; the networks stay usable
    return (lambda obs, goal: np.asarray(trainer.policy(np.asarray(obs, np.float32)[None], [goal]))[0]), reward_model


def record_episodes(
    backend: str, goal: str, policy: str, out: str | Path, *, episodes: int = 1, seed: int = 0, every: int = 1,
    draw_physics: bool = True,
) -> RecordingSummary:
    """Run ``episodes`` episodes of ``policy`` pursuing ``goal`` on ``backend`` and record every ``every``-th to
    ``out`` (seeded at the first reset; missing folders are made, and removed again if the recording fails)."""
    import gymnasium as gym

    import imagine_phys  # noqa: F401  (registers the envs)
    from imagine_phys.viz.learned import reward_model_scorer
    from imagine_phys.viz.wrappers import RecordEpisodes

    out = Path(out)
    env = gym.make(ENV_IDS[backend])
    try:
        actor, reward_model = make_actor(policy, env, seed)
    except BaseException:
        env.close()
        raise
    scorer = reward_model_scorer(reward_model) if reward_model is not None else None
    tmp = out.with_name(f".{out.stem}.{uuid.uuid4().hex[:8]}.tmp.rrd")
    info: dict[str, Any] = {}
    steps, wrapped, made = 0, None, _make_parents(out)
    try:
        wrapped = RecordEpisodes(env, tmp, every=every, draw_physics=draw_physics, scorer=scorer)
        for episode in range(episodes):
            obs, _ = wrapped.reset(seed=seed if episode == 0 else None, options={"goal": goal})
            done = False
            while not done:
                obs, _, terminated, truncated, info = wrapped.step(actor(obs, goal))
                done, steps = terminated or truncated, steps + 1
        wrapped.close()  # sends everything and closes the file (and the env)
        os.replace(tmp, out)
        made = []
    finally:
        (wrapped or env).close()  # no-op when already closed
        tmp.unlink(missing_ok=True)
        for folder in made:  # only where the recording failed: leave no trace of it
            folder.rmdir()
    return RecordingSummary(out, episodes, steps, dict(info.get("descriptions", {})))


def _make_parents(path: Path) -> list[Path]:
    """Create the missing folders above ``path``; returns them, deepest first (to remove them on failure)."""
    missing = [p for p in path.parents if not p.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    return missing
