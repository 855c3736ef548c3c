"""The AgileX Limo-like car with Ackermann steering: configuration ``(x, y, yaw)``.

The configuration point is the chassis centre, midway between the axles. The default controller
is a closed-loop pursuit law on the measured chassis state, run once per controller tick with the
target configuration ``(x*, y*, yaw*)`` in the world frame:

1. Pursuit: the circle through the rear-axle centre, tangent to the heading, that puts the chassis
   centre on the target has curvature ``kappa = 2 * left / d**2`` (``left`` the target's lateral
   offset and ``d`` its distance from the centre, both in the chassis frame; the offset from the
   rear axle to the centre cancels). A target nearer than :data:`PURSUIT_DISTANCE` is pursued as
   if it lay that far in its direction, ``kappa = 2 * left / (d * PURSUIT_DISTANCE)``: a step's
   target is 0.1 m away, and its control noise sideways would otherwise ask for full lock at
   every step. The car drives along the arc, forward when the target is ahead,
   backward when it is behind, at a speed proportional to ``d`` and capped by the braking
   distance and the top speed.
2. Full lock: a target whose ``kappa`` (step 1) exceeds ``kappa_max`` cannot be reached on one
   arc. If the car is already rolling toward it and a full-lock arc passes within
   :data:`MANEUVER_DEPTH` of it, the car keeps going on full lock (this is how a lagging car
   catches up with a curve). The measured motion is the hysteresis: no controller state is kept.
3. Manoeuvre: otherwise the car drives the other way on full opposite lock, which turns its
   heading toward the target and moves away from it, until the target is reachable on an arc
   (a three-point turn for a target beside the car). On full lock the speed is capped at
   :data:`MANEUVER_SPEED`.
4. Hold: within :data:`HOLD_DISTANCE` the car only closes the distance along its heading with the
   wheels straight, so it does not shuffle back and forth for a small sideways error.
5. Actuation: the two front wheels steer to the Ackermann angles of ``kappa`` and each hub motor
   turns at the speed of its own wheel on that arc, so no wheel scrubs.

A car cannot turn in place, so "reaching" a target means its position within 0.05 m; the yaw is
whatever the arc into the target gives (``yaw*`` is not tracked). Within a control step a target
whose yaw change matches a 0.1 m arc (up to ``0.1 m / 0.434 m = 0.23 rad`` at full lock) is
consistent with the geometry.
"""

from __future__ import annotations

import math
from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.robot import Dof, Footprint, Robot, RobotKind
from sharp_mj.robots_xml.wheeled import FreeBaseBinding, planar_dofs, to_body

ROOT_JOINT = "limo_root"
STEER_JOINTS = ("limo_front_left_steer", "limo_front_right_steer")
WHEEL_JOINTS = (
    "limo_front_left_wheel",
    "limo_front_right_wheel",
    "limo_rear_left_wheel",
    "limo_rear_right_wheel",
)
STEER_ACTUATORS = STEER_JOINTS
WHEEL_ACTUATORS = WHEEL_JOINTS

# Geometry and limits, as in limo.xml (sources cited there).
WHEEL_RADIUS = 0.045  # [m], limo_description
WHEELBASE = 0.2  # [m], Limo specification
TRACK = 0.175  # [m], Limo specification
LENGTH = 0.322  # [m], Limo specification
WIDTH = 0.220  # [m], Limo specification
MAX_SPEED = 1.0  # [m/s], Limo specification
MAX_STEER = 0.523598767  # [rad], 30 deg steering hinge limit of limo_description
# Tightest arc: the inner front wheel at MAX_STEER (rear-axle curvature, [1/m]).
MAX_CURVATURE = math.tan(MAX_STEER) / (WHEELBASE + math.tan(MAX_STEER) * TRACK / 2)
# Curvature up to which a target counts as reachable on one arc: the car drives full lock ~5 %
# wider than MAX_CURVATURE (tyre slip, steering compliance; measured), plus a margin.
REACHABLE_CURVATURE = 0.8 * MAX_CURVATURE
NOMINAL_HEIGHT = 0.04487  # [m], chassis frame height at rest on the floor (measured in MuJoCo)

# Controller gains (tuned in MuJoCo; see docs/robots.md).
SPEED_GAIN = 15.0  # [1/s], speed per metre of distance to the target
BRAKING = 4.0  # [m/s^2], planned deceleration (wheel friction 0.8 allows ~7.8)
SPEED_FEEDBACK_GAIN = 0.5  # [-], proportional speed feedback
HOLD_DISTANCE = 0.03  # [m], below this the car only closes the distance along its heading
MANEUVER_DEPTH = 0.15  # [m], how far inside the tightest circle a target may be to keep going
ROLLING_SPEED = 0.05  # [m/s], speed above which the car counts as rolling toward the target
MANEUVER_SPEED = 0.6  # [m/s], top speed on full lock (precision over speed)
# [m], a nearer target is steered toward as if it lay this far in its direction (step 1 above)
PURSUIT_DISTANCE = 0.4


class LimoBinding(FreeBaseBinding):
    def __init__(self, robot: Limo, model: mujoco.MjModel) -> None:
        super().__init__(
            robot,
            model,
            root_joint=ROOT_JOINT,
            rest_joints=STEER_JOINTS + WHEEL_JOINTS,
            nominal_height=NOMINAL_HEIGHT,
        )
        self._steer = np.array([model.actuator(a).id for a in STEER_ACTUATORS], dtype=int)
        self._wheel = np.array([model.actuator(a).id for a in WHEEL_ACTUATORS], dtype=int)
        self.bind_ctrl(np.concatenate([self._steer, self._wheel]))
        # Top wheel-surface speed [m/s] the hub motors' ctrlrange allows.
        self._wheel_top = float(model.actuator_ctrlrange[self._wheel, 1].min()) * WHEEL_RADIUS

    def arc(self, data: mujoco.MjData, x: float, y: float) -> tuple[float, float]:
        """``(curvature, speed)`` toward the target point ``(x, y)``: steps 1-4 of the module
        docstring, in scalar arithmetic (it runs at every controller tick)."""
        px, py, heading, forward_speed, _, _ = self.measure(data)
        ahead, left = to_body(px, py, heading, x, y)
        distance = math.hypot(ahead, left)

        maneuvering = False
        if distance < HOLD_DISTANCE:
            curvature = 0.0
            reach = ahead
        else:
            curvature = self.robot.pursuit_curvature(left, distance)
            reach = math.copysign(distance, ahead)
            if abs(curvature) > REACHABLE_CURVATURE:  # tighter than the car turns
                maneuvering = True
                radius = 1.0 / REACHABLE_CURVATURE
                depth = radius - math.hypot(ahead, radius - abs(left))
                # Full lock passes close enough to keep going; hysteresis through the measured
                # motion: only a car already rolling toward the target keeps going on full lock.
                toward = forward_speed * ahead > 0 and abs(forward_speed) > ROLLING_SPEED
                if toward and depth < MANEUVER_DEPTH:
                    curvature = math.copysign(MAX_CURVATURE, left)
                else:  # back off on opposite lock, turning toward the target
                    curvature = -math.copysign(MAX_CURVATURE, left)
                    reach = -reach
        top = MANEUVER_SPEED if maneuvering else MAX_SPEED
        speed = min(SPEED_GAIN * abs(reach), math.sqrt(2 * BRAKING * abs(reach)), top)
        speed = math.copysign(speed, reach)
        speed += SPEED_FEEDBACK_GAIN * (speed - forward_speed)
        return curvature, min(max(speed, -MAX_SPEED), MAX_SPEED)

    def control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.actuation(*self.arc(data, float(target[0]), float(target[1])))

    def apply_control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> None:
        x, y = target[:2].tolist()
        self.write_ctrl(data, self.commands(*self.arc(data, x, y)))

    def commands(self, curvature: float, speed: float) -> tuple[float, ...]:
        """What :meth:`actuation` returns, in the order of its actuators: the two steering
        angles, then the four wheel speeds (:data:`STEER_ACTUATORS`, :data:`WHEEL_ACTUATORS`)."""
        half = curvature * TRACK / 2
        arm = curvature * WHEELBASE
        ratios = (math.hypot(1 - half, arm), math.hypot(1 + half, arm), 1 - half, 1 + half)
        # The outer wheel turns fastest; keep it within the hub motors' top speed.
        top = self._wheel_top / max(ratios)
        speed = min(max(speed, -top), top)
        return (
            math.atan2(arm, 1 - half),
            math.atan2(arm, 1 + half),
            *(speed * r / WHEEL_RADIUS for r in ratios),
        )

    def actuation(self, curvature: float, speed: float) -> NDArray[np.float64]:
        """Actuator commands that drive the rear-axle centre at ``speed`` [m/s] along an arc of
        ``curvature`` [1/m] (positive to the left): Ackermann steering angles and per-wheel
        speeds."""
        ctrl = np.zeros(self.model.nu)
        ctrl[self._ctrl_ids] = self.commands(curvature, speed)
        return ctrl


class Limo(Robot):
    """AgileX Limo-like Ackermann car.

    Step bounds: 0.1 m per 0.1 s control step is the 1 m/s top speed of the specification; 0.2 rad
    is about the yaw change of a 0.1 m arc at the tightest turning radius (0.434 m at the rear
    axle), so a full yaw step is what one step of travel can give.
    """

    name: ClassVar[str] = "limo"
    kind: ClassVar[RobotKind] = "planar"
    dofs: ClassVar[tuple[Dof, ...]] = planar_dofs(0.1, 0.2)
    timestep: ClassVar[float] = 0.005
    control_period: ClassVar[float] = 0.1
    controller_substeps: ClassVar[int] = 2
    default_noise: ClassVar[float] = 0.5
    footprint: ClassVar[Footprint | None] = Footprint(LENGTH, WIDTH)
    turning_radius: ClassVar[float] = 1.0 / REACHABLE_CURVATURE
    pursuit_distance: ClassVar[float] = PURSUIT_DISTANCE
    # Passes confirmed on fresh episodes: at least as reliable as the bases' fast-nstep on every
    # map measured, where a car's options pass on lucky evaluations (docs/option_learning.md).
    learning_profile: ClassVar[str | None] = "fast-nstep-confirmed"
    root_body: ClassVar[str] = "limo"
    xml_file: ClassVar[str] = "limo.xml"

    def required_names(self) -> tuple[tuple[str, str], ...]:
        return (
            ("body", self.root_body),
            ("joint", ROOT_JOINT),
            *(("joint", j) for j in STEER_JOINTS + WHEEL_JOINTS),
            *(("actuator", a) for a in STEER_ACTUATORS + WHEEL_ACTUATORS),
        )

    def bind(self, model: mujoco.MjModel) -> LimoBinding:
        return LimoBinding(self, model)
