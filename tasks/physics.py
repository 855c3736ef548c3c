"""The dm_control ``Physics`` of a robot in a world: named questions plus the default controller.

:class:`RobotPhysics` answers the geometric questions tasks and planners ask (configuration,
velocity, goal-relevant position, collision) and runs the robot's default low-level controller
inside ``step``: the controller target lives in ``data.userdata`` (so it is part of the MuJoCo
state), and every ``controller_substeps`` physics steps the controller reads the measured state and
writes the actuator commands. A physics divergence is caught here: the state is rolled back to the
start of the control step and :attr:`RobotPhysics.divergence` says why, so the task can end the
episode as a failure instead of crashing the run.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.robot import Robot, RobotBinding
from sharp_mj.core.world import World

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
_WARNINGS = tuple(w for w in mujoco.mjtWarning.__members__ if w != "mjNWARNING")


class RobotPhysics(dm_mujoco.Physics):
    """Physics of one robot in one world. Build it with :meth:`from_world`."""

    _world: World
    _binding: RobotBinding
    _divergence: str | None

    @classmethod
    def from_world(cls, world: World) -> RobotPhysics:
        physics = cls.from_model(wrapper.MjModel(world.model))
        physics._attach(world)
        return physics

    def _attach(self, world: World) -> None:
        self._world = world
        self._binding = world.robot.bind(self.model.ptr)
        self._divergence = None
        self._floor = frozenset(np.atleast_1d(world.floor_geom).tolist())
        self._state = np.empty(mujoco.mj_stateSize(self.model.ptr, _STATE))
        self._dim = world.robot.dim

    def copy(self, share_model: bool = False) -> RobotPhysics:
        new = super().copy(share_model=share_model)
        assert isinstance(new, RobotPhysics)
        new._attach(self._world)
        new._divergence = self._divergence
        return new

    # -- identity ---------------------------------------------------------------------------
    @property
    def world(self) -> World:
        return self._world

    @property
    def robot(self) -> Robot:
        return self._world.robot

    @property
    def binding(self) -> RobotBinding:
        return self._binding

    # -- stepping with the default controller ----------------------------------------------------
    def reset(self, keyframe_id: int | None = None) -> None:
        super().reset(keyframe_id)
        self._divergence = None

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps, ticking the default controller on the way.

        Each tick is dm_control's legacy step of ``controller_substeps`` physics steps (``mj_step2``,
        ``mj_step``, then ``mj_step1``, so position-dependent fields such as contacts are current
        afterwards). Since ``mj_step1`` does not read the controls, a ``mj_step1`` followed by the
        next tick's ``mj_step2`` is one ``mj_step`` with the new controls set before it: the ticks
        of one call are ``mj_step2``, ``mj_step`` calls, and one ``mj_step1`` at the end, with the
        same states bit for bit and a third of the calls. A controller of the target alone
        (``state_feedback`` false) sets the controls once. A new MuJoCo warning after a tick
        counts as a divergence, as in dm_control's ``check_invalid_state``.
        """
        if nstep < 1:
            return
        model, data = self.model.ptr, self.data.ptr
        mujoco.mj_getState(model, data, self._state, _STATE)
        warnings = data.warning.number
        before = warnings.copy()
        unchanged = before.tobytes()
        k = self.robot.controller_substeps
        target = data.userdata[: self._dim]
        apply_control = self._binding.apply_control
        feedback = self._binding.state_feedback
        if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:  # no split step for RK4
            self._step_rk4(nstep, k, target)
            return
        apply_control(data, target)
        mujoco.mj_step2(model, data)
        done = 1
        while done < nstep:
            if done % k == 0:  # a controller tick
                if warnings.tobytes() != unchanged and self._diverged(before):
                    return
                if feedback:
                    apply_control(data, target)
            n = min(k - done % k, nstep - done)
            mujoco.mj_step(model, data, n)
            done += n
        mujoco.mj_step1(model, data)
        if warnings.tobytes() != unchanged:
            self._diverged(before)

    def _step_rk4(self, nstep: int, k: int, target: NDArray[np.float64]) -> None:
        model, data = self.model.ptr, self.data.ptr
        before = data.warning.number.copy()
        done = 0
        while done < nstep:
            n = min(k, nstep - done)
            self._binding.apply_control(data, target)
            mujoco.mj_step(model, data, n)
            done += n
            if self._diverged(before):
                return
        mujoco.mj_step1(model, data)

    def _diverged(self, before: NDArray[np.int32]) -> bool:
        """Whether MuJoCo raised a warning since ``before`` (its warning counts); if so, roll the
        state back to the start of the control step and say why in :attr:`divergence`."""
        model, data = self.model.ptr, self.data.ptr
        new = data.warning.number > before
        if not new.any():
            return False
        names = [w for w, flag in zip(_WARNINGS, new, strict=True) if flag]
        mujoco.mj_setState(model, data, self._state, _STATE)
        mujoco.mj_forward(model, data)
        self._divergence = f"Physics state is invalid. Warning(s) raised: {', '.join(names)}"
        return True

    def state_key(self) -> tuple[int, float, bytes, str | None]:
        """A key equal for equal simulation states of this physics (its identity, the time,
        the positions and the divergence): what a task caches a per-state answer under."""
        data = self.data.ptr
        return id(self), float(data.time), data.qpos.tobytes(), self._divergence

    @property
    def divergence(self) -> str | None:
        """Why the simulation diverged in this episode, or ``None``."""
        return self._divergence

    # -- named questions ---------------------------------------------------------------------
    def configuration(self) -> NDArray[np.float64]:
        """Measured configuration ``x``."""
        return self._binding.configuration(self.data.ptr)

    def velocity(self) -> NDArray[np.float64]:
        """Measured rate of each configuration DOF."""
        return self._binding.velocity(self.data.ptr)

    def target(self) -> NDArray[np.float64]:
        """The target the controller currently drives toward (after noise)."""
        return np.array(self.data.ptr.userdata[: self._dim])

    def set_target(self, q: ArrayLike) -> None:
        self.data.ptr.userdata[: self._dim] = np.asarray(q, dtype=float)

    def set_configuration(self, q: ArrayLike) -> None:
        """Place the robot at ``q`` at rest and hold it there (target = ``q``)."""
        self._binding.set_configuration(self.data.ptr, q)
        self.set_target(self.robot.normalize(q))
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    def state(self) -> NDArray[np.float64]:
        """A copy of the full integration state (positions, velocities, controller target)."""
        state = np.empty_like(self._state)
        mujoco.mj_getState(self.model.ptr, self.data.ptr, state, _STATE)
        return state

    def set_state(self, state: ArrayLike) -> None:
        """Restore a state taken with :meth:`state`; the clock restarts at zero (an episode that
        starts from it has its whole time limit)."""
        values = np.asarray(state, dtype=float)
        if values.shape != self._state.shape:
            raise ArgumentError(
                f"a state of this model has {self._state.size} values, got shape {values.shape}"
            )
        mujoco.mj_setState(self.model.ptr, self.data.ptr, values, _STATE)
        self.data.ptr.time = 0.0
        mujoco.mj_forward(self.model.ptr, self.data.ptr)

    def position(self) -> NDArray[np.float64]:
        """The point that goals constrain: ``(x, y)`` of a mobile base, the end effector of an arm."""
        if self.robot.kind == "arm":
            return np.array(self._binding.end_effector_position(self.data.ptr))
        return self.configuration()[:2]

    def in_collision(self) -> bool:
        """Whether the robot touches an obstacle (or, for an arm, itself); floor contacts excluded."""
        data = self.data.ptr
        if data.ncon == 0:
            return False
        floor = self._floor
        return any(a not in floor and b not in floor for a, b in data.contact.geom.tolist())
