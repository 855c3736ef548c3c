"""Regulated pure pursuit: the path follower of a car-like base (one with a turning radius).

A car cannot step toward a point beside it, so the follower chooses a *curvature*, as Nav2's
Regulated Pure Pursuit does: the circle tangent to the heading through a look-ahead point on the
path, ``kappa = 2 * left / d**2``, capped at the tightest turn the car drives. The step it asks
for is the point one step along that arc, with the heading the arc gives; the car's own
controller, which pursues the circle through its target, then drives the same arc. (Stepping
straight toward the look-ahead point instead puts the target a step away at the look-ahead's
bearing, and the controller's circle through it is ``lookahead / step`` times tighter: full lock
for a few degrees of heading error.)

The path's direction of travel (forward or reverse, as on a Reeds-Shepp path) is read from its
configurations; the look-ahead point never passes a cusp, and the step shortens near the path's
end and on tight arcs (the regulation), so the car arrives at a cusp or the goal without
overshooting it. A point the car cannot reach on one arc in its direction of travel (behind it,
or the car faces the other way) is handed to the controller as it is, which manoeuvres.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.robot import Robot

MIN_RADIUS_SCALING = 0.9  # [m], below this turning radius the step shortens (Nav2's default)
MIN_STEP_SHARE = 0.5  # [-], the shortest regulated step as a share of the step bound
REVERSE_COST = 3.0  # [-], a metre driven in reverse costs this many metres forward
CUSP_COST = 1.0  # [m], the cost of a change of direction


def nearest_configuration(
    robot: Robot, path: NDArray[np.float64], q: NDArray[np.float64], *, reversible: bool = False
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """``(path - q, |dxy|, nearest)``: the nearest configuration of a base's ``path`` minimises
    ``|dxy| + 0.5 |dyaw|`` (``|dxy|`` without a yaw DOF), ``dyaw`` wrapped in the returned
    differences to the nearer of a heading and, with ``reversible``, its reverse."""
    d = path - q
    dxy = np.linalg.norm(d[:, :2], axis=1)
    score = dxy
    if "yaw" in robot.dof_names:
        k = robot.dof_names.index("yaw")
        period = math.pi if reversible else 2 * math.pi
        d[:, k] = np.remainder(d[:, k] + period / 2, period) - period / 2
        score = dxy + 0.5 * np.abs(d[:, k])
    return d, dxy, int(np.argmin(score))


def travel_directions(path: NDArray[np.float64]) -> NDArray[np.float64]:
    """+1 where the path runs forward from a configuration (along its heading), -1 in reverse.

    A configuration that does not move to the next takes the direction of the one before it (the
    last one that of the segment into it)."""
    n = len(path)
    out = np.ones(n)
    if n < 2:
        return out
    step = path[1:, :2] - path[:-1, :2]
    along = step[:, 0] * np.cos(path[:-1, 2]) + step[:, 1] * np.sin(path[:-1, 2])
    moving = np.flatnonzero(np.abs(along) > 1e-9)
    if moving.size == 0:
        return out
    sign = np.where(along[moving] < 0, -1.0, 1.0)
    # Forward-fill the sign of the last moving segment; before the first, take the first's.
    last = np.zeros(n - 1, dtype=int)
    last[moving] = np.arange(moving.size)
    last = np.maximum.accumulate(last)
    out[:-1] = sign[last]
    out[: moving[0]] = sign[0]
    out[-1] = out[-2]
    return out


def car_path_cost(path: NDArray[np.float64]) -> tuple[float, float]:
    """``(cost, reverse)`` of a car's ``(x, y, yaw)`` path [m]: its length with the ``reverse``
    metres counted :data:`REVERSE_COST` times, plus :data:`CUSP_COST` per change of direction.
    A car under noise drifts more in reverse and at cusps: on the Limo's S1 options the follower
    failed most on the guides that reverse."""
    segments = np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1)
    directions = travel_directions(path)
    reverse = float(segments[directions[:-1] < 0].sum())
    cusps = int(np.count_nonzero(np.diff(directions) != 0))
    cost = float(segments.sum()) + (REVERSE_COST - 1.0) * reverse + CUSP_COST * cusps
    return cost, reverse


def arc_step(curvature: float, length: float) -> tuple[float, float, float]:
    """``(ahead, left, turn)`` after driving ``length`` [m] (negative: in reverse) on an arc of
    ``curvature`` [1/m] that starts along the heading."""
    turn = curvature * length
    if abs(turn) < 1e-9:
        return length, 0.5 * curvature * length * length, turn
    return math.sin(turn) / curvature, (1.0 - math.cos(turn)) / curvature, turn


def pursue_path(
    robot: Robot, path: NDArray[np.float64], q: NDArray[np.float64], *, lookahead: float
) -> NDArray[np.float64]:
    """The step along the pure-pursuit arc toward ``lookahead`` [m] ahead on ``path``.

    ``path`` holds ``(x, y, yaw)`` configurations of a car (``robot.turning_radius > 0``), the
    nearest one as :func:`nearest_configuration` finds it.
    """
    k = robot.dof_names.index("yaw")
    d, dxy, nearest = nearest_configuration(robot, path, q)
    directions = travel_directions(path)
    direction = directions[nearest]
    cusp = np.flatnonzero(directions[nearest:] != direction)
    end = nearest + int(cusp[0]) if cusp.size else len(path) - 1
    ahead_of = np.flatnonzero(dxy[nearest : end + 1] >= lookahead)
    aim = nearest + int(ahead_of[0]) if ahead_of.size else end

    yaw = float(q[k])
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = float(d[aim, 0]), float(d[aim, 1])
    ahead, left = c * dx + s * dy, -s * dx + c * dy
    distance = math.hypot(ahead, left)
    bound = float(robot.step_bound[0])
    u = np.zeros(robot.dim)
    if distance < 1e-9:
        return u
    if ahead * direction <= 0.0:  # behind the car in its direction of travel: manoeuvre
        u[:2] = (dx, dy)
        if distance > bound:
            u[:2] *= bound / distance
        return robot.clip_action(u)
    top = 1.0 / robot.turning_radius
    curvature = max(-top, min(top, 2.0 * left / (distance * distance)))
    # Regulation: a shorter step on a tight arc, and no further than the cusp or the end.
    radius = 1.0 / abs(curvature) if curvature else math.inf
    length = bound * max(MIN_STEP_SHARE, min(1.0, radius / MIN_RADIUS_SCALING))
    length = min(length, float(dxy[end]) if aim == end else length)
    step_ahead, step_left, turn = arc_step(curvature, direction * length)
    u[0] = c * step_ahead - s * step_left
    u[1] = s * step_ahead + c * step_left
    u[k] = turn
    return robot.clip_action(u)
