"""The holonomic point robot: a disc of radius 0.2 m with configuration ``(x, y)``."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.robot import Dof, Footprint, Robot, RobotBinding, RobotKind

JOINTS = ("x", "y")
ACTUATORS = ("vx", "vy")
DISC_GEOM = "point_disc"

RADIUS = 0.2  # [m], as specified
MAX_SPEED = 2.0  # [m/s] per axis, the velocity servos' ctrlrange
POSITION_GAIN = 40.0  # [1/s], proportional gain of the position loop


class PointBinding(RobotBinding):
    def __init__(self, robot: Point, model: mujoco.MjModel) -> None:
        super().__init__(robot, model)
        self._qadr = np.array([model.joint(j).qposadr[0] for j in JOINTS])
        self._vadr = np.array([model.joint(j).dofadr[0] for j in JOINTS])
        self._act = np.array([model.actuator(a).id for a in ACTUATORS])
        self._pairs = [(int(i), int(a)) for i, a in zip(self._qadr, self._act, strict=True)]
        if model.nu != len(ACTUATORS):
            raise ModelError(f"robot 'point': the model has {model.nu} actuators, expected 2")

    def configuration(self, data: mujoco.MjData) -> NDArray[np.float64]:
        return data.qpos[self._qadr].copy()

    def velocity(self, data: mujoco.MjData) -> NDArray[np.float64]:
        return data.qvel[self._vadr].copy()

    def set_configuration(self, data: mujoco.MjData, q: ArrayLike) -> None:
        data.qpos[self._qadr] = np.asarray(q, dtype=float)[:2]
        data.qvel[self._vadr] = 0.0

    def control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> NDArray[np.float64]:
        ctrl = np.zeros(self.model.nu)
        error = target[:2] - data.qpos[self._qadr]
        ctrl[self._act] = np.clip(POSITION_GAIN * error, -MAX_SPEED, MAX_SPEED)
        return ctrl

    def apply_control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> None:
        qpos, ctrl = data.qpos, data.ctrl
        for k, (i, a) in enumerate(self._pairs):
            v = POSITION_GAIN * (float(target[k]) - float(qpos[i]))
            ctrl[a] = MAX_SPEED if v > MAX_SPEED else -MAX_SPEED if v < -MAX_SPEED else v


class Point(Robot):
    name: ClassVar[str] = "point"
    kind: ClassVar[RobotKind] = "planar"
    dofs: ClassVar[tuple[Dof, ...]] = (Dof("x", 0.1), Dof("y", 0.1))
    timestep: ClassVar[float] = 0.005
    control_period: ClassVar[float] = 0.1
    controller_substeps: ClassVar[int] = 2
    default_noise: ClassVar[float] = 0.5
    footprint: ClassVar[Footprint | None] = Footprint(2 * RADIUS, 2 * RADIUS, disc=True)
    root_body: ClassVar[str] = "point"
    xml_file: ClassVar[str] = "point.xml"

    def required_names(self) -> tuple[tuple[str, str], ...]:
        return (
            ("body", self.root_body),
            *(("joint", j) for j in JOINTS),
            *(("actuator", a) for a in ACTUATORS),
            ("geom", DISC_GEOM),
        )

    def bind(self, model: mujoco.MjModel) -> PointBinding:
        return PointBinding(self, model)
