"""Throughput of the OMPL adapter: plans/s and validity checks/s, printed as a markdown table.

Two problems on one 15 x 15 m two-room map (a wall at x = 7.5 m with a 1.2 m door), each query
from a random free start in the west room to a random free goal in the east room:

* ``point / R^2``: the point robot (disc of radius 0.2 m) with the MuJoCo collision checker;
* ``rectangle / SE(2)``: a 0.9 x 0.6 m rectangle footprint checked against the occupancy grid.

Usage: ``python tools/bench_planning.py [--plans 20] [--planners rrt_connect rrt] [--seed 0]``
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import math
import statistics
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.world import build_world, scene_from_map
from sharp_mj.motion.ompl_adapter import PLANNERS, PlanningSpace, PlanResult, check_path, plan_path
from sharp_mj.robots_xml import get_robot

RESOLUTION = 0.05  # [m] validity resolution of the planner and of the final path check
MARGIN = 0.05  # [m] obstacle inflation while planning; paths are checked without it
FOOTPRINT = (0.9, 0.6)  # [m] length, width of the SE(2) rectangle


def two_room_map() -> OccupancyMap:
    """15 x 15 m at 0.1 m; wall cells x in [7.4, 7.6), door y in [6.9, 8.1)."""
    grid = np.zeros((150, 150), dtype=bool)
    grid[:, 74:76] = True
    grid[69:81, 74:76] = False
    return OccupancyMap(grid, 0.1, (0.0, 0.0), "bench_two_room")


def footprint_checker(
    occ_map: OccupancyMap, margin: float = 0.0
) -> Callable[[NDArray[np.float64]], bool]:
    """Validity of a rectangle footprint at ``(x, y, yaw)``: no sample point in an occupied cell.

    ``margin`` [m] grows the rectangle on every side.
    """
    length, width = FOOTPRINT[0] + 2 * margin, FOOTPRINT[1] + 2 * margin
    res = occ_map.resolution
    u = np.linspace(-length / 2, length / 2, math.ceil(2 * length / res) + 1)
    v = np.linspace(-width / 2, width / 2, math.ceil(2 * width / res) + 1)
    body = np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 2) / res  # samples in [cells]
    pad = math.ceil(math.hypot(length, width) / res)  # outside the map counts as occupied
    grid = np.pad(occ_map.occupied, pad, constant_values=True)
    offset = np.array([pad - occ_map.origin[0] / res, pad - occ_map.origin[1] / res])

    def is_free(q: NDArray[np.float64]) -> bool:
        c, s = math.cos(q[2]), math.sin(q[2])
        cells = np.floor(body @ np.array([[c, s], [-s, c]]) + (q[:2] / res + offset)).astype(int)
        np.clip(cells, 0, np.array(grid.shape[::-1]) - 1, out=cells)
        return not bool(grid[cells[:, 1], cells[:, 0]].any())

    return is_free


@dataclass(frozen=True)
class Problem:
    name: str
    space: PlanningSpace
    is_free: Callable[[NDArray[np.float64]], bool]  # with MARGIN, for planning
    is_free_exact: Callable[[NDArray[np.float64]], bool]  # without, for the path check
    queries: list[tuple[NDArray[np.float64], NDArray[np.float64]]]


def sample_queries(
    space: PlanningSpace, is_free: Callable[[NDArray[np.float64]], bool], n: int, seed: int
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    rng = np.random.default_rng(seed)

    def sample(x0: float, x1: float) -> NDArray[np.float64]:
        while True:
            q = np.array([rng.uniform(x0, x1), rng.uniform(0.5, 14.5), rng.uniform(-np.pi, np.pi)])
            q = q[: space.dim]
            if is_free(q):
                return q

    return [(sample(0.5, 7.0), sample(8.0, 14.5)) for _ in range(n)]


def bench(problem: Problem, planner: str, time_limit_s: float, seed: int) -> str:
    results: list[PlanResult] = []
    for i, (start, goal) in enumerate(problem.queries):
        results.append(
            plan_path(
                problem.space,
                problem.is_free,
                start,
                goal,
                planner=planner,
                seed=seed + i,
                time_limit_s=time_limit_s,
                validity_resolution=RESOLUTION,
            )  # fmt: skip
        )
    solved = [r for r in results if r.solved]
    valid = sum(
        check_path(problem.space, problem.is_free_exact, r.path, resolution=RESOLUTION)
        for r in solved
    )
    total_s = sum(r.planning_time_s for r in results)
    checks = sum(r.validity_checks for r in results)
    times_ms = [1e3 * r.planning_time_s for r in results]
    return (
        f"| {problem.name} | {planner} | {len(solved)}/{len(results)} | {valid}/{len(solved)} "
        f"| {len(results) / total_s:.1f} | {statistics.mean(times_ms):.1f} "
        f"| {statistics.median(times_ms):.1f} | {checks / len(results):.0f} "
        f"| {checks / total_s / 1e3:.0f}k | {1e6 * total_s / checks:.1f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plans", type=int, default=20, help="queries per problem")
    parser.add_argument(
        "--planners", nargs="+", default=["rrt_connect", "rrt"], choices=sorted(PLANNERS)
    )
    parser.add_argument("--time-limit", type=float, default=2.0, help="per plan [s]")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    occ_map = two_room_map()
    world = build_world(get_robot("point"), scene_from_map(occ_map))
    point_space = PlanningSpace.real_vector([0.0, 0.0], [15.0, 15.0])
    point_free = CollisionChecker(world, margin=MARGIN).is_free
    se2_space = PlanningSpace.se2(0.0, 15.0, 0.0, 15.0)
    se2_free = footprint_checker(occ_map, MARGIN)
    problems = [
        Problem("point / R^2 / MuJoCo", point_space, point_free, CollisionChecker(world).is_free,
                sample_queries(point_space, point_free, args.plans, args.seed)),
        Problem("rectangle / SE(2) / grid", se2_space, se2_free, footprint_checker(occ_map),
                sample_queries(se2_space, se2_free, args.plans, args.seed)),
    ]  # fmt: skip
    print(
        "| problem | planner | solved | path checks | plans/s | mean [ms] | median [ms] "
        "| checks/plan | checks/s | µs/check |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for problem in problems:
        for planner in args.planners:
            print(bench(problem, planner, args.time_limit, args.seed), flush=True)


if __name__ == "__main__":
    main()
