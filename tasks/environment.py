"""The dm_control ``Environment`` of sharp-mj: episode status, step count, and event emission.

Every rollout can be recorded: give the environment a :class:`~sharp_mj.core.events.Recorder` and it
emits ``EpisodeStarted`` / ``StepTaken`` / ``EpisodeEnded`` events for the episodes the recorder
wants. The environment never writes files itself; sinks do.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import dm_env
import numpy as np
from dm_control.rl import control

from sharp_mj.core.events import (
    NULL_RECORDER,
    EpisodeEnded,
    EpisodeKind,
    EpisodeStarted,
    OptionSwitched,
    Recorder,
    RecoveryPlanned,
    StepTaken,
)
from sharp_mj.tasks.physics import RobotPhysics
from sharp_mj.tasks.reach import ReachTask, Status


class SharpEnvironment(control.Environment):
    """A ``dm_control.rl.control.Environment`` that knows how its episode ended.

    After every step :attr:`status` tells whether the episode runs on or how it ended (goal
    reached, collision, physics error, or timeout at the time limit).

    Args:
        physics: The robot's physics.
        task: The task.
        description: How to rebuild this environment with :func:`sharp_mj.tasks.load`
            (``{"robot", "env", "task_kwargs"}``), recorded with every episode.
        **kwargs: Passed to ``dm_control.rl.control.Environment``.
    """

    _task: ReachTask
    _physics: RobotPhysics

    def __init__(
        self,
        physics: RobotPhysics,
        task: ReachTask,
        *,
        description: Mapping[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(physics, task, **kwargs)
        self._status = Status.RUNNING
        self.description: Mapping[str, Any] = dict(description or {})
        self._recorder = NULL_RECORDER
        self._kind: EpisodeKind = "execution"
        self._option_id: str | None = None
        self._episode: int | None = None  # recorded episode index, None when not recording
        self._return = 0.0

    # -- properties ----------------------------------------------------------------------------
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

    # -- recording -------------------------------------------------------------------------------
    def set_recorder(
        self, recorder: Recorder, *, kind: EpisodeKind = "execution", option_id: str | None = None
    ) -> None:
        """Emit events of the following episodes to ``recorder``, labelled ``kind``."""
        self._recorder = recorder
        self._kind = kind
        self._option_id = option_id

    @property
    def recorder(self) -> Recorder:
        """Where the events of the following episodes go."""
        return self._recorder

    @property
    def episode_labels(self) -> tuple[EpisodeKind, str | None]:
        """The kind and option id the following episodes are recorded with."""
        return self._kind, self._option_id

    def set_option(self, option_id: str | None) -> None:
        """Label the following steps with ``option_id`` (the composed policy's active option)."""
        if option_id != self._option_id and self._episode is not None and option_id is not None:
            self._recorder.emit(
                OptionSwitched(self._episode, self.steps, option_id, self._option_id)
            )
        self._option_id = option_id

    def note_recovery(self, reason: str, state: int, option_ids: tuple[str, ...]) -> None:
        """Record that the executor planned again after this step (``option_ids``: the new plan,
        empty when none was found)."""
        if self._episode is not None:
            self._recorder.emit(
                RecoveryPlanned(self._episode, self.steps, reason, int(state), tuple(option_ids))
            )

    def abort(self, status: Status) -> None:
        """End the current episode now with ``status`` (e.g. a drift detected by an executor);
        the next ``step`` starts a new episode."""
        self._status = status
        self._reset_next_step = True
        if self._episode is not None:
            self._recorder.emit(EpisodeEnded(self._episode, status.value, self.steps, self._return))
            self._episode = None

    # -- dm_env interface ------------------------------------------------------------------------
    def reset(self) -> dm_env.TimeStep:
        if self._episode is not None:  # a recorded episode cut short by a reset
            self._recorder.emit(EpisodeEnded(self._episode, "abandoned", self.steps, self._return))
            self._episode = None
        time_step = super().reset()
        self._status = Status.RUNNING
        self._return = 0.0
        self._episode = None
        if self._recorder.active:
            index, recorded = self._recorder.next_episode(self._kind)
            if recorded:
                self._episode = index
                self._emit_start(index, time_step)
        return time_step

    def step(self, action: Any) -> dm_env.TimeStep:
        if self._reset_next_step:
            return self.reset()
        time_step = super().step(action)
        status = self._task.status(self._physics)
        if status is Status.RUNNING and time_step.last():
            status = Status.TIMEOUT
        self._status = status
        reward = float(time_step.reward or 0.0)
        self._return += reward
        if self._episode is not None:
            self._emit_step(action, time_step, reward)
        return time_step

    def _emit_start(self, index: int, time_step: dm_env.TimeStep) -> None:
        data = self._physics.data
        noise = self._task.noise
        self._recorder.emit(
            EpisodeStarted(
                episode=index,
                kind=self._kind,
                seeds=self._task.episode_seeds,
                environment=self.description,
                option_id=self._option_id,
                qpos=np.array(data.qpos),
                qvel=np.array(data.qvel),
                configuration=self._physics.configuration(),
                noise={"model": noise.model.name, "delta": noise.delta},
            )
        )

    def _emit_step(self, action: Any, time_step: dm_env.TimeStep, reward: float) -> None:
        assert self._episode is not None
        data = self._physics.data
        done = bool(time_step.last())
        self._recorder.emit(
            StepTaken(
                episode=self._episode,
                step=self.steps - 1,
                sim_time=float(data.time),
                action=np.array(getattr(self._task, "intended_change", action), dtype=float),
                target=self._physics.target(),
                qpos=np.array(data.qpos),
                qvel=np.array(data.qvel),
                configuration=self._physics.configuration(),
                reward=reward,
                done=done,
                option_id=self._option_id,
                distance_to_goal=self._task.goal.distance(self._physics),
            )
        )
        if done:
            self._recorder.emit(
                EpisodeEnded(self._episode, self._status.value, self.steps, self._return)
            )
            self._episode = None
