"""The Husky and Limo mobile bases: MJCF hygiene, configuration IO, default controllers, collisions.

All tests run real MuJoCo physics without noise. Tolerances: the Husky reaches a target when its
position is within 0.05 m and its yaw within 0.1 rad; the Limo (a car, which cannot turn in place)
when its position is within 0.05 m.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.robot import ROBOT_CONAFFINITY, ROBOT_CONTYPE, Dof, Robot, RobotBinding
from sharp_mj.core.world import Box, Scene, World, build_world
from sharp_mj.robots_xml import get_robot

MOBILE = ("husky", "limo")
EMPTY = Scene("empty", (), (-5.0, 5.0, -5.0, 5.0))
POS_TOL = 0.05  # [m]
YAW_TOL = 0.1  # [rad]
PRIMITIVES = {
    int(g)
    for g in (
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_SPHERE,
    )
}
NAMED = (
    mujoco.mjtObj.mjOBJ_BODY,
    mujoco.mjtObj.mjOBJ_JOINT,
    mujoco.mjtObj.mjOBJ_GEOM,
    mujoco.mjtObj.mjOBJ_SITE,
    mujoco.mjtObj.mjOBJ_ACTUATOR,
    mujoco.mjtObj.mjOBJ_CAMERA,
    mujoco.mjtObj.mjOBJ_LIGHT,
)
COUNTS = {
    mujoco.mjtObj.mjOBJ_BODY: "nbody",
    mujoco.mjtObj.mjOBJ_JOINT: "njnt",
    mujoco.mjtObj.mjOBJ_GEOM: "ngeom",
    mujoco.mjtObj.mjOBJ_SITE: "nsite",
    mujoco.mjtObj.mjOBJ_ACTUATOR: "nu",
    mujoco.mjtObj.mjOBJ_CAMERA: "ncam",
    mujoco.mjtObj.mjOBJ_LIGHT: "nlight",
}


class Sim:
    """A robot in the empty world, stepped the way the task physics steps it."""

    def __init__(self, name: str, q0: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.robot: Robot = get_robot(name)
        self.world: World = build_world(self.robot, EMPTY)
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self.binding: RobotBinding = self.robot.bind(self.model)
        self.binding.set_configuration(self.data, q0)
        mujoco.mj_forward(self.model, self.data)

    def q(self) -> NDArray[np.float64]:
        return self.binding.configuration(self.data)

    def period(self, target: NDArray[np.float64]) -> NDArray[np.float64]:
        """One control period toward ``target``; the configuration at its end."""
        k = self.robot.controller_substeps
        for _ in range(self.robot.n_sub_steps // k):
            self.data.ctrl[:] = self.binding.control(self.data, target)
            mujoco.mj_step(self.model, self.data, k)
        return self.q()

    def hold(self, target: tuple[float, float, float], periods: int) -> NDArray[np.float64]:
        t = np.asarray(target, dtype=float)
        return np.array([self.period(t) for _ in range(periods)])


def errors(
    robot: Robot, traj: NDArray[np.float64], target: tuple[float, ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    err = robot.difference(traj, np.asarray(target, dtype=float))
    return np.hypot(err[:, 0], err[:, 1]), np.abs(err[:, 2])


# -- MJCF hygiene -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MOBILE)
def test_mjcf_loads_alone_and_binds(name: str) -> None:
    robot = get_robot(name)
    model = mujoco.MjModel.from_xml_path(str(robot.xml_path()))
    assert model.opt.timestep == pytest.approx(robot.timestep)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    binding = robot.bind(model)
    assert binding.geom_ids.size == np.count_nonzero(model.geom_bodyid > 0)


@pytest.mark.parametrize("name", MOBILE)
@pytest.mark.parametrize("in_world", [False, True], ids=["alone", "world"])
def test_every_element_named_and_primitive(name: str, in_world: bool) -> None:
    robot = get_robot(name)
    model = (
        build_world(robot, EMPTY).model
        if in_world
        else mujoco.MjModel.from_xml_path(str(robot.xml_path()))
    )
    unnamed = [
        (obj.name, i)
        for obj in NAMED
        for i in range(1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0, getattr(model, COUNTS[obj]))
        if not mujoco.mj_id2name(model, obj, i)
    ]
    assert unnamed == []
    assert model.nmesh == 0
    robot_geoms = model.geom_bodyid > 0
    assert {int(t) for t in model.geom_type[robot_geoms]} <= PRIMITIVES
    for kind, n in robot.required_names():
        assert mujoco.mj_name2id(model, getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}"), n) >= 0


@pytest.mark.parametrize("name", MOBILE)
def test_contact_convention(name: str) -> None:
    model = mujoco.MjModel.from_xml_path(str(get_robot(name).xml_path()))
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    assert colliding.any()
    assert np.all(model.geom_contype[colliding] == ROBOT_CONTYPE)
    assert np.all(model.geom_conaffinity[colliding] == ROBOT_CONAFFINITY)


@pytest.mark.parametrize("name", MOBILE)
def test_missing_actuator_is_reported(name: str) -> None:
    robot = get_robot(name)
    spec = robot.spec()
    victim = spec.actuators[0].name
    spec.delete(spec.actuators[0])
    with pytest.raises(ModelError, match=victim):
        robot.bind(spec.compile())


def test_dofs_and_timing() -> None:
    for name in MOBILE:
        robot = get_robot(name)
        assert robot.dofs == (
            Dof("x", 0.1),
            Dof("y", 0.1),
            Dof("yaw", 0.2, -math.pi, math.pi, angular=True),
        )
        assert (robot.timestep, robot.control_period, robot.controller_substeps) == (0.005, 0.1, 2)
        assert robot.n_sub_steps == 20
        assert robot.kind == "planar"
        assert robot.footprint is not None


# -- configuration IO ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MOBILE)
@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0), (1.5, -2.25, 3.1), (-3.0, 0.7, -2.9)])
def test_set_configuration_is_exact(name: str, q: tuple[float, float, float]) -> None:
    sim = Sim(name)
    sim.data.qvel[:] = 1.0
    sim.binding.set_configuration(sim.data, q)
    np.testing.assert_allclose(sim.q(), q, atol=1e-12)
    np.testing.assert_array_equal(sim.binding.velocity(sim.data), 0.0)
    assert not sim.data.qvel.any()


@pytest.mark.parametrize("name", MOBILE)
def test_rests_without_drift_or_bounce(name: str) -> None:
    q0 = (0.3, -0.2, 0.8)
    sim = Sim(name, q0)
    root = sim.model.jnt_qposadr[0]
    z0 = sim.data.qpos[root + 2]
    heights = []
    for _ in range(20):  # 2 s holding the start configuration
        sim.period(np.asarray(q0))
        heights.append(sim.data.qpos[root + 2])
    pos, yaw = errors(sim.robot, sim.q()[None], q0)
    assert pos[0] < 0.01 and yaw[0] < 0.01
    assert np.max(np.abs(np.asarray(heights) - z0)) < 1e-3


# -- controller: holding a target ------------------------------------------------------------------
@pytest.mark.parametrize(
    "target",
    [
        (1.0, 0.0, 0.0),
        (0.0, 0.0, math.pi / 2),
        (1.0, 1.0, math.pi / 4),
        (-1.0, 0.0, 0.0),
        (0.5, -0.8, 3.0),
        (0.0, 0.0, -3.1),
    ],
    ids=["ahead", "turn_in_place", "diagonal", "backwards", "behind_right", "about_turn"],
)
def test_husky_reaches_and_holds_target(target: tuple[float, float, float]) -> None:
    sim = Sim("husky")
    pos, yaw = errors(sim.robot, sim.hold(target, 60), target)
    reached = (pos < POS_TOL) & (yaw < YAW_TOL)
    assert reached[-10:].all(), f"final error {pos[-1]:.3f} m, {yaw[-1]:.3f} rad"


def test_husky_brakes_before_it_turns_in_place_at_speed() -> None:
    """Wheels spun against each other do not slow a skid-steer base: told to turn in place while
    driving at ~0.6 m/s, it brakes first instead of coasting on (0.22 m before the rule) into
    whatever lies ahead (docs/robots.md)."""
    sim = Sim("husky")
    ahead, beside = np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.1, 0.0])
    for _ in range(15):
        sim.period(sim.q() + ahead)
    assert sim.data.qvel[0] > 0.5
    x0 = sim.q()[0]
    traj = np.array([sim.period(sim.q() + beside) for _ in range(10)])
    assert traj[:, 0].max() - x0 < 0.12
    assert abs(traj[-1, 2]) > 0.8  # and then it turns (to drive there backwards)


@pytest.mark.parametrize(
    "target",
    [(1.0, 0.0, 0.0), (1.0, 0.5, 0.0), (0.6, -0.6, 0.0), (-0.8, 0.0, 0.0), (0.0, 0.5, 0.0)],
    ids=["ahead", "diagonal_left", "diagonal_right", "backwards", "beside"],
)
def test_limo_reaches_and_holds_target(target: tuple[float, float, float]) -> None:
    sim = Sim("limo")
    pos, _ = errors(sim.robot, sim.hold(target, 60), target)
    assert (pos[-10:] < POS_TOL).all(), f"final error {pos[-1]:.3f} m"


def test_limo_respects_steering_limits() -> None:
    sim = Sim("limo")
    steer = [sim.model.actuator(a).id for a in ("limo_front_left_steer", "limo_front_right_steer")]
    limit = sim.model.actuator_ctrlrange[steer, 1]
    for target in [(0.0, 0.3, 0.0), (0.2, -0.2, 0.0), (-0.1, 0.4, 0.0)]:
        ctrl = sim.binding.control(sim.data, np.asarray(target))
        assert np.all(np.abs(ctrl[steer]) <= limit + 1e-9)
        assert np.all(np.abs(ctrl) <= sim.model.actuator_ctrlrange[:, 1] + 1e-9)


def test_limo_steers_toward_a_one_step_target_in_proportion_to_its_offset() -> None:
    """A step's target lies 0.1 m ahead, and its sideways control noise is a few centimetres:
    the controller steers in proportion to the offset instead of on full lock (docs/robots.md)."""
    sim = Sim("limo")
    step = float(sim.robot.step_bound[0])
    curvatures = [sim.binding.arc(sim.data, step, left)[0] for left in (0.01, 0.02, 0.03)]
    top = 1.0 / sim.robot.turning_radius
    assert all(0.0 < k <= top for k in curvatures), curvatures
    assert curvatures[1] == pytest.approx(2 * curvatures[0], rel=0.05)
    assert sim.binding.arc(sim.data, step, -0.02)[0] == pytest.approx(-curvatures[1])


# -- controller: step sequences x <- x + u -------------------------------------------------------
def _guide_arc(radius: float, angle: float) -> NDArray[np.float64]:
    th = np.arange(0.0, angle, 0.01 / radius)
    return np.stack([radius * np.sin(th), radius * (1 - np.cos(th)), th], axis=1)


@pytest.mark.parametrize("name", MOBILE)
def test_full_steps_along_heading_track_a_straight_line(name: str) -> None:
    sim = Sim(name, (0.0, 0.0, 0.5))
    b = sim.robot.step_bound
    steps = []
    for _ in range(30):
        x = sim.q()
        u = np.array([b[0] * math.cos(0.5), b[1] * math.sin(0.5), 0.0])
        steps.append(sim.period(x + u))
    traj = np.asarray(steps)
    heading = np.array([math.cos(0.5), math.sin(0.5)])
    cross = traj[:, 0] * heading[1] - traj[:, 1] * heading[0]
    assert np.max(np.abs(cross)) < 0.01
    assert np.max(np.abs(sim.robot.difference(traj, traj * 0 + (0, 0, 0.5))[:, 2])) < 0.02
    progress = traj[-1, :2] @ heading / len(traj)
    assert progress > 0.05  # [m per step] of the 0.1 m bound


# The Husky corrects small heading errors while driving on (fast under control noise), so it
# swings a little wider on a tight 1 m arc.
@pytest.mark.parametrize(("name", "max_cross"), [("husky", 0.08), ("limo", 0.03)])
def test_steps_toward_a_guide_track_a_circle_arc(name: str, max_cross: float) -> None:
    """Each step aims ``u`` (clipped to the step bound) at the guide point 0.1 m past the
    nearest one, as an option policy following its guide would."""
    guide = _guide_arc(1.0, 6.0)
    sim = Sim(name, tuple(guide[0]))
    robot = sim.robot
    nearest = 0
    steps = []
    for _ in range(40):
        x = sim.q()
        dist = np.linalg.norm(guide[nearest : nearest + 50, :2] - x[:2], axis=1)
        nearest += int(np.argmin(dist))
        goal = guide[min(nearest + 10, len(guide) - 1)]
        steps.append(sim.period(robot.normalize(x + robot.clip_action(robot.difference(goal, x)))))
    traj = np.asarray(steps)
    cross = np.linalg.norm(traj[:, None, :2] - guide[None, :, :2], axis=2).min(axis=1)
    assert cross.max() < max_cross
    assert nearest * 0.01 / 40 > 0.02  # [m per step] along the arc


# -- collision ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MOBILE)
def test_collision_with_a_wall(name: str) -> None:
    wall = Box(center=(1.5, 0.0, 0.5), half_size=(0.1, 2.0, 0.5))
    checker = CollisionChecker(build_world(get_robot(name), Scene("wall", (wall,), (-5, 5, -5, 5))))
    assert checker.in_collision((1.5, 0.0, 0.0))
    assert checker.in_collision((1.5, 1.0, 1.0))
    assert checker.is_free((0.0, 0.0, 0.0))
    assert checker.is_free((-2.0, 3.0, 2.0))
    assert checker.free_mask([(0.0, 0.0, 0.0), (1.5, 0.0, 0.0)]).tolist() == [True, False]


@pytest.mark.parametrize("name", MOBILE)
def test_footprint_bounds_the_collision_geometry(name: str) -> None:
    """Thin walls just outside each side of the footprint are free, just inside they collide."""
    robot = get_robot(name)
    fp = robot.footprint
    assert fp is not None
    for axis, half in ((0, fp.length / 2), (1, fp.width / 2)):
        for side in (-1.0, 1.0):
            for offset, hit in ((0.003, False), (-0.01, True)):
                near = side * (half + offset + 0.005)
                if axis == 0:
                    box = Box((near, 0.0, 0.5), (0.005, 2.0, 0.5))
                else:
                    box = Box((0.0, near, 0.5), (2.0, 0.005, 0.5))
                world = build_world(robot, Scene("edge", (box,), (-5, 5, -5, 5)))
                assert CollisionChecker(world).in_collision((0.0, 0.0, 0.0)) is hit
