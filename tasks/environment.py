"""The dm_control ``Environment`` of sharp-mj: adds the episode's status and step count."""

from __future__ import annotations

from typing import Any

import dm_env
from dm_control.rl import control

from sharp_mj.tasks.physics import RobotPhysics
from sharp_mj.tasks.reach import ReachTask, Status


class SharpEnvironment(control.Environment):
    """A ``dm_control.rl.control.Environment`` that knows how its episode ended.

    After every step :attr:`status` tells whether the episode runs on or how it ended
    (goal reached, collision, physics error, or timeout at the time limit).
    """

    _task: ReachTask
    _physics: RobotPhysics

    def __init__(self, physics: RobotPhysics, task: ReachTask, **kwargs: Any) -> None:
        super().__init__(physics, task, **kwargs)
        self._status = Status.RUNNING

    @property
    def task(self) -> ReachTask:
        return self._task

    @property
    def physics(self) -> RobotPhysics:
        return self._physics

    @property
    def status(self) -> Status:
        """Status of the current episode after the last reset or step."""
        return self._status

    @property
    def steps(self) -> int:
        """Control steps taken in the current episode."""
        return int(self._step_count)

    @property
    def step_limit(self) -> float:
        """Control steps allowed per episode (``inf`` without a time limit)."""
        return float(self._step_limit)

    def reset(self) -> dm_env.TimeStep:
        time_step = super().reset()
        self._status = Status.RUNNING
        return time_step

    def step(self, action: Any) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        time_step = super().step(action)
        status = self._task.status(self._physics)
        if status is Status.RUNNING and time_step.last():
            status = Status.TIMEOUT
        self._status = status
        return time_step
