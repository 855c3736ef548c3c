"""The ClearPath Husky A200-like skid-steer base: configuration ``(x, y, yaw)``.

The default controller is a closed-loop go-to-pose law on the measured chassis state, run once per
controller tick (every ``controller_substeps`` physics steps) with the target configuration
``(x*, y*, yaw*)`` in the world frame:

1. Position phase (target farther than :data:`ALIGN_DISTANCE`): turn toward the target point and
   drive at it, forward or backward, whichever needs the smaller turn. The speed is proportional
   to the distance along the heading (so a target to the side is first turned to) and capped by
   the braking distance and the top speed; a proportional loop on the measured forward speed
   sharpens the response.
2. Alignment phase (target within :data:`ALIGN_DISTANCE`): turn in place toward ``yaw*`` while
   still closing the distance along the heading; holding the position takes priority over turning.
   The switch between the phases is sharp on purpose: a blend would let the two turning demands
   balance at a pose that is neither.
3. Wheel speeds: a skid-steer base scrubs its wheels sideways when it turns, so in MuJoCo it yaws
   at only ~40 % of the rate the wheel-speed difference would give a differential drive. The law
   feeds the desired yaw rate forward through an effective track (the kinematic track divided by
   :data:`SCRUB_EFFICIENCY`, the idea of ``wheel_separation_multiplier`` in Clearpath's
   controller) and closes a proportional loop on the measured yaw rate. When a wheel would exceed
   its top speed in the position phase, turning keeps priority and the forward speed gives way,
   except where the base must turn in place while still moving (:data:`TURN_BRAKE_SPEED`): then
   it brakes first, since wheels spun against each other do not slow it and it would coast on.

"Reaching" a target means position within 0.05 m and yaw within 0.1 rad.
"""

from __future__ import annotations

import math
from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.robot import Dof, Footprint, Robot, RobotKind
from sharp_mj.robots_xml.wheeled import FreeBaseBinding, planar_dofs, to_body, wrap_angle

ROOT_JOINT = "husky_root"
WHEELS = ("front_left", "front_right", "rear_left", "rear_right")
WHEEL_JOINTS = tuple(f"husky_{w}_wheel" for w in WHEELS)
WHEEL_ACTUATORS = WHEEL_JOINTS

# Geometry and limits, as in husky.xml (sources cited there).
WHEEL_RADIUS = 0.1651  # [m], husky_description
TRACK = 0.5708  # [m], husky_description
WHEELBASE = 0.512  # [m], husky_description
LENGTH = 0.990  # [m], Husky datasheet (with bumpers)
WIDTH = 2 * (TRACK / 2 + 0.05715)  # [m], outer faces of the wheels in the model (datasheet: 0.670)
MAX_SPEED = 1.0  # [m/s], Husky datasheet
MAX_WHEEL_SPEED = MAX_SPEED / WHEEL_RADIUS  # [rad/s], the wheel actuators' ctrlrange
NOMINAL_HEIGHT = 0.13215  # [m], chassis frame height at rest on the floor (measured in MuJoCo)

# Controller gains (tuned in MuJoCo; see docs/robots.md).
SPEED_GAIN = 15.0  # [1/s], forward speed per metre of distance along the heading
BRAKING = 5.5  # [m/s^2], planned deceleration (wheel friction 0.6 allows 5.9)
SPEED_FEEDBACK_GAIN = 1.0  # [-], proportional forward-speed feedback
HEADING_GAIN = 12.0  # [1/s], yaw rate per radian of heading error toward the target point
YAW_GAIN = 12.0  # [1/s], yaw rate per radian of yaw error in the alignment phase
MAX_YAW_RATE = 2.0  # [rad/s], husky_control angular max_velocity
YAW_RATE_GAIN = 1.5  # [-], proportional yaw-rate feedback on top of the feed-forward
SCRUB_EFFICIENCY = 0.4  # [-], measured yaw rate / kinematic yaw rate when turning in place
ALIGN_DISTANCE = 0.04  # [m], below this the yaw target takes over
# While driving, turning may take a share of the wheel-speed range that grows with the heading error:
# at least DRIVE_TURN_SHARE, all of it from DRIVE_HEADING on. Small heading errors (those the
# control noise causes) are then corrected while the base keeps moving instead of stopping it.
DRIVE_HEADING = 0.5  # [rad]
DRIVE_TURN_SHARE = 0.35  # [-]
# A base that must turn in place (heading error of DRIVE_HEADING or more) while still moving faster
# than this brakes first: spinning its wheels against each other brakes it not at all, so it would
# coast on while turning (docs/robots.md).
TURN_BRAKE_SPEED = 0.1  # [m/s]


class HuskyBinding(FreeBaseBinding):
    def __init__(self, robot: Husky, model: mujoco.MjModel) -> None:
        super().__init__(
            robot,
            model,
            root_joint=ROOT_JOINT,
            rest_joints=WHEEL_JOINTS,
            nominal_height=NOMINAL_HEIGHT,
        )
        self._act = np.array([model.actuator(a).id for a in WHEEL_ACTUATORS], dtype=int)
        self.bind_ctrl(self._act)

    def wheel_speeds(
        self, data: mujoco.MjData, x: float, y: float, yaw: float
    ) -> tuple[float, float]:
        """``(left, right)`` wheel speeds in [rad/s] toward the target ``(x, y, yaw)``: the law of
        the module docstring, in scalar arithmetic (it runs at every controller tick)."""
        px, py, heading, forward_speed, _, measured_yaw_rate = self.measure(data)
        ahead, left = to_body(px, py, heading, x, y)
        distance = math.hypot(ahead, left)
        yaw_error = wrap_angle(yaw - heading)

        # Heading error toward the target point, driving forward or backward.
        heading_error = math.atan2(left, ahead)
        if heading_error > math.pi / 2:
            heading_error -= math.pi
        elif heading_error < -math.pi / 2:
            heading_error += math.pi
        aligning = distance < ALIGN_DISTANCE
        yaw_rate = YAW_GAIN * yaw_error if aligning else HEADING_GAIN * heading_error
        yaw_rate = min(max(yaw_rate, -MAX_YAW_RATE), MAX_YAW_RATE)
        # Proportional on the distance along the heading, capped by the speed from which the
        # base can still brake to a stop at the target.
        speed = min(SPEED_GAIN * abs(ahead), math.sqrt(2 * BRAKING * abs(ahead)), MAX_SPEED)
        speed = math.copysign(speed, ahead)
        speed += SPEED_FEEDBACK_GAIN * (speed - forward_speed)

        # Scrub compensation: feed-forward through the effective track plus yaw-rate feedback.
        yaw_cmd = yaw_rate + YAW_RATE_GAIN * (yaw_rate - measured_yaw_rate)
        half_diff = yaw_cmd * TRACK / (2 * SCRUB_EFFICIENCY)
        speed = min(max(speed, -MAX_SPEED), MAX_SPEED)
        # Turning in place while still moving: braking to a stop comes first.
        braking = (
            not aligning
            and abs(heading_error) >= DRIVE_HEADING
            and abs(forward_speed) > TURN_BRAKE_SPEED
        )
        if braking:
            speed = min(max(-SPEED_FEEDBACK_GAIN * forward_speed, -MAX_SPEED), MAX_SPEED)
        if aligning or braking:  # holding the position, or stopping, comes first
            room = MAX_SPEED - abs(speed)
            half_diff = min(max(half_diff, -room), room)
        else:  # driving: turning toward the target comes first, unless the heading is nearly right
            share = min(1.0, max(DRIVE_TURN_SHARE, abs(heading_error) / DRIVE_HEADING))
            budget = MAX_SPEED * share
            half_diff = min(max(half_diff, -budget), budget)
            room = MAX_SPEED - abs(half_diff)
            speed = min(max(speed, -room), room)
        return (speed - half_diff) / WHEEL_RADIUS, (speed + half_diff) / WHEEL_RADIUS

    def control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> NDArray[np.float64]:
        left, right = self.wheel_speeds(data, *target[:3].tolist())
        ctrl = np.zeros(self.model.nu)
        ctrl[self._act] = (left, right, left, right)  # WHEELS order
        return ctrl

    def apply_control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> None:
        left, right = self.wheel_speeds(data, *target[:3].tolist())
        self.write_ctrl(data, (left, right, left, right))


class Husky(Robot):
    """ClearPath Husky A200-like skid-steer base.

    Step bounds: 0.1 m per 0.1 s control step is the datasheet top speed of 1.0 m/s; 0.2 rad per
    step is the 2.0 rad/s limit of Clearpath's velocity controller. Streaming full-bound steps
    from the measured configuration, the model advances ~0.073 m or turns ~0.13 rad per step
    (it turns in place at up to ~1.4 rad/s with the MuJoCo scrubbing).
    """

    name: ClassVar[str] = "husky"
    kind: ClassVar[RobotKind] = "planar"
    dofs: ClassVar[tuple[Dof, ...]] = planar_dofs(0.1, 0.2)
    timestep: ClassVar[float] = 0.005
    control_period: ClassVar[float] = 0.1
    controller_substeps: ClassVar[int] = 2
    default_noise: ClassVar[float] = 0.5
    footprint: ClassVar[Footprint | None] = Footprint(LENGTH, WIDTH)
    root_body: ClassVar[str] = "husky"
    xml_file: ClassVar[str] = "husky.xml"

    def required_names(self) -> tuple[tuple[str, str], ...]:
        return (
            ("body", self.root_body),
            ("joint", ROOT_JOINT),
            *(("joint", j) for j in WHEEL_JOINTS),
            *(("actuator", a) for a in WHEEL_ACTUATORS),
        )

    def bind(self, model: mujoco.MjModel) -> HuskyBinding:
        return HuskyBinding(self, model)
