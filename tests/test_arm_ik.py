"""Inverse kinematics of the Fetch arm (mink + daqp), checked for collisions."""

from __future__ import annotations

import pickle

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import IKError, ModelError, SharpError
from sharp_mj.core.world import Scene, World, build_world
from sharp_mj.environments import scenes
from sharp_mj.motion.arm_ik import (
    ORIENTATION_TOLERANCE,
    POSITION_TOLERANCE,
    ArmIK,
    IKSolution,
    inverse_kinematics,
    rotation_angle,
)
from sharp_mj.robots_xml import get_robot
from sharp_mj.robots_xml.fetch import NOMINAL_Q, Fetch, FetchBinding

EMPTY = Scene("empty", (), scenes.BOUNDS, enclose=False)
ALL_TASKS = [(name, i) for name in scenes.scene_names() for i in range(len(scenes.TASKS[name]))]
FAR = (3.0, 0.0, 1.0)  # [m], about 1.85 m beyond the arm's reach
INSIDE_CABINET_BACK = (0.965, 0.0, 0.93)  # [m], in the middle of M1's 3 cm back board
# A known configuration (M1 "shelf_0_left", rounded) whose end-effector pose is a target.
KNOWN_Q = (0.221, 0.858, 0.295, -0.626, 1.344, 0.927, -1.134, 0.437)


@pytest.fixture(scope="module")
def robot() -> Fetch:
    return Fetch()


@pytest.fixture(scope="module")
def empty_world(robot: Fetch) -> World:
    return build_world(robot, EMPTY)


@pytest.fixture(scope="module")
def worlds(robot: Fetch) -> dict[str, World]:
    return {name: build_world(robot, scenes.scene(name)) for name in scenes.scene_names()}


@pytest.fixture(scope="module")
def empty_ik(empty_world: World) -> ArmIK:
    return ArmIK(empty_world)


@pytest.fixture(scope="module")
def scene_iks(worlds: dict[str, World]) -> dict[str, ArmIK]:
    return {name: ArmIK(world) for name, world in worlds.items()}


def _bind(world: World) -> FetchBinding:
    binding = world.robot.bind(world.model)
    assert isinstance(binding, FetchBinding)
    return binding


def _pose(world: World, q: object) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Forward kinematics in a private MjData: ``ee`` position and rotation at ``q``."""
    binding = _bind(world)
    data = mujoco.MjData(world.model)
    binding.set_configuration(data, q)
    mujoco.mj_kinematics(world.model, data)
    return binding.end_effector_position(data), binding.end_effector_rotation(data)


def _check_solution(
    solution: IKSolution, world: World, target: object, *, tol: float = POSITION_TOLERANCE
) -> None:
    robot = world.robot
    assert solution.q.shape == (robot.dim,)
    assert not solution.q.flags.writeable
    assert np.all(solution.q >= robot.lower) and np.all(solution.q <= robot.upper)
    assert CollisionChecker(world).is_free(solution.q)
    reached = _bind(world).end_effector_at(solution.q)
    error = float(np.linalg.norm(reached - np.asarray(target)))
    assert error <= tol
    assert error == pytest.approx(solution.position_error, abs=1e-9)
    assert solution.attempts >= 1 and solution.iterations >= 0


# -- layout ----------------------------------------------------------------------------------------
def test_model_layout_is_the_arm_dofs(empty_world: World, worlds: dict[str, World]) -> None:
    for world in (empty_world, *worlds.values()):
        assert (world.model.nq, world.model.nv) == (8, 8)
        names = [world.model.joint(i).name for i in range(world.model.njnt)]
        assert tuple(names) == world.robot.dof_names


# -- reachable targets -----------------------------------------------------------------------------
def test_reaches_random_reachable_positions(empty_world: World, empty_ik: ArmIK) -> None:
    robot = empty_world.robot
    checker = CollisionChecker(empty_world)
    binding = _bind(empty_world)
    rng = np.random.default_rng(0)
    targets: list[NDArray[np.float64]] = []
    while len(targets) < 8:
        q = rng.uniform(robot.lower, robot.upper)
        if checker.is_free(q):
            targets.append(binding.end_effector_at(q))
    for target in targets:
        solution = empty_ik.solve(target)
        _check_solution(solution, empty_world, target)
        assert solution.orientation_error is None


@pytest.mark.parametrize(("name", "index"), ALL_TASKS)
def test_reaches_task_goals_in_their_scenes(
    name: str, index: int, worlds: dict[str, World], scene_iks: dict[str, ArmIK]
) -> None:
    goal = scenes.TASKS[name][index].goal_ee
    solution = scene_iks[name].solve(goal)
    _check_solution(solution, worlds[name], goal)


def test_meets_an_orientation_target(empty_world: World, empty_ik: ArmIK) -> None:
    position, rotation = _pose(empty_world, KNOWN_Q)
    solution = empty_ik.solve(position, rotation)
    _check_solution(solution, empty_world, position)
    assert solution.orientation_error is not None
    assert solution.orientation_error <= ORIENTATION_TOLERANCE
    _, reached = _pose(empty_world, solution.q)
    assert rotation_angle(rotation, reached) == pytest.approx(solution.orientation_error, abs=1e-9)
    # Position-only from the same start ignores the orientation: a different gripper attitude.
    loose = empty_ik.solve(position)
    _, free_rotation = _pose(empty_world, loose.q)
    assert rotation_angle(rotation, free_rotation) > ORIENTATION_TOLERANCE


def test_tighter_tolerance_is_met(empty_world: World, empty_ik: ArmIK) -> None:
    target = _bind(empty_world).end_effector_at(KNOWN_Q)
    solution = empty_ik.solve(target, position_tolerance=1e-4)
    _check_solution(solution, empty_world, target, tol=1e-4)


def test_margin_keeps_clearance(worlds: dict[str, World]) -> None:
    world = worlds["m2"]
    goal = scenes.TASKS["m2"][0].goal_ee
    solution = ArmIK(world, margin=0.02).solve(goal)
    assert CollisionChecker(world, margin=0.02).is_free(solution.q)
    _check_solution(solution, world, goal)


def test_module_function(worlds: dict[str, World]) -> None:
    goal = scenes.TASKS["m1"][0].goal_ee
    solution = inverse_kinematics(worlds["m1"], goal)
    _check_solution(solution, worlds["m1"], goal)


# -- batches ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("warm_start", [True, False])
def test_solve_many_reaches_every_goal(
    warm_start: bool, worlds: dict[str, World], scene_iks: dict[str, ArmIK]
) -> None:
    goals = [t.goal_ee for t in scenes.TASKS["m1"]]
    solutions = scene_iks["m1"].solve_many(goals, warm_start=warm_start)
    assert len(solutions) == len(goals)
    for solution, goal in zip(solutions, goals, strict=True):
        _check_solution(solution, worlds["m1"], goal)


def test_solve_many_marks_unreachable_targets(empty_world: World, empty_ik: ArmIK) -> None:
    near = _bind(empty_world).end_effector_at(KNOWN_Q)
    results = empty_ik.solve_many([near, FAR, near], strict=False, max_attempts=3)
    assert results[1] is None
    for result in (results[0], results[2]):
        assert result is not None
        _check_solution(result, empty_world, near)
    with pytest.raises(IKError) as info:
        empty_ik.solve_many([near, FAR], max_attempts=3)
    assert any("target 1 of 2" in note for note in info.value.__notes__)


def test_solve_many_with_rotations(empty_world: World, empty_ik: ArmIK) -> None:
    position, rotation = _pose(empty_world, KNOWN_Q)
    first, second = empty_ik.solve_many([position, position], [rotation, None])
    assert first.orientation_error is not None
    assert first.orientation_error <= ORIENTATION_TOLERANCE
    assert second.orientation_error is None


# -- failures --------------------------------------------------------------------------------------
def test_unreachable_target_raises_with_residual(empty_ik: ArmIK) -> None:
    with pytest.raises(IKError) as info:
        empty_ik.solve(FAR)
    error = info.value
    assert isinstance(error, SharpError)
    assert error.target == FAR
    assert 1.5 < error.residual < 3.0  # [m]; the target is about 1.85 m beyond the reach
    assert f"{error.residual * 1e3:.1f} mm" in str(error)
    assert "(3.000, 0.000, 1.000) m" in str(error)
    assert error.attempts == 20 and error.iterations > 0
    assert error.in_collision is False and "collision-free" in str(error)


def test_target_inside_an_obstacle_fails_cleanly(scene_iks: dict[str, ArmIK]) -> None:
    with pytest.raises(IKError) as info:
        scene_iks["m1"].solve(INSIDE_CABINET_BACK, max_attempts=5)
    error = info.value
    assert error.in_collision is True
    assert "in collision" in str(error)
    assert np.isfinite(error.residual)
    assert f"{error.residual * 1e3:.1f} mm" in str(error)
    assert error.attempts == 5


def test_error_survives_pickling(empty_ik: ArmIK) -> None:
    with pytest.raises(IKError) as info:
        empty_ik.solve(FAR, max_attempts=1)
    copy = pickle.loads(pickle.dumps(info.value))
    assert str(copy) == str(info.value)
    assert copy.residual == info.value.residual and copy.target == FAR


# -- determinism -----------------------------------------------------------------------------------
# From NOMINAL_Q, M1's "shelf_0_right" goal usually needs random restarts: the first solutions
# found put the forearm through the shelf's side board or the divider.
RESTART_GOAL = scenes.TASKS["m1"][3].goal_ee


def test_same_seed_same_solution(worlds: dict[str, World], scene_iks: dict[str, ArmIK]) -> None:
    first = scene_iks["m1"].solve(RESTART_GOAL, rng=0)
    assert first.attempts > 2  # random restarts were used
    again = scene_iks["m1"].solve(RESTART_GOAL, rng=0)
    fresh = ArmIK(worlds["m1"]).solve(RESTART_GOAL, rng=np.random.default_rng(0))
    for other in (again, fresh):
        np.testing.assert_array_equal(first.q, other.q)
        assert (first.attempts, first.iterations) == (other.attempts, other.iterations)
    goals = [t.goal_ee for t in scenes.TASKS["m2"]]
    batch = scene_iks["m2"].solve_many(goals, rng=3)
    batch_again = scene_iks["m2"].solve_many(goals, rng=3)
    for a, b in zip(batch, batch_again, strict=True):
        np.testing.assert_array_equal(a.q, b.q)


def test_seed_drives_the_restarts(worlds: dict[str, World], scene_iks: dict[str, ArmIK]) -> None:
    solutions = [scene_iks["m1"].solve(RESTART_GOAL, rng=seed) for seed in range(4)]
    for solution in solutions:
        _check_solution(solution, worlds["m1"], RESTART_GOAL)
    assert not all(np.array_equal(solutions[0].q, s.q) for s in solutions[1:])


# -- bad input -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "target",
    [(0.5, 0.0), (0.5, 0.0, 1.0, 0.0), [[0.5, 0.0, 1.0]], (np.nan, 0.0, 1.0), (0.5, np.inf, 1.0)],
)
def test_bad_target_position(empty_ik: ArmIK, target: object) -> None:
    with pytest.raises(ValueError, match="target position"):
        empty_ik.solve(target)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "rotation",
    [np.eye(2), np.full((3, 3), np.nan), 2 * np.eye(3), np.diag([1.0, 1.0, -1.0])],
)
def test_bad_target_rotation(empty_ik: ArmIK, rotation: NDArray[np.float64]) -> None:
    with pytest.raises(ValueError, match="rotation"):
        empty_ik.solve((0.6, 0.0, 1.0), rotation)


def test_bad_options_and_initial(empty_ik: ArmIK, robot: Fetch) -> None:
    target = (0.6, 0.0, 1.0)
    with pytest.raises(ValueError, match="max_attempts"):
        empty_ik.solve(target, max_attempts=0)
    with pytest.raises(ValueError, match="max_iterations"):
        empty_ik.solve(target, max_iterations=-1)
    with pytest.raises(ValueError, match="position_tolerance"):
        empty_ik.solve(target, position_tolerance=0.0)
    with pytest.raises(ValueError, match="orientation_tolerance"):
        empty_ik.solve(target, orientation_tolerance=float("nan"))
    with pytest.raises(ValueError, match="shape"):
        empty_ik.solve(target, initial=NOMINAL_Q[:7])
    outside = np.array(NOMINAL_Q)
    outside[0] = robot.upper[0] + 0.1
    with pytest.raises(ValueError, match="torso_lift"):
        empty_ik.solve(target, initial=outside)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        empty_ik.solve_many([0.6, 0.0, 1.0])
    with pytest.raises(ValueError, match="rows \\[1\\]"):
        empty_ik.solve_many([target, (0.6, np.nan, 1.0)])
    with pytest.raises(ValueError, match="2 positions"):
        empty_ik.solve_many([target, target], [None])


def test_bad_construction(empty_world: World) -> None:
    with pytest.raises(ValueError, match="margin"):
        ArmIK(empty_world, margin=-0.01)
    with pytest.raises(ValueError, match="posture_cost"):
        ArmIK(empty_world, posture_cost=0.0)
    with pytest.raises(ValueError, match="nominal"):
        ArmIK(empty_world, nominal=(0.0,) * 3)
    with pytest.raises(ModelError, match="no site 'tool'"):
        ArmIK(empty_world, site="tool")


def test_non_arm_world_is_rejected() -> None:
    world = build_world(get_robot("husky"), EMPTY)
    with pytest.raises(ModelError, match="arm robot"):
        ArmIK(world)
    with pytest.raises(ModelError, match="arm robot"):
        inverse_kinematics(world, (0.5, 0.0, 0.5))
