"""Shared parts of the wheeled mobile bases (Husky, Limo): a chassis on a free joint.

A wheeled base's configuration is ``(x, y, yaw)`` of its chassis frame, read from the chassis' free
joint. :class:`FreeBaseBinding` reads and writes it, and gives the controllers a cheap view of the
measured planar state (:class:`PlanarState`). Angles follow the usual right-handed convention:
``yaw`` is measured about +z from the world x axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.robot import Dof, Robot, RobotBinding


def planar_dofs(step_xy: float, step_yaw: float) -> tuple[Dof, Dof, Dof]:
    """The ``(x, y, yaw)`` DOFs of a mobile base.

    Args:
        step_xy: Bound on ``|u|`` of ``x`` and of ``y`` per control step, in [m].
        step_yaw: Bound on ``|u|`` of ``yaw`` per control step, in [rad].
    """
    return (
        Dof("x", step_xy),
        Dof("y", step_xy),
        Dof("yaw", step_yaw, -math.pi, math.pi, angular=True),
    )


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped to ``[-pi, pi)`` in [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def to_body(x: float, y: float, yaw: float, px: float, py: float) -> tuple[float, float]:
    """World point ``(px, py)`` in the frame of a chassis at ``(x, y, yaw)``: ``(ahead, left)``
    in [m]."""
    dx, dy = px - x, py - y
    c, s = math.cos(yaw), math.sin(yaw)
    return c * dx + s * dy, -s * dx + c * dy


@dataclass(frozen=True)
class PlanarState:
    """Measured planar state of a chassis.

    Attributes:
        x: Position along world x in [m].
        y: Position along world y in [m].
        yaw: Heading in [rad], in ``[-pi, pi]``.
        forward_speed: Velocity along the heading in [m/s].
        lateral_speed: Velocity across the heading (positive to the left) in [m/s].
        yaw_rate: Rate of the heading in [rad/s].
    """

    x: float
    y: float
    yaw: float
    forward_speed: float
    lateral_speed: float
    yaw_rate: float

    def to_body(self, x: float, y: float) -> tuple[float, float]:
        """World point ``(x, y)`` in the chassis frame: ``(ahead, left)`` in [m]."""
        return to_body(self.x, self.y, self.yaw, x, y)


class FreeBaseBinding(RobotBinding):
    """A wheeled base whose chassis hangs on a free joint, bound to one compiled model.

    Args:
        robot: The robot.
        model: A compiled model that contains it.
        root_joint: Name of the chassis' free joint.
        rest_joints: Hinge joints (wheels, steering) that :meth:`set_configuration` puts at zero
            angle and zero speed.
        nominal_height: Height of the chassis frame above the floor when the base rests on its
            wheels, in [m].
    """

    def __init__(
        self,
        robot: Robot,
        model: mujoco.MjModel,
        *,
        root_joint: str,
        rest_joints: tuple[str, ...],
        nominal_height: float,
    ) -> None:
        super().__init__(robot, model)
        root = model.joint(root_joint)
        if int(root.type[0]) != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError(f"robot {robot.name!r}: joint {root_joint!r} is not a free joint")
        self._qadr = int(root.qposadr[0])
        self._vadr = int(root.dofadr[0])
        self._rest_qadr = np.array([model.joint(j).qposadr[0] for j in rest_joints], dtype=int)
        self._rest_vadr = np.array([model.joint(j).dofadr[0] for j in rest_joints], dtype=int)
        self.nominal_height = float(nominal_height)

    def bind_ctrl(self, actuators: NDArray[np.int64]) -> None:
        """Let :meth:`write_ctrl` write values in the order of ``actuators`` (ids); the model's
        other actuators, if any, are held at zero."""
        self._ctrl_ids = [int(i) for i in actuators]
        self._ctrl_rest = [i for i in range(self.model.nu) if i not in self._ctrl_ids]

    def write_ctrl(self, data: mujoco.MjData, values: tuple[float, ...]) -> None:
        """``data.ctrl`` as :meth:`control` returns it: ``values`` at the bound actuators, zero
        elsewhere."""
        ctrl = data.ctrl
        for i, value in zip(self._ctrl_ids, values, strict=True):
            ctrl[i] = value
        for i in self._ctrl_rest:
            ctrl[i] = 0.0

    def measure(self, data: mujoco.MjData) -> tuple[float, float, float, float, float, float]:
        """The fields of :meth:`state` as a tuple ``(x, y, yaw, forward_speed, lateral_speed,
        yaw_rate)``: what a controller tick reads, without building the dataclass."""
        a, v = self._qadr, self._vadr
        x, y, _, w, qx, qy, qz = data.qpos[a : a + 7].tolist()
        vx, vy, _, wx, wy, wz = data.qvel[v : v + 6].tolist()
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        # The free joint's angular velocity is in the chassis frame; the world z component is
        # the third row of the chassis rotation matrix times it.
        yaw_rate = (
            2.0 * (qx * qz - w * qy) * wx
            + 2.0 * (qy * qz + w * qx) * wy
            + (1.0 - 2.0 * (qx * qx + qy * qy)) * wz
        )
        c, s = math.cos(yaw), math.sin(yaw)
        return x, y, yaw, c * vx + s * vy, -s * vx + c * vy, yaw_rate

    def state(self, data: mujoco.MjData) -> PlanarState:
        """The measured planar state of the chassis."""
        return PlanarState(*self.measure(data))

    def configuration(self, data: mujoco.MjData) -> NDArray[np.float64]:
        a = self._qadr
        x, y, _, w, qx, qy, qz = data.qpos[a : a + 7].tolist()
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return np.array([x, y, yaw])

    def velocity(self, data: mujoco.MjData) -> NDArray[np.float64]:
        v = self._vadr
        return np.array([data.qvel[v], data.qvel[v + 1], self.measure(data)[5]])

    def set_configuration(self, data: mujoco.MjData, q: ArrayLike) -> None:
        """Put the chassis at ``(x, y)`` and the nominal height, level, heading ``yaw``, at rest;
        wheels and steering at zero angle, so the wheels rest on the floor without penetration
        bounce."""
        x, y, yaw = (float(c) for c in np.asarray(q, dtype=float)[:3])
        a, v = self._qadr, self._vadr
        half = 0.5 * yaw
        data.qpos[a : a + 7] = (x, y, self.nominal_height, math.cos(half), 0.0, 0.0, math.sin(half))
        data.qvel[v : v + 6] = 0.0
        data.qpos[self._rest_qadr] = 0.0
        data.qvel[self._rest_vadr] = 0.0
