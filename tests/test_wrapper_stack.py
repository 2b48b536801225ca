"""Reading the wrappers above an env from the call stack (``imagine_phys.envs.wrapper_stack``): found innermost
first through gymnasium's wrappers and checker, never past the user's code; their time limit; re-arming the
passive checker after a reset that raised."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from imagine_phys.envs.wrapper_stack import calling_wrappers, rearm_reset_check, time_limit


class Probe(gym.Env):
    """An env that records the wrappers calling its reset."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self) -> None:
        self.history: list[list[gym.Wrapper]] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.history.append(calling_wrappers(self))
        return np.zeros(1, np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        return np.zeros(1, np.float32), 0.0, False, False, {}


def test_wrappers_are_found_innermost_first_and_give_the_smallest_limit() -> None:
    env = Probe()
    checker = PassiveEnvChecker(env)
    inner = TimeLimit(checker, 30)
    outer = OrderEnforcing(TimeLimit(inner, 12))
    outer.reset(seed=0)
    assert env.history == [[checker, inner, outer.env, outer]]
    assert time_limit(env.history[0]) == 12 and time_limit([checker]) is None


def test_the_walk_stops_at_the_users_code() -> None:
    env = Probe()
    wrapped = TimeLimit(env, 5)

    def user_helper() -> None:
        env.reset()  # a direct call: the TimeLimit further up the stack does not wrap this call

    class Outer(gym.Wrapper):
        def reset(self, **kwargs: Any) -> Any:
            user_helper()
            return super().reset(**kwargs)

    outer = Outer(wrapped)
    outer.reset()
    assert env.history == [[], [wrapped, outer]]  # the helper's call, then the one through the wrappers


def test_rearm_only_a_checker_that_has_not_checked_a_step() -> None:
    fresh, stepped = PassiveEnvChecker(Probe()), PassiveEnvChecker(Probe())
    for checker in (fresh, stepped):
        checker.checked_reset = True
    stepped.checked_step = True
    rearm_reset_check([fresh, stepped, TimeLimit(Probe(), 3)])
    assert fresh.checked_reset is False and stepped.checked_reset is True
