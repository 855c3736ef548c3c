"""A car's manoeuvre that looks at the walls: which way to turn round when its aim is off its arcs.

A car's controller (the Limo's, :mod:`sharp_mj.robots_xml.limo`), handed a target inside its
tightest turning circle, backs away from it on opposite lock, choosing the direction by where the
target lies and not by what is behind or in front of the car; from a start beside a wall that
drives it into the wall. The other manoeuvre that turns the heading the same way is to drive
toward the target on full lock (what the controller itself does once it rolls that way). The
follower knows the map: when the controller's manoeuvre sweeps the footprint into an occupied
cell within :data:`SWEEP` and the other one does not, it hands the controller a target one step
along that other arc, just inside the reachable curvature, which the controller then drives as
asked. Every other step is left as it was.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Footprint, Robot
from sharp_mj.options.pursuit import arc_step

SWEEP = 0.3  # [m], how far along a manoeuvre's arc the footprint is checked
SWEEP_POSES = 6  # poses checked along it
MARGIN = 0.03  # [m], clearance added around the footprint
MIN_REACH = 0.05  # [m], below this distance the controller only closes in (no manoeuvre)
ARC_SHARE = 0.95  # [-], the commanded arc's curvature as a share of the reachable one


def footprint_outline(robot: Robot, *, margin: float = MARGIN) -> NDArray[np.float64]:
    """``(n, 2)`` points on the outline of the robot's footprint, grown by ``margin``, in its own
    frame (x ahead), spaced at most 0.05 m apart (computed once per footprint; read-only)."""
    if robot.footprint is None:
        raise ValueError(f"robot {robot.name!r} has no footprint")
    return _outline(robot.footprint, margin)


@functools.cache
def _outline(footprint: Footprint, margin: float) -> NDArray[np.float64]:
    half_l = footprint.length / 2 + margin
    half_w = footprint.width / 2 + margin
    nx = max(2, math.ceil(2 * half_l / 0.05) + 1)
    ny = max(2, math.ceil(2 * half_w / 0.05) + 1)
    xs = np.linspace(-half_l, half_l, nx)
    ys = np.linspace(-half_w, half_w, ny)
    outline = np.concatenate(
        [
            np.stack([xs, np.full(nx, -half_w)], axis=1),
            np.stack([xs, np.full(nx, half_w)], axis=1),
            np.stack([np.full(ny, -half_l), ys], axis=1),
            np.stack([np.full(ny, half_l), ys], axis=1),
        ]
    )
    outline.setflags(write=False)
    return outline


def first_contact(
    occupancy: OccupancyMap,
    outline: NDArray[np.float64],
    q: NDArray[np.float64],
    *,
    curvature: float,
    direction: float,
) -> float:
    """Distance [m] along the arc of ``curvature`` driven in ``direction`` (+1 ahead, -1 in
    reverse) from configuration ``q = (x, y, yaw)`` at which the outline first meets an occupied
    cell; ``inf`` if it stays clear for :data:`SWEEP`."""
    x, y, yaw = float(q[0]), float(q[1]), float(q[2])
    lengths = np.linspace(SWEEP / SWEEP_POSES, SWEEP, SWEEP_POSES)
    ahead, left, turn = np.array(
        [arc_step(curvature, direction * float(length)) for length in lengths]
    ).T
    heading = yaw + turn  # of each pose along the arc
    px = x + math.cos(yaw) * ahead - math.sin(yaw) * left
    py = y + math.sin(yaw) * ahead + math.cos(yaw) * left
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    points = np.stack(
        [
            px[:, None] + c * outline[:, 0] - s * outline[:, 1],
            py[:, None] + s * outline[:, 0] + c * outline[:, 1],
        ],
        axis=-1,
    )
    hit = np.flatnonzero(occupancy.is_occupied_at(points).any(axis=1))
    return float(lengths[hit[0]]) if hit.size else math.inf


def clear_maneuver(
    robot: Robot, occupancy: OccupancyMap, q: NDArray[np.float64], u: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The step ``u`` from ``q``, or, when it makes the car's controller manoeuvre into a wall
    and driving toward the target on full lock is clearer, one step along that arc instead.

    ``robot`` is a car (``turning_radius > 0``) with a ``yaw`` DOF and a footprint; ``u`` the
    follower's step (a world-frame change of the configuration).
    """
    k = robot.dof_names.index("yaw")
    yaw = float(q[k])
    c, s = math.cos(yaw), math.sin(yaw)
    ahead = c * float(u[0]) + s * float(u[1])
    left = -s * float(u[0]) + c * float(u[1])
    distance = math.hypot(ahead, left)
    top = 1.0 / robot.turning_radius
    if distance < MIN_REACH or abs(robot.pursuit_curvature(left, distance)) <= top:
        return u  # reachable on one arc: the controller drives it as asked
    toward = 1.0 if ahead >= 0 else -1.0
    side = 1.0 if left >= 0 else -1.0
    outline = footprint_outline(robot)
    pose = np.array([q[0], q[1], yaw])
    backing = first_contact(occupancy, outline, pose, curvature=-side * top, direction=-toward)
    if backing == math.inf:
        return u
    going = first_contact(occupancy, outline, pose, curvature=side * top, direction=toward)
    if going <= backing:
        return u
    step = float(robot.step_bound[0])
    arc_ahead, arc_left, turn = arc_step(ARC_SHARE * side * top, toward * step)
    out = np.zeros_like(u)
    out[0] = c * arc_ahead - s * arc_left
    out[1] = s * arc_ahead + c * arc_left
    out[k] = turn
    return robot.clip_action(out)
