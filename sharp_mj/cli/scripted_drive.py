"""A scripted drive: follow a grid route through free space with the default controller.

The route is a shortest path on the occupancy grid (scikit-image's minimum-cost path), with a
cost that grows near obstacles so it keeps clear of walls; the robot follows it with a look-ahead
point, one bounded action per control step, under the task's control noise. It exercises the whole
foundation (maps, world, robot, controller, noise, task) before any planner exists.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from skimage.graph import route_through_array

from sharp_mj.core.exceptions import PlanningError
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.reach import Status

ROTATE_FIRST = 0.35  # [rad] heading error above which the base turns in place before driving


@dataclass(frozen=True)
class DriveResult:
    """Outcome of one scripted drive."""

    status: Status
    steps: int
    path: NDArray[np.float64]  # (n, dim) configurations visited
    route: NDArray[np.float64]  # (m, 2) the grid route followed


def grid_route(
    occ: OccupancyMap,
    start_xy: NDArray[np.float64],
    goal_xy: NDArray[np.float64],
    *,
    clearance: float,
) -> NDArray[np.float64]:
    """Minimum-cost route between two points over cells with at least ``clearance`` [m] to walls."""
    distance = ndimage.distance_transform_edt(occ.free) * occ.resolution
    cost = np.where(distance >= clearance, 1.0 + 2.0 / np.maximum(distance, 1e-3), np.inf)
    cost[~np.isfinite(cost)] = 1e6
    (r0, c0), (r1, c1) = occ.cell_of(start_xy), occ.cell_of(goal_xy)
    cells, total = route_through_array(cost, (int(r0), int(c0)), (int(r1), int(c1)), geometric=True)
    if total >= 1e6:
        raise PlanningError(f"no grid route with {clearance:.2f} m clearance on map {occ.name!r}")
    return occ.center_of(np.asarray(cells))


def drive(
    env: SharpEnvironment, *, lookahead: float = 0.3, max_steps: int | None = None
) -> DriveResult:
    """Reset ``env`` and follow a grid route from the start to the goal until the episode ends."""
    occ = env.physics.world.scene.occupancy
    if occ is None:
        raise PlanningError("a scripted drive needs a map-based (navigation) environment")
    robot = env.physics.robot
    time_step = env.reset()
    q = time_step.observation["configuration"]
    goal = np.asarray(env.task.goal.configuration)
    footprint = robot.footprint
    clearance = footprint.inscribed_radius + 0.1 if footprint else 0.3
    route = grid_route(occ, q[:2], goal[:2], clearance=clearance)
    path = [q.copy()]
    index = 0
    limit = max_steps if max_steps is not None else int(env.step_limit)
    while not time_step.last() and len(path) <= limit:
        q = time_step.observation["configuration"]
        ahead = np.linalg.norm(route[index:] - q[:2], axis=1)
        index += int(np.argmax(ahead > lookahead)) if (ahead > lookahead).any() else len(ahead) - 1
        aim = route[min(index, len(route) - 1)]
        target = q.copy()
        target[:2] = aim
        if "yaw" in robot.dof_names:
            # Pure pursuit with rotate-to-heading: turn in place until facing the look-ahead
            # point, then drive toward it.
            delta = aim - q[:2]
            heading = np.arctan2(delta[1], delta[0]) if np.linalg.norm(delta) > 1e-6 else q[2]
            target[2] = heading
            if abs(robot.difference(target, q)[2]) > ROTATE_FIRST:
                target[:2] = q[:2]
        time_step = env.step(robot.clip_action(robot.difference(target, q)))
        path.append(time_step.observation["configuration"].copy())
    return DriveResult(env.status, env.steps, np.asarray(path), route)
