"""The gymnasium wrappers whose ``reset`` is calling an env right now, and what the env needs to know from them.

Why this exists: ``gym.make(id, max_episode_steps=T)`` hands ``T`` to a ``TimeLimit`` wrapper only (the unwrapped
env's spec says ``max_episode_steps=None``), yet the Playground must describe the final state on the step that
ends the episode; and gymnasium's ``PassiveEnvChecker`` marks its first reset as checked before calling the env,
so a first reset that raises leaves it without the data its first step compares against (every later step then
fails with ``TypeError: cannot unpack non-iterable NoneType object``). An env holds no reference to its wrappers,
but each wrapper's ``reset`` is a frame above the env's own ``reset`` on the call stack: this module reads them
from there, and touches only public attributes plus ``TimeLimit``'s limit.
"""

from __future__ import annotations

import sys
from pathlib import Path
from types import FrameType

import gymnasium as gym
from gymnasium.wrappers import PassiveEnvChecker, TimeLimit

_GYMNASIUM_DIR = str(Path(gym.__file__).resolve().parent)


def calling_wrappers(env: gym.Env) -> list[gym.Wrapper]:
    """The wrappers of ``env`` whose methods are on the call stack above the caller, innermost first.

    Call it from ``env``'s own ``reset``. The walk stops at the first frame that is neither a method of a wrapper
    of ``env``, nor ``env``'s own, nor gymnasium code (e.g. the passive checker's helper, a vector env's loop):
    that is the user's code, above the wrapper stack.
    """
    found: list[gym.Wrapper] = []
    seen: set[int] = set()
    frame: FrameType | None = sys._getframe(1)
    while frame is not None:
        owner = frame.f_locals.get("self")
        if isinstance(owner, gym.Wrapper) and owner.unwrapped is env:
            if id(owner) not in seen:
                seen.add(id(owner))
                found.append(owner)
        elif owner is not env and not frame.f_code.co_filename.startswith(_GYMNASIUM_DIR):
            break
        frame = frame.f_back
    return found


def time_limit(wrappers: list[gym.Wrapper]) -> int | None:
    """The episode length the ``TimeLimit`` wrappers among ``wrappers`` impose (the smallest), ``None`` if none."""
    limits = [int(w._max_episode_steps) for w in wrappers if isinstance(w, TimeLimit)]
    return min(limits) if limits else None


def rearm_reset_check(wrappers: list[gym.Wrapper]) -> None:
    """After a reset that raised: make a ``PassiveEnvChecker`` that has not checked a step yet check the next
    reset again, so that its first step compares against a reset that returned."""
    for w in wrappers:
        if isinstance(w, PassiveEnvChecker) and not w.checked_step:
            w.checked_reset = False
