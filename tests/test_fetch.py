"""The Fetch-like arm (MJCF, binding, default controller) and the M1/M2 manipulation scenes."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ModelError, TaskError, UnknownNameError
from sharp_mj.core.world import Scene, World, build_world
from sharp_mj.environments import scenes
from sharp_mj.robots_xml import get_robot
from sharp_mj.robots_xml.fetch import JOINTS, NOMINAL_Q, VELOCITY_LIMITS, Fetch, FetchBinding

EMPTY = Scene("empty", (), scenes.BOUNDS, enclose=False)
# Upper arm pointing down along the torso, forearm folded back into it.
FOLDED_Q = (0.2, 0.0, 1.4, 0.0, 2.0, 0.0, 0.0, 0.0)
ALL_TASKS = [(name, i) for name in scenes.scene_names() for i in range(len(scenes.TASKS[name]))]


@pytest.fixture(scope="module")
def robot() -> Fetch:
    return Fetch()


@pytest.fixture(scope="module")
def empty_world(robot: Fetch) -> World:
    return build_world(robot, EMPTY)


@pytest.fixture(scope="module")
def worlds(robot: Fetch) -> dict[str, World]:
    return {name: build_world(robot, scenes.scene(name)) for name in scenes.scene_names()}


def _bind(world: World) -> FetchBinding:
    binding = world.robot.bind(world.model)
    assert isinstance(binding, FetchBinding)
    return binding


# -- model -----------------------------------------------------------------------------------------
def test_registry_gives_fetch() -> None:
    robot = get_robot("fetch")
    assert isinstance(robot, Fetch)
    assert robot.kind == "arm" and robot.footprint is None
    assert robot.dof_names == JOINTS


def test_loads_alone(robot: Fetch) -> None:
    model = mujoco.MjModel.from_xml_path(str(robot.xml_path()))
    assert (model.nq, model.nv, model.nu) == (8, 8, 8)
    assert math.isclose(model.opt.timestep, robot.timestep)
    assert isinstance(robot.bind(model), FetchBinding)


def test_every_element_named_and_no_meshes(robot: Fetch) -> None:
    model = mujoco.MjModel.from_xml_path(str(robot.xml_path()))
    kinds = {
        "body": (model.nbody, model.body, 1),  # body 0 is the world
        "joint": (model.njnt, model.joint, 0),
        "geom": (model.ngeom, model.geom, 0),
        "site": (model.nsite, model.site, 0),
        "actuator": (model.nu, model.actuator, 0),
        "exclude": (model.nexclude, model.exclude, 0),
    }
    unnamed = [
        f"{k} {i}"
        for k, (n, get, first) in kinds.items()
        for i in range(first, n)
        if not get(i).name
    ]
    assert unnamed == []
    assert model.nmesh == 0
    assert not np.any(model.geom_type == mujoco.mjtGeom.mjGEOM_MESH)


def test_joint_ranges_in_radians_equal_dof_limits(robot: Fetch) -> None:
    model = mujoco.MjModel.from_xml_path(str(robot.xml_path()))
    ranges = np.array([model.joint(j).range for j in JOINTS])
    np.testing.assert_allclose(ranges[:, 0], robot.lower, atol=1e-9)
    np.testing.assert_allclose(ranges[:, 1], robot.upper, atol=1e-9)
    assert ranges[7, 1] > 3.1  # wrist_roll +-pi: radians, not degrees
    ctrl = np.array([model.actuator(f"{j}_servo").ctrlrange for j in JOINTS])
    np.testing.assert_allclose(ctrl, ranges, atol=1e-9)


def test_step_bounds_are_velocity_limits_times_period(robot: Fetch) -> None:
    np.testing.assert_allclose(robot.step_bound, np.array(VELOCITY_LIMITS) * 0.1)
    assert robot.n_sub_steps == 20


def test_builds_into_a_world(worlds: dict[str, World]) -> None:
    for world in worlds.values():
        binding = world.robot.bind(world.model)
        assert len(binding.geom_ids) == 17
        assert world.model.nu == 8


def test_missing_site_is_reported(robot: Fetch) -> None:
    spec = robot.spec()
    spec.delete(spec.site("ee"))
    with pytest.raises(ModelError, match="site 'ee'"):
        robot.bind(spec.compile())


def test_straight_arm_forward_kinematics_matches_urdf_offsets(empty_world: World) -> None:
    binding = _bind(empty_world)
    x = -0.086875 + 0.119525 + 0.117 + 0.219 + 0.133 + 0.197 + 0.1245 + 0.1385 + 0.16645 + 0.03
    z = 0.37743 + 0.34858 + 0.06
    np.testing.assert_allclose(binding.end_effector_at(np.zeros(8)), [x, 0.0, z], atol=1e-9)
    lifted = binding.end_effector_at([0.3, 0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(lifted, [x, 0.0, z + 0.3], atol=1e-9)


# -- collisions ------------------------------------------------------------------------------------
def test_random_configurations_mostly_free(empty_world: World) -> None:
    robot = empty_world.robot
    qs = np.random.default_rng(0).uniform(robot.lower, robot.upper, size=(500, robot.dim))
    free = CollisionChecker(empty_world).free_mask(qs).mean()
    assert 0.7 < free < 0.98, free  # measured 0.87: self-collisions occur, nothing is stuck


def test_nominal_is_free_everywhere(empty_world: World, worlds: dict[str, World]) -> None:
    for world in (empty_world, *worlds.values()):
        assert CollisionChecker(world, margin=0.1).is_free(NOMINAL_Q), world.scene.name
    robot = empty_world.robot
    q = np.array(NOMINAL_Q)
    assert np.all(np.minimum(q - robot.lower, robot.upper - q) >= 0.18)


def test_folded_arm_hits_the_torso(empty_world: World) -> None:
    checker = CollisionChecker(empty_world)
    assert checker.in_collision(FOLDED_Q)
    model, data = checker.model, checker.data
    pairs = {
        frozenset((model.geom(c.geom1).name, model.geom(c.geom2).name))
        for c in data.contact[: data.ncon]
    }
    assert frozenset(("forearm_roll_geom", "torso")) in pairs


def test_arm_hits_obstacles(worlds: dict[str, World]) -> None:
    checker = CollisionChecker(worlds["m1"])
    straight = np.zeros(8)  # reaches 1.16 m forward at shoulder height: through the cabinet
    assert checker.in_collision(straight)


# -- controller ------------------------------------------------------------------------------------
def _run_period(world: World, binding: FetchBinding, data: mujoco.MjData, target: NDArray) -> None:
    robot = world.robot
    for _ in range(robot.n_sub_steps // robot.controller_substeps):
        data.ctrl[:] = binding.control(data, target)
        mujoco.mj_step(world.model, data, nstep=robot.controller_substeps)


def _at(world: World, q: tuple[float, ...]) -> tuple[FetchBinding, mujoco.MjData]:
    binding = _bind(world)
    data = mujoco.MjData(world.model)
    binding.set_configuration(data, q)
    mujoco.mj_forward(world.model, data)
    return binding, data


def test_set_configuration_places_the_arm_at_rest(empty_world: World) -> None:
    binding, data = _at(empty_world, NOMINAL_Q)
    data.qvel[:] = 1.0
    binding.set_configuration(data, NOMINAL_Q)
    np.testing.assert_array_equal(binding.configuration(data), NOMINAL_Q)
    np.testing.assert_array_equal(binding.velocity(data), np.zeros(8))
    mujoco.mj_kinematics(empty_world.model, data)
    np.testing.assert_allclose(
        binding.end_effector_position(data), binding.end_effector_at(NOMINAL_Q), atol=1e-12
    )


def test_controller_clips_to_joint_ranges(empty_world: World) -> None:
    binding, data = _at(empty_world, NOMINAL_Q)
    robot = empty_world.robot
    ctrl = binding.control(data, robot.upper + 1.0)
    np.testing.assert_allclose(ctrl, robot.upper)


def test_holds_a_configuration(empty_world: World) -> None:
    binding, data = _at(empty_world, NOMINAL_Q)
    for _ in range(20):
        _run_period(empty_world, binding, data, np.array(NOMINAL_Q))
    assert np.max(np.abs(binding.configuration(data) - NOMINAL_Q)) < 1e-4


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reaches_a_step_bound_target(empty_world: World, seed: int) -> None:
    """A target one step bound away on every DOF: within 25 % of the bound after one period,
    within 0.002 rad / 0.0002 m after three."""
    robot = empty_world.robot
    binding, data = _at(empty_world, NOMINAL_Q)
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=robot.dim)
    target = np.array(NOMINAL_Q) + signs * robot.step_bound
    _run_period(empty_world, binding, data, target)
    error = np.abs(binding.configuration(data) - target)
    assert np.all(error <= 0.25 * robot.step_bound), error / robot.step_bound
    for _ in range(2):
        _run_period(empty_world, binding, data, target)
    error = np.abs(binding.configuration(data) - target)
    assert error[0] < 2e-4 and np.all(error[1:] < 2e-3), error


def test_follows_step_bound_increments_with_bounded_lag(empty_world: World) -> None:
    """``x <- x + u`` with ``|u|`` at the step bound, out for 10 steps, back for 10, out for 10:
    the lag behind the target stays under 30 % of the step bound on every DOF."""
    robot = empty_world.robot
    binding, data = _at(empty_world, NOMINAL_Q)
    signs = np.random.default_rng(1).choice([-1.0, 1.0], size=robot.dim)
    targets = np.array(NOMINAL_Q) + np.outer(
        np.r_[np.arange(1, 11), np.arange(9, -1, -1), np.arange(1, 11)], signs * robot.step_bound
    )
    assert np.all((robot.lower < targets) & (targets < robot.upper))
    assert CollisionChecker(empty_world).free_mask(targets).all()  # a free-space motion
    worst = np.zeros(robot.dim)
    for target in targets:
        _run_period(empty_world, binding, data, target)
        worst = np.maximum(worst, np.abs(binding.configuration(data) - target))
    assert np.all(worst < 0.3 * robot.step_bound), worst / robot.step_bound


# -- scenes and tasks ------------------------------------------------------------------------------
def test_scene_names_and_unknown_scene() -> None:
    assert scenes.scene_names() == ("m1", "m2")
    assert scenes.scene("M1").name == "m1"
    with pytest.raises(UnknownNameError, match="'m1', 'm2'"):
        scenes.scene("m3")
    with pytest.raises(UnknownNameError):
        scenes.tasks("s1")


@pytest.mark.parametrize("name", ["m1", "m2"])
def test_scene_keeps_the_base_clear(name: str) -> None:
    scene = scenes.scene(name)
    assert not scene.enclose and len({b.name for b in scene.boxes}) == len(scene.boxes)
    for box in scene.boxes:
        (cx, cy, _), (hx, hy, _) = box.center, box.half_size
        gap = math.hypot(max(abs(cx) - hx, 0.0), max(abs(cy) - hy, 0.0))
        assert gap > 0.35, box.name  # base radius 0.285 m


def test_arm_task_validates_lengths() -> None:
    with pytest.raises(TaskError, match="8-DOF"):
        scenes.ArmTask(start=(0.0,) * 7, goal=(0.0,) * 8, goal_ee=(0.0, 0.0, 0.0))


@pytest.mark.parametrize(("name", "index"), ALL_TASKS)
def test_task_start_and_goal_are_free(worlds: dict[str, World], name: str, index: int) -> None:
    task = scenes.TASKS[name][index]
    world = worlds[name]
    robot = world.robot
    checker = CollisionChecker(world, margin=scenes.TASK_CLEARANCE)
    for q in (task.start, task.goal):
        assert np.all((robot.lower <= q) & (q <= robot.upper))
        assert checker.is_free(q)
    assert task.start_region != task.goal_region
    np.testing.assert_allclose(_bind(world).end_effector_at(task.goal), task.goal_ee, atol=1e-3)


def test_five_tasks_per_scene() -> None:
    assert {name: len(t) for name, t in scenes.TASKS.items()} == {"m1": 5, "m2": 5}


# -- solvability (OMPL RRT-Connect in the 8-D configuration space) -------------------------------
_OMPL_SEEDED = False


def _plan(world: World, start: tuple[float, ...], goal: tuple[float, ...]) -> NDArray | None:
    """An RRT-Connect path from ``start`` to ``goal`` as an ``(n, 8)`` array, or ``None``."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    global _OMPL_SEEDED
    ou.setLogLevel(ou.LOG_WARN)
    if not _OMPL_SEEDED:
        ou.RNG.setSeed(7)
        _OMPL_SEEDED = True
    robot = world.robot
    checker = CollisionChecker(world)
    space = ob.RealVectorStateSpace(robot.dim)
    bounds = ob.RealVectorBounds(robot.dim)
    for i, dof in enumerate(robot.dofs):
        bounds.setLow(i, dof.lower)
        bounds.setHigh(i, dof.upper)
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    dim = robot.dim
    setup.setStateValidityChecker(lambda s: checker.is_free([s[i] for i in range(dim)]))
    setup.getSpaceInformation().setStateValidityCheckingResolution(0.0005)  # ~7 mrad
    a, b = space.allocState(), space.allocState()
    for i in range(dim):
        a[i], b[i] = start[i], goal[i]
    setup.setStartAndGoalStates(a, b, 1e-6)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    if setup.solve(30.0) != ob.PlannerStatus.EXACT_SOLUTION:
        return None
    setup.simplifySolution(1.0)
    return np.array([[s[i] for i in range(dim)] for s in setup.getSolutionPath().getStates()])


def _densely_free(world: World, path: NDArray, step: float = 0.005) -> bool:
    """Every configuration along ``path`` at most ``step`` [rad] or [m] apart is free."""
    checker = CollisionChecker(world)
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = int(np.ceil(np.max(np.abs(b - a)) / step)) + 1
        if not checker.free_mask(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)).all():
            return False
    return True


def _check_path(world: World, task: scenes.ArmTask, path: NDArray | None) -> None:
    assert path is not None, "RRT-Connect found no path in 30 s"
    np.testing.assert_allclose(path[0], task.start)
    np.testing.assert_allclose(path[-1], task.goal)
    assert _densely_free(world, path)


def _execute(world: World, path: NDArray) -> tuple[float, float]:
    """Follow ``path`` through the default controller without noise, one step (at most the step
    bound, along the path) per control period toward waypoints half a step bound apart.

    Returns:
        The fraction of controller ticks with any contact, and the final configuration's largest
        deviation from the path's end in [rad] or [m].
    """
    robot = world.robot
    bound = robot.step_bound
    waypoints = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = int(np.ceil(np.max(np.abs(b - a) / (0.5 * bound))))
        waypoints += [a + (b - a) * k / n for k in range(1, n + 1)]
    binding, data = _at(world, tuple(path[0]))
    ticks = touching = 0
    for q in [*waypoints[1:], *[path[-1]] * 3]:
        x = binding.configuration(data)
        delta = q - x
        scale = min(1.0, float(np.min(bound / np.maximum(np.abs(delta), 1e-12))))
        target = x + scale * delta
        for _ in range(robot.n_sub_steps // robot.controller_substeps):
            data.ctrl[:] = binding.control(data, target)
            mujoco.mj_step(world.model, data, nstep=robot.controller_substeps)
            ticks += 1
            touching += data.ncon > 0
    return touching / ticks, float(np.max(np.abs(binding.configuration(data) - path[-1])))


def test_a_task_has_a_plan_the_controller_follows(worlds: dict[str, World]) -> None:
    """Measured: no contact along the executed path, final deviation 6e-8 rad."""
    world, task = worlds["m1"], scenes.TASKS["m1"][1]
    path = _plan(world, task.start, task.goal)
    assert path is not None
    _check_path(world, task, path)
    touching, deviation = _execute(world, path)
    assert touching <= 0.02 and deviation < 1e-3, (touching, deviation)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "index"), ALL_TASKS)
def test_every_task_has_a_plan(worlds: dict[str, World], name: str, index: int) -> None:
    task = scenes.TASKS[name][index]
    _check_path(worlds[name], task, _plan(worlds[name], task.start, task.goal))
