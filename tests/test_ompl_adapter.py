"""The OMPL adapter: statuses, path guarantees, spaces, seeding, regions, the MuJoCo checker.

Planning checkers are grids whose walls are inflated by ``MARGIN`` while results are checked
against the exact walls, so a path verified by OMPL at ``RESOLUTION`` cannot graze a true wall
between two of its checked states.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import PlanningError, UnknownNameError
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.world import build_world, scene_from_map
from sharp_mj.motion.ompl_adapter import (
    PLANNERS,
    PlanningSpace,
    PlanStatus,
    Validity,
    check_path,
    path_length,
    plan_path,
    restrict_to_regions,
    wrap_angle,
)
from sharp_mj.robots_xml import get_robot

pytestmark = pytest.mark.timeout(60)

CELL = 0.1  # [m]
MARGIN = 0.1  # [m] inflation of the planning checker's walls
RESOLUTION = 0.05  # [m] validity resolution of the planner
MAZE_WALLS = ((3.0, 3.4, 0.0, 7.0), (6.6, 7.0, 3.0, 10.0))  # (x0, x1, y0, y1) [m]
BOX_AROUND_GOAL = ((8.0, 10.0, 7.8, 8.0), (7.8, 8.0, 7.8, 10.0))  # walls off the corner (9, 9)
R2 = PlanningSpace.real_vector([0.0, 0.0], [10.0, 10.0])


class GridChecker:
    """A 10 x 10 m occupancy grid at 0.1 m; points outside the grid are invalid."""

    def __init__(self, walls: tuple[tuple[float, float, float, float], ...], margin: float) -> None:
        self.grid = np.zeros((100, 100), dtype=bool)  # [row = y, col = x]
        for x0, x1, y0, y1 in walls:
            c0, c1 = round((x0 - margin) / CELL), round((x1 + margin) / CELL)
            r0, r1 = round((y0 - margin) / CELL), round((y1 + margin) / CELL)
            self.grid[max(r0, 0) : r1, max(c0, 0) : c1] = True
        self.calls = 0

    def __call__(self, q: NDArray[np.float64]) -> bool:
        self.calls += 1
        col, row = math.floor(q[0] / CELL), math.floor(q[1] / CELL)
        return 0 <= row < 100 and 0 <= col < 100 and not self.grid[row, col]


def maze_plan(seed: int = 7) -> list[list[float]]:
    """The maze plan used by the determinism tests (also run in a subprocess)."""
    result = plan_path(
        R2, GridChecker(MAZE_WALLS, MARGIN), [1.0, 1.0], [9.0, 9.0], seed=seed,
        validity_resolution=RESOLUTION,
    )  # fmt: skip
    return result.path.tolist()


def segment_lengths(space: PlanningSpace, path: NDArray[np.float64]) -> list[float]:
    return [path_length(space, path[i : i + 2]) for i in range(len(path) - 1)]


# -- R^2 maze -------------------------------------------------------------------------------
def test_maze_is_solved_with_a_valid_path() -> None:
    exact = GridChecker(MAZE_WALLS, 0.0)
    result = plan_path(
        R2, GridChecker(MAZE_WALLS, MARGIN), [1.0, 1.0], [9.0, 9.0], seed=1,
        validity_resolution=RESOLUTION,
    )  # fmt: skip
    assert result.status is PlanStatus.EXACT and result.solved
    assert result.path.shape[1] == 2 and len(result.path) >= 3  # must go around two walls
    np.testing.assert_array_equal(result.path[0], [1.0, 1.0])
    np.testing.assert_array_equal(result.path[-1], [9.0, 9.0])
    assert all(exact(q) for q in result.path)
    assert check_path(R2, exact, result.path, resolution=0.01)
    assert result.path_length == pytest.approx(path_length(R2, result.path))
    assert result.path_length > math.dist((1, 1), (9, 9))
    assert not result.path.flags.writeable


def test_max_step_bounds_consecutive_points() -> None:
    exact = GridChecker(MAZE_WALLS, 0.0)
    result = plan_path(
        R2, GridChecker(MAZE_WALLS, MARGIN), [1.0, 1.0], [9.0, 9.0], seed=2, max_step=0.25,
        validity_resolution=RESOLUTION,
    )  # fmt: skip
    assert result.solved
    steps = np.linalg.norm(np.diff(result.path, axis=0), axis=1)
    assert steps.max() < 0.25
    assert len(result.path) > result.path_length / 0.25
    assert all(exact(q) for q in result.path)


def test_walled_off_goal_gives_no_solution_within_the_time_limit() -> None:
    walls = MAZE_WALLS + BOX_AROUND_GOAL
    start = time.perf_counter()
    result = plan_path(
        R2, GridChecker(walls, MARGIN), [1.0, 1.0], [9.0, 9.0], seed=3, time_limit_s=0.3,
        validity_resolution=RESOLUTION,
    )  # fmt: skip
    elapsed = time.perf_counter() - start
    assert result.status is PlanStatus.NO_SOLUTION and not result.solved
    assert result.path.shape == (0, 2) and result.path_length == 0.0
    assert 0.3 <= elapsed < 0.3 + 1.0  # the limit ends it (a loaded machine may add some)
    assert result.validity_checks > 1000


def test_a_check_budget_ends_an_unsolvable_query_the_same_way_under_any_load() -> None:
    walls = MAZE_WALLS + BOX_AROUND_GOAL
    budget = 3000

    def query(slow: bool) -> tuple[PlanStatus, int, int]:
        grid = GridChecker(walls, MARGIN)

        def valid(q: NDArray[np.float64]) -> bool:
            if slow:  # a loaded machine: every check takes longer
                time.sleep(1e-5)
            return grid(q)

        result = plan_path(
            R2, valid, [1.0, 1.0], [9.0, 9.0], seed=3, time_limit_s=30.0,
            validity_resolution=RESOLUTION, max_checks=budget,
        )  # fmt: skip
        return result.status, result.validity_checks, grid.calls

    fast, slow = query(slow=False), query(slow=True)
    assert fast == slow  # stopped by the budget, not by the time
    status, checks, _ = fast
    assert status is PlanStatus.NO_SOLUTION
    assert budget <= checks < budget + 200  # the iteration under way ends


def test_accept_approximate_returns_the_closest_path() -> None:
    walls = MAZE_WALLS + BOX_AROUND_GOAL
    result = plan_path(
        R2, GridChecker(walls, MARGIN), [1.0, 1.0], [9.0, 9.0], seed=3, time_limit_s=60.0,
        max_checks=15_000, accept_approximate=True, validity_resolution=RESOLUTION,
    )  # fmt: skip
    assert result.status is PlanStatus.APPROXIMATE and not result.solved
    np.testing.assert_array_equal(result.path[0], [1.0, 1.0])
    assert math.dist(result.path[-1], (9.0, 9.0)) < 2.5  # it got near the box


@pytest.mark.parametrize(
    ("start", "goal", "status"),
    [
        ((3.2, 1.0), (9.0, 9.0), PlanStatus.INVALID_START),  # inside a wall
        ((-0.5, 1.0), (9.0, 9.0), PlanStatus.INVALID_START),  # outside the bounds
        ((1.0, 1.0), (6.8, 5.0), PlanStatus.INVALID_GOAL),
        ((1.0, 1.0), (9.0, 10.5), PlanStatus.INVALID_GOAL),
    ],
)
def test_invalid_start_and_goal(
    start: tuple[float, float], goal: tuple[float, float], status: PlanStatus
) -> None:
    result = plan_path(R2, GridChecker(MAZE_WALLS, MARGIN), start, goal, seed=0)
    assert result.status is status and not result.solved
    assert result.path.shape == (0, 2)
    assert result.validity_checks <= 2


def test_validity_function_is_called_and_counted() -> None:
    checker = GridChecker(MAZE_WALLS, MARGIN)
    result = plan_path(R2, checker, [1.0, 1.0], [9.0, 9.0], seed=4, validity_resolution=0.05)
    assert result.solved
    assert checker.calls == result.validity_checks > 100


def test_check_path_tests_segments_not_only_vertices() -> None:
    exact = GridChecker(MAZE_WALLS, 0.0)
    across_wall = np.array([[2.0, 1.0], [8.0, 1.0]])
    assert exact(across_wall[0]) and exact(across_wall[1])
    assert not check_path(R2, exact, across_wall, resolution=0.05)
    assert check_path(R2, exact, [[1.0, 8.0], [5.0, 8.0], [5.0, 1.0]], resolution=0.05)
    assert not check_path(R2, exact, np.empty((0, 2)), resolution=0.05)
    assert path_length(R2, [[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]]) == pytest.approx(6.0)


@pytest.mark.parametrize("planner", sorted(PLANNERS))
def test_every_registered_planner_solves_an_easy_problem(planner: str) -> None:
    """A check budget, not a time limit, ends each search (a time limit makes the outcome
    depend on the machine's speed and load: FMT* at 0.2 s failed on a loaded 2-core machine)."""
    walls = ((4.0, 6.0, 0.0, 7.0),)
    result = plan_path(
        R2, GridChecker(walls, MARGIN), [1.0, 1.0], [9.0, 1.0], seed=5, planner=planner,
        time_limit_s=60.0, max_checks=40_000, validity_resolution=RESOLUTION,
    )  # fmt: skip
    assert result.solved, result
    assert result.validity_checks < 2 * 40_000  # the budget ended the anytime planners
    assert check_path(R2, GridChecker(walls, 0.0), result.path, resolution=0.01)


# -- SE(2) family and R^8 ---------------------------------------------------------------------
SE2_WALLS = ((4.0, 6.0, 0.0, 6.0),)


@pytest.mark.parametrize(
    "space",
    [
        PlanningSpace.se2(0.0, 10.0, 0.0, 10.0),
        PlanningSpace.reeds_shepp(0.0, 10.0, 0.0, 10.0, turning_radius=1.0),
        PlanningSpace.dubins(0.0, 10.0, 0.0, 10.0, turning_radius=1.0),
    ],
    ids=lambda s: s.kind,
)
def test_se2_family_solves_and_wraps_yaw(space: PlanningSpace) -> None:
    start, goal = (1.5, 1.5, 1.5 * math.pi), (8.5, 1.5, -2.5 * math.pi)  # yaws outside [-pi, pi)
    result = plan_path(
        space, GridChecker(SE2_WALLS, MARGIN), start, goal, seed=6, max_step=0.2,
        validity_resolution=0.02,
    )  # fmt: skip
    assert result.solved
    assert result.path.shape[1] == 3
    np.testing.assert_allclose(result.path[0], [1.5, 1.5, -0.5 * math.pi], atol=1e-12)
    np.testing.assert_allclose(result.path[-1], [8.5, 1.5, -0.5 * math.pi], atol=1e-12)
    assert np.all(result.path[:, 2] >= -math.pi) and np.all(result.path[:, 2] < math.pi)
    assert max(segment_lengths(space, result.path)) < 0.2
    assert check_path(space, GridChecker(SE2_WALLS, 0.0), result.path, resolution=0.01)
    assert result.path[:, 1].max() > 6.0  # it went over the wall


def test_wrap_angle_range() -> None:
    angles = np.array([-3 * math.pi, -math.pi, 0.0, math.pi, 2.5 * math.pi, -1e-17])
    wrapped = wrap_angle(angles)
    assert np.all(wrapped >= -math.pi) and np.all(wrapped < math.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)


def test_eight_dimensional_space_solves() -> None:
    space = PlanningSpace.real_vector(np.full(8, -math.pi), np.full(8, math.pi))

    def outside_ball(q: NDArray[np.float64]) -> bool:
        return float(np.linalg.norm(q)) > 2.0

    start, goal = np.full(8, -1.0), np.full(8, 1.0)  # the straight line passes the ball's centre
    result = plan_path(space, outside_ball, start, goal, seed=8, validity_resolution=0.05)
    assert result.solved and result.path.shape[1] == 8
    np.testing.assert_array_equal(result.path[[0, -1]], [start, goal])
    assert check_path(
        space, lambda q: float(np.linalg.norm(q)) > 1.95, result.path, resolution=0.02
    )


# -- seeding, names, errors -------------------------------------------------------------------
def test_same_seed_gives_the_same_path_and_other_seeds_differ() -> None:
    first, second = maze_plan(seed=7), maze_plan(seed=7)
    assert first == second
    assert maze_plan(seed=8) != first


def test_same_seed_gives_the_same_path_in_another_process() -> None:
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); "
        "from test_ompl_adapter import maze_plan; print(json.dumps(maze_plan(seed=7)))"
    )
    tests_dir = str(Path(__file__).parent)
    out = subprocess.run(
        [sys.executable, "-c", code, tests_dir], capture_output=True, text=True, timeout=50,
        check=True,
    )  # fmt: skip
    assert json.loads(out.stdout.strip().splitlines()[-1]) == maze_plan(seed=7)
    assert "leaked" not in out.stderr  # no OMPL object outlives a call


def test_unknown_planner_lists_the_choices() -> None:
    with pytest.raises(UnknownNameError) as info:
        plan_path(R2, lambda q: True, [1.0, 1.0], [2.0, 2.0], seed=0, planner="rrt_sharp")
    message = str(info.value)
    assert "rrt_sharp" in message and all(name in message for name in PLANNERS)
    assert "sorrt_star" not in PLANNERS and "aorrtc" not in PLANNERS


def test_status_has_no_truth_value() -> None:
    with pytest.raises(TypeError, match="truth value"):
        bool(PlanStatus.APPROXIMATE)


@pytest.mark.parametrize(
    "kwargs",
    [{"start": [1.0, 1.0, 0.0]}, {"goal": [np.nan, 1.0]}, {"time_limit_s": 0.0}, {"seed": -1},
     {"max_step": -0.1}, {"validity_resolution": 0.0}, {"goal_tolerance": math.inf},
     {"max_checks": 0}, {"max_checks": 2.5}, {"max_checks": True}],
)  # fmt: skip
def test_bad_arguments_raise_planning_error(kwargs: dict[str, object]) -> None:
    args: dict[str, object] = {"start": [1.0, 1.0], "goal": [2.0, 2.0], "seed": 0, **kwargs}
    with pytest.raises(PlanningError):
        plan_path(R2, lambda q: True, **args)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "make",
    [lambda: PlanningSpace.real_vector([0.0, 1.0], [1.0, 1.0]),
     lambda: PlanningSpace.real_vector([0.0], [1.0, 2.0]),
     lambda: PlanningSpace("reeds_shepp", (0.0, 0.0), (1.0, 1.0)),
     lambda: PlanningSpace.reeds_shepp(0.0, 1.0, 0.0, 1.0, turning_radius=0.0),
     lambda: PlanningSpace("se2", (0.0, 0.0), (1.0, 1.0), 1.0)],
)  # fmt: skip
def test_bad_spaces_raise_planning_error(make: object) -> None:
    with pytest.raises(PlanningError):
        make()  # type: ignore[operator]


def test_unknown_space_kind_lists_the_choices() -> None:
    with pytest.raises(UnknownNameError, match="reeds_shepp"):
        PlanningSpace("holonomic", (0.0,), (1.0,))  # type: ignore[arg-type]


def test_exception_in_validity_function_stops_planning_and_is_raised() -> None:
    def broken(q: NDArray[np.float64]) -> bool:
        if 3.0 < q[0] < 4.0:  # neither start nor goal, but every path crosses it
            raise KeyError("broken checker")
        return True

    start = time.perf_counter()
    with pytest.raises(KeyError, match="broken checker"):
        plan_path(R2, broken, [1.0, 1.0], [9.0, 1.0], seed=0, time_limit_s=5.0)
    with pytest.raises(KeyError, match="broken checker"):
        plan_path(R2, broken, [1.0, 1.0], [9.0, 1.0], seed=0, time_limit_s=5.0, planner="prm")
    assert time.perf_counter() - start < 2.0


# -- regions and the MuJoCo checker -----------------------------------------------------------
def test_region_constraint_keeps_the_path_inside_the_regions() -> None:
    def region(x0: float, x1: float, y0: float, y1: float, shrink: float) -> Validity:
        def inside(q: NDArray[np.float64]) -> bool:
            return x0 + shrink <= q[0] <= x1 - shrink and y0 + shrink <= q[1] <= y1 - shrink

        return inside

    def free(q: NDArray[np.float64]) -> bool:
        return True

    a, b = (0.0, 2.0, 0.0, 10.0), (0.0, 10.0, 8.0, 10.0)  # an inverted L: up, then right
    planning = restrict_to_regions(free, region(*a, 0.1), region(*b, 0.1))
    exact = restrict_to_regions(free, region(*a, 0.0), region(*b, 0.0))
    result = plan_path(R2, planning, [1.0, 1.0], [9.0, 9.0], seed=9, validity_resolution=0.05)
    assert result.solved
    assert all(exact(q) for q in result.path)
    assert check_path(R2, exact, result.path, resolution=0.01)
    assert not check_path(R2, exact, [[1.0, 1.0], [9.0, 9.0]], resolution=0.01)
    with pytest.raises(PlanningError):
        restrict_to_regions(free)


def small_two_room_map() -> OccupancyMap:
    """6 x 4 m at 0.1 m: a wall at x in [2.9, 3.1) with a 0.8 m door at y in [1.6, 2.4)."""
    grid = np.zeros((40, 60), dtype=bool)
    grid[:, 29:31] = True
    grid[16:24, 29:31] = False
    return OccupancyMap(grid, 0.1, (0.0, 0.0), "small_two_room")


def test_mujoco_collision_checker_plans_through_the_door() -> None:
    world = build_world(get_robot("point"), scene_from_map(small_two_room_map()))
    planning, exact = CollisionChecker(world, margin=0.05), CollisionChecker(world)
    space = PlanningSpace.real_vector([0.0, 0.0], [6.0, 4.0])
    start, goal = [1.0, 0.6], [5.0, 0.6]
    assert not exact.is_free([3.0, 0.6]) and exact.is_free([3.0, 2.0])
    result = plan_path(space, planning.is_free, start, goal, seed=10, validity_resolution=0.02)
    assert result.solved
    assert result.validity_checks == planning.checks
    np.testing.assert_array_equal(result.path[[0, -1]], [start, goal])
    assert check_path(space, exact.is_free, result.path, resolution=0.01)
    assert not check_path(space, exact.is_free, [start, goal], resolution=0.01)


def _resident_mib() -> float:
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="needs Linux /proc")
def test_repeated_planning_does_not_leak_ompl_states() -> None:
    space = PlanningSpace.se2(0.0, 10.0, 0.0, 10.0)
    checker = GridChecker(SE2_WALLS, MARGIN)

    def run(n: int) -> None:
        for i in range(n):
            result = plan_path(
                space, checker, [1.0, 1.0, 0.0], [9.0, 1.0, 0.0], seed=i, max_step=0.05
            )
            check_path(space, checker, result.path, resolution=0.05)

    run(20)  # warm up caches and allocator pools
    before = _resident_mib()
    run(150)  # about 600 states each; 120 bytes a leaked state would add about 10 MiB
    assert _resident_mib() - before < 3.0
