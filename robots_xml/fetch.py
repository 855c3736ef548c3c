"""The Fetch-like manipulator: torso lift plus a 7-DOF arm on a static base, configuration in R^8.

Kinematics, joint ranges and velocity limits follow the public ``fetch_description`` URDF (see the
header of ``fetch.xml``); the continuous roll joints are limited to ``+-pi``. Each configuration
joint has a MuJoCo position servo; the arm bodies are gravity-compensated (``gravcomp="1"``), so a
servo holds its set-point without steady-state sag. The default controller sends the target
configuration, clipped to the joint ranges, as the servos' set-points: the arm closes the loop
through the servos and reaches a target one step bound away within one control period.

Step bounds are the URDF velocity limits times the control period (0.1 s).
"""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.robot import Dof, Footprint, Robot, RobotBinding, RobotKind

JOINTS = (
    "torso_lift",
    "shoulder_pan",
    "shoulder_lift",
    "upperarm_roll",
    "elbow_flex",
    "forearm_roll",
    "wrist_flex",
    "wrist_roll",
)
ACTUATORS = tuple(f"{j}_servo" for j in JOINTS)
EE_SITE = "ee"
GRIPPER_GEOMS = ("gripper_palm", "l_gripper_finger", "r_gripper_finger")

CONTROL_PERIOD = 0.1  # [s]
# URDF velocity limits, [m/s] for torso_lift and [rad/s] for the arm joints.
VELOCITY_LIMITS = (0.1, 1.256, 1.454, 1.571, 1.521, 1.571, 2.268, 2.268)
# URDF joint ranges; the roll joints (continuous in the URDF) get +-pi.
PI = 3.14159
JOINT_RANGES = (
    (0.0, 0.38615),
    (-1.6056, 1.6056),
    (-1.221, 1.518),
    (-PI, PI),
    (-2.251, 2.251),
    (-PI, PI),
    (-2.16, 2.16),
    (-PI, PI),
)

# A bent-arm "ready" pose: torso half up, arm swung to the right (pan -1.2 rad), upper arm raised,
# elbow and wrist bent, gripper near level at about (0.35, -0.81, 0.89) m. Collision-free alone
# and in M1 and M2 (clearance >= 0.13 m), at least 0.4 rad (0.18 m for the torso) away from every
# joint limit, and not singular (elbow and wrist flexed, so no two roll axes line up).
NOMINAL_Q: tuple[float, ...] = (0.2, -1.2, -0.7, 0.0, 1.8, 0.0, -1.0, 0.0)


class FetchBinding(RobotBinding):
    """The Fetch robot in a compiled model: joint, actuator and site addresses resolved once."""

    state_feedback = False  # position set-points: the servos close the loop inside MuJoCo

    def __init__(self, robot: Fetch, model: mujoco.MjModel) -> None:
        super().__init__(robot, model)
        self._qadr = np.array([model.joint(j).qposadr[0] for j in JOINTS])
        self._vadr = np.array([model.joint(j).dofadr[0] for j in JOINTS])
        self._act = np.array([model.actuator(a).id for a in ACTUATORS])
        self._ee = model.site(EE_SITE).id
        self._lower = robot.lower
        self._upper = robot.upper
        self._scratch: mujoco.MjData | None = None
        ranges = model.jnt_range[[model.joint(j).id for j in JOINTS]]
        if not np.allclose(ranges, np.c_[self._lower, self._upper], atol=1e-6):
            raise ModelError(
                f"robot 'fetch': joint ranges in the model {ranges.tolist()} differ from the DOF "
                f"limits {np.c_[self._lower, self._upper].tolist()} (degrees instead of radians?)"
            )

    def configuration(self, data: mujoco.MjData) -> NDArray[np.float64]:
        return data.qpos[self._qadr].copy()

    def velocity(self, data: mujoco.MjData) -> NDArray[np.float64]:
        return data.qvel[self._vadr].copy()

    def set_configuration(self, data: mujoco.MjData, q: ArrayLike) -> None:
        """Place the arm at ``q`` at rest, with the servos' set-points at ``q`` (so it holds)."""
        q = np.asarray(q, dtype=float)[: len(JOINTS)]
        data.qpos[self._qadr] = q
        data.qvel[self._vadr] = 0.0
        data.ctrl[self._act] = np.clip(q, self._lower, self._upper)

    def control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> NDArray[np.float64]:
        """Position set-points: ``target`` clipped to the joint ranges (in [m] and [rad])."""
        ctrl = np.zeros(self.model.nu)
        ctrl[self._act] = np.clip(target[: len(JOINTS)], self._lower, self._upper)
        return ctrl

    def end_effector_position(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """World position of the ``ee`` site in [m]; valid after ``mj_kinematics`` or a step."""
        return data.site_xpos[self._ee].copy()

    def end_effector_rotation(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """World orientation of the ``ee`` site as a 3x3 rotation matrix (x = gripper axis)."""
        return data.site_xmat[self._ee].reshape(3, 3).copy()

    def end_effector_at(self, q: ArrayLike) -> NDArray[np.float64]:
        """Forward kinematics: the ``ee`` position in [m] at configuration ``q``.

        Uses a private :class:`mujoco.MjData`, so no simulation state is touched.
        """
        if self._scratch is None:
            self._scratch = mujoco.MjData(self.model)
        self.set_configuration(self._scratch, q)
        mujoco.mj_kinematics(self.model, self._scratch)
        return self.end_effector_position(self._scratch)


class Fetch(Robot):
    """Fetch-like 8-DOF manipulator with a static base (paper Sec. 4: the Fetch robot)."""

    name: ClassVar[str] = "fetch"
    kind: ClassVar[RobotKind] = "arm"
    dofs: ClassVar[tuple[Dof, ...]] = tuple(
        Dof(j, round(v * CONTROL_PERIOD, 6), lo, hi)
        for j, v, (lo, hi) in zip(JOINTS, VELOCITY_LIMITS, JOINT_RANGES, strict=True)
    )
    timestep: ClassVar[float] = 0.005
    control_period: ClassVar[float] = CONTROL_PERIOD
    controller_substeps: ClassVar[int] = 2
    # A quarter of a step: at half a step (the bases' default) one shoulder step's noise moves
    # the gripper about 5 cm, as much as the clearance inside M1's compartments; see
    # docs/noise.md (tools/arm_noise_calibration.py).
    default_noise: ClassVar[float] = 0.25
    footprint: ClassVar[Footprint | None] = None
    root_body: ClassVar[str] = "base_link"
    xml_file: ClassVar[str] = "fetch.xml"

    def required_names(self) -> tuple[tuple[str, str], ...]:
        return (
            ("body", self.root_body),
            *(("joint", j) for j in JOINTS),
            *(("actuator", a) for a in ACTUATORS),
            ("site", EE_SITE),
            *(("geom", g) for g in GRIPPER_GEOMS),
        )

    def bind(self, model: mujoco.MjModel) -> FetchBinding:
        return FetchBinding(self, model)
