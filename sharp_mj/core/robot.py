"""Robots: configuration spaces, MJCF models, default low-level controllers.

A :class:`Robot` describes one robot independently of any world: its configuration DOFs, the
per-step bound on a control action ``u`` (the intended change of each DOF, paper Sec. 2), the
control period, the MJCF file, and (for planar robots) its footprint. :meth:`Robot.bind` ties it to
a compiled :class:`mujoco.MjModel` that contains it and gives a :class:`RobotBinding`, which reads
and writes the configuration in an :class:`mujoco.MjData` and runs the default controller.

Contact convention (every robot MJCF follows it): robot geoms use ``contype=2 conaffinity=1``,
obstacles and the floor ``contype=1 conaffinity=2``, so the robot touches obstacles and the floor
but not itself. A robot whose links may hit each other (the arm) adds bit 4 to both fields of those
geoms and lists ``<exclude>`` pairs for links that touch by design.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ModelError

RobotKind = Literal["planar", "arm"]

ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1
OBSTACLE_CONTYPE = 1
OBSTACLE_CONAFFINITY = 2


@dataclass(frozen=True)
class Dof:
    """One configuration degree of freedom.

    Attributes:
        name: Name of the DOF in the configuration vector (``"x"``, ``"yaw"``, ``"elbow_flex"``).
        step_bound: Largest ``|u|`` per control step, in [m] or [rad].
        lower: Lower limit of the DOF; ``-inf`` where the world bounds it (planar position).
        upper: Upper limit of the DOF.
        angular: Whether the DOF is an angle that wraps around at ``+-pi`` (yaw).
    """

    name: str
    step_bound: float
    lower: float = -math.inf
    upper: float = math.inf
    angular: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_bound) and self.step_bound > 0):
            raise ModelError(
                f"DOF {self.name!r}: step_bound must be positive, got {self.step_bound}"
            )
        if not self.lower < self.upper:
            raise ModelError(
                f"DOF {self.name!r}: need lower < upper, got {self.lower}, {self.upper}"
            )


@dataclass(frozen=True)
class Footprint:
    """Planar footprint of a mobile base, centred on its configuration point.

    Attributes:
        length: Extent along the robot's heading, in [m] (the diameter for a disc).
        width: Extent across the heading, in [m].
        disc: Whether the footprint is a disc of diameter ``length``.
    """

    length: float
    width: float
    disc: bool = False

    @property
    def circumscribed_radius(self) -> float:
        """Radius of the smallest disc around the configuration point that holds the robot."""
        return self.length / 2 if self.disc else math.hypot(self.length, self.width) / 2

    @property
    def inscribed_radius(self) -> float:
        """Radius of the largest disc around the configuration point inside the robot."""
        return min(self.length, self.width) / 2


class RobotBinding(abc.ABC):
    """A robot tied to one compiled model: addresses resolved once, used in hot loops."""

    def __init__(self, robot: Robot, model: mujoco.MjModel) -> None:
        self.robot = robot
        self.model = model
        missing = [n for n in robot.required_names() if _find(model, *n) is None]
        if missing:
            raise ModelError(
                f"robot {robot.name!r}: the model lacks "
                + ", ".join(f"{k} {v!r}" for k, v in missing)
            )
        root = model.body(robot.root_body).id
        bodies = [b for b in range(model.nbody) if _has_ancestor(model, b, root)]
        self.body_ids: NDArray[np.int64] = np.asarray(bodies, dtype=np.int64)
        self.geom_ids: NDArray[np.int64] = np.flatnonzero(np.isin(model.geom_bodyid, self.body_ids))

    @abc.abstractmethod
    def configuration(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """The measured configuration ``x``."""

    @abc.abstractmethod
    def velocity(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """The measured rate of change of each configuration DOF."""

    @abc.abstractmethod
    def set_configuration(self, data: mujoco.MjData, q: ArrayLike) -> None:
        """Place the robot at configuration ``q`` at rest (positions only; call a forward pass
        or ``mj_kinematics`` afterwards where derived quantities are needed)."""

    #: Whether :meth:`control` reads the measured state, so that it runs at every controller
    #: tick; a law of the target alone (position servos) is applied once per control step.
    state_feedback: ClassVar[bool] = True

    @abc.abstractmethod
    def control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuator commands (``model.nu``) driving the robot toward ``target`` from its measured
        state; the default low-level controller, called once per controller tick."""

    def apply_control(self, data: mujoco.MjData, target: NDArray[np.float64]) -> None:
        """Write :meth:`control`'s commands into ``data.ctrl``, equal bit for bit. The physics
        step calls this at every tick; bindings override it with a version that allocates
        nothing."""
        data.ctrl[:] = self.control(data, target)

    def end_effector_position(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """World position of the end effector (arms); needs current kinematics in ``data``."""
        raise ModelError(f"robot {self.robot.name!r} has no end effector")


class Robot(abc.ABC):
    """A robot type. Subclasses set the class attributes and implement :meth:`bind`.

    Attributes:
        name: Registry name (``"husky"``).
        kind: ``"planar"`` for mobile bases on a map, ``"arm"`` for a fixed-base manipulator.
        dofs: The configuration DOFs, in configuration-vector order.
        timestep: Physics time step in [s].
        control_period: Duration of one control step in [s]; a multiple of ``timestep``.
        controller_substeps: Physics steps per controller tick (the controller's rate is
            ``1 / (controller_substeps * timestep)``).
        default_noise: Default noise radius ``delta`` as a fraction of the step bound.
        footprint: Planar footprint, for planar robots.
        turning_radius: Tightest turning radius of a planar base with a yaw DOF [m]; ``0`` for
            bases that turn in place (option guides of car-like bases use Reeds-Shepp curves).
        pursuit_distance: A car's controller steers toward a target nearer than this [m] as if
            it lay this far in the target's direction (:meth:`pursuit_curvature`).
        learning_profile: The learning profile a solve uses unless told otherwise, where the one
            measured best for this robot differs from its kind's (``None``: the kind's).
        root_body: Name of the robot's root body in its MJCF.
        xml_file: File name of the MJCF inside ``sharp_mj.robots_xml``.
    """

    name: ClassVar[str]
    kind: ClassVar[RobotKind]
    dofs: ClassVar[tuple[Dof, ...]]
    timestep: ClassVar[float] = 0.005
    control_period: ClassVar[float] = 0.1
    controller_substeps: ClassVar[int] = 2
    default_noise: ClassVar[float] = 0.5
    footprint: ClassVar[Footprint | None] = None
    turning_radius: ClassVar[float] = 0.0
    pursuit_distance: ClassVar[float] = 0.0
    learning_profile: ClassVar[str | None] = None
    root_body: ClassVar[str]
    xml_file: ClassVar[str]

    # -- description -------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of configuration DOFs."""
        return len(self.dofs)

    @property
    def dof_names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dofs)

    def pursuit_curvature(self, left: float, distance: float) -> float:
        """The curvature a car's controller asks for toward a target ``distance`` [m] away and
        ``left`` of its heading (the car's frame): the arc tangent to the heading through the
        target, or through the point ``pursuit_distance`` away in the target's direction when the
        target is nearer. A step's target lies one step (0.1 m) away, where a few centimetres of
        noise sideways would otherwise ask for full lock (docs/robots.md)."""
        if distance == 0.0:
            return 0.0
        return 2.0 * left / (distance * max(distance, self.pursuit_distance))

    @property
    def step_bound(self) -> NDArray[np.float64]:
        """Per-DOF bound on ``|u|``."""
        return np.array([d.step_bound for d in self.dofs])

    @property
    def lower(self) -> NDArray[np.float64]:
        return np.array([d.lower for d in self.dofs])

    @property
    def upper(self) -> NDArray[np.float64]:
        return np.array([d.upper for d in self.dofs])

    @property
    def angular(self) -> NDArray[np.bool_]:
        return np.array([d.angular for d in self.dofs])

    @property
    def n_sub_steps(self) -> int:
        """Physics steps per control step."""
        n = round(self.control_period / self.timestep)
        if n < 1 or abs(n * self.timestep - self.control_period) > 1e-9:
            raise ModelError(
                f"robot {self.name!r}: control_period {self.control_period} s is not a multiple of "
                f"the timestep {self.timestep} s"
            )
        if n % self.controller_substeps:
            raise ModelError(
                f"robot {self.name!r}: {n} physics steps per control step is not a multiple of "
                f"controller_substeps={self.controller_substeps}"
            )
        return n

    def xml_path(self) -> Path:
        """Path of the robot's MJCF file: ``xml_file`` itself when absolute (a plugin's robot),
        otherwise the file of that name shipped in ``sharp_mj.robots_xml``."""
        from importlib import resources

        if Path(self.xml_file).is_absolute():
            path = Path(self.xml_file)
        else:
            path = Path(str(resources.files("sharp_mj.robots_xml").joinpath(self.xml_file)))
        if not path.is_file():
            raise ModelError(f"robot {self.name!r}: MJCF file {path} not found")
        return path

    def spec(self) -> mujoco.MjSpec:
        """A fresh :class:`mujoco.MjSpec` of the robot alone."""
        return mujoco.MjSpec.from_file(str(self.xml_path()))

    def required_names(self) -> tuple[tuple[str, str], ...]:
        """``(kind, name)`` pairs the MJCF must define; checked when binding."""
        return (("body", self.root_body),)

    # -- configuration arithmetic --------------------------------------------------------------
    def difference(self, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
        """``a - b`` per DOF, with angular DOFs wrapped to ``[-pi, pi)``."""
        d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
        ang = self.angular
        if ang.any():
            d[..., ang] = (d[..., ang] + np.pi) % (2 * np.pi) - np.pi
        return d

    def normalize(self, q: ArrayLike) -> NDArray[np.float64]:
        """Wrap angular DOFs to ``[-pi, pi)`` and clip bounded DOFs to their limits."""
        q = np.array(q, dtype=float)
        if q.shape == (len(self.dofs),):  # one configuration: the same arithmetic on floats
            values = q.tolist()
            for i, dof in enumerate(self.dofs):
                v = values[i]
                if dof.angular:
                    v = (v + math.pi) % (2 * math.pi) - math.pi
                values[i] = min(max(v, dof.lower), dof.upper)
            return np.array(values)
        ang = self.angular
        if ang.any():
            q[..., ang] = (q[..., ang] + np.pi) % (2 * np.pi) - np.pi
        return np.clip(q, self.lower, self.upper)

    def clip_action(self, u: ArrayLike) -> NDArray[np.float64]:
        """``u`` clipped to the per-step bounds."""
        u = np.asarray(u, dtype=float)
        if u.shape == (len(self.dofs),):  # one action: the same arithmetic on floats
            return np.array(
                [
                    min(max(v, -d.step_bound), d.step_bound)
                    for v, d in zip(u.tolist(), self.dofs, strict=True)
                ]
            )
        b = self.step_bound
        return np.clip(u, -b, b)

    @abc.abstractmethod
    def bind(self, model: mujoco.MjModel) -> RobotBinding:
        """Resolve the robot's joints and actuators in a compiled model that contains it."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, dofs={self.dof_names})"


def _find(model: mujoco.MjModel, kind: str, name: str) -> int | None:
    obj = mujoco.mj_name2id(model, getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}"), name)
    return None if obj < 0 else obj


def _has_ancestor(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return root == 0 and body == 0


def yaw_quaternion(yaw: float) -> NDArray[np.float64]:
    """MuJoCo ``(w, x, y, z)`` quaternion of a rotation by ``yaw`` about +z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def quaternion_yaw(quat: ArrayLike) -> float:
    """Yaw angle about +z of a MuJoCo ``(w, x, y, z)`` quaternion."""
    w, x, y, z = np.asarray(quat, dtype=float)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
