"""Gymnasium adapter (through shimmy), so Stable-Baselines3 can train on any task.

``reset(seed=s)`` makes ``s`` the task's root seed (episode 0 of ``s`` follows), so a gymnasium
user gets the same reproducibility as a dm_control user. ``info["status"]`` carries the episode's
:class:`~sharp_mj.tasks.reach.Status` value after every step.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium.wrappers import FlattenObservation
from shimmy import DmControlCompatibilityV0

from sharp_mj.tasks.environment import SharpEnvironment


class SharpGymEnv(gymnasium.Wrapper):
    """A gymnasium view of a :class:`SharpEnvironment`."""

    def __init__(self, env: SharpEnvironment, *, flatten: bool = True) -> None:
        inner: gymnasium.Env = DmControlCompatibilityV0(env)
        if flatten:
            inner = FlattenObservation(inner)
        super().__init__(inner)
        self._sharp = env

    @property
    def sharp_env(self) -> SharpEnvironment:
        """The dm_control environment underneath."""
        return self._sharp

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._sharp.task.reseed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        info["status"] = self._sharp.status.value
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action, dtype=float))
        info["status"] = self._sharp.status.value
        return obs, reward, terminated, truncated, info


class UnitActions(gymnasium.ActionWrapper):
    """Actions in ``[-1, 1]`` (float32), mapped linearly onto the task's per-DOF step bounds:
    the action space Stable-Baselines3 and most RL libraries expect (SB3's ``check_env`` warns
    about any other)."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        space = env.action_space
        assert isinstance(space, gymnasium.spaces.Box)
        self._low = np.asarray(space.low, dtype=float)
        self._high = np.asarray(space.high, dtype=float)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=space.shape, dtype=np.float32)

    @property
    def sharp_env(self) -> SharpEnvironment:
        """The dm_control environment underneath."""
        return self.env.get_wrapper_attr("sharp_env")

    def action(self, action: Any) -> np.ndarray:
        unit = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return self._low + (unit + 1.0) * 0.5 * (self._high - self._low)


def make_gym_env(
    robot: str,
    env: str | Path,
    *,
    task_kwargs: Mapping[str, Any] | None = None,
    environment_kwargs: Mapping[str, Any] | None = None,
    flatten: bool = True,
    unit_actions: bool = True,
) -> gymnasium.Env:
    """``sharp_mj.tasks.load(...)`` wrapped for gymnasium: flat ``Box`` observations and actions
    in ``[-1, 1]`` (:class:`UnitActions`) by default; ``unit_actions=False`` keeps the task's
    own action bounds (the step bounds, in configuration units)."""
    from sharp_mj.tasks import load

    gym_env: gymnasium.Env = SharpGymEnv(
        load(robot, env, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs),
        flatten=flatten,
    )
    return UnitActions(gym_env) if unit_actions else gym_env
