"""The guide follower: the simple guide-tracking action that residual option policies correct.

:func:`guide_follower_action` steps toward the guide point after the nearest one (a base with a
configuration-space guide follows that path, an arm its configuration path); it is not an option
policy on its own (it ignores the noise and cuts corners), but it seeds the replay buffer of a
``guided`` warm-up, and a ``residual`` policy's action is this action plus the learned one.
:func:`follow_path` is the base's path follower, shared with RRT-replan.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sharp_mj.abstraction.planar import Abstraction
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Robot
from sharp_mj.options.arm_guide import follow_configuration_path
from sharp_mj.options.endpoints import StateAbstraction
from sharp_mj.options.maneuver import clear_maneuver
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.pursuit import nearest_configuration, pursue_path

FOLLOW_LOOKAHEAD = 0.4  # [m], how far ahead on a configuration guide the follower aims
# The follower of a car: "step" (toward the look-ahead point, as every base) or "pursuit".
CAR_FOLLOWER = "step"
# Whether a car's follower, given the map, turns a manoeuvre into a wall round ("clear",
# :mod:`sharp_mj.options.maneuver`) or leaves the manoeuvre to the controller ("controller").
CAR_MANEUVER = "clear"


# The last follower action asked for: an option task with the robot-frame observation asks for it
# twice per control step at the same configuration (in the observation, and for the residual's
# action). ``(robot, abstraction, reward, q bytes, action)``; the objects are compared by identity.
_last: tuple[Robot, object, PseudoReward, bytes, NDArray[np.float64]] | None = None


def guide_follower_action(
    robot: Robot, abstraction: StateAbstraction, reward: PseudoReward, q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """A simple guide-tracking action: step toward the guide point after the nearest one.

    On its own it is not an option policy (it ignores the noise and cuts corners). It seeds the
    replay buffer of a ``guided`` warm-up, and it is the prior that a ``residual`` option policy
    corrects: such a policy's action is this action plus the learned one (see
    :class:`OptionTask`). The action depends on nothing but the arguments (robot, abstraction and
    reward are immutable), so the last one is given again for the same arguments.
    """
    global _last
    q = np.asarray(q, dtype=float)
    key = q.tobytes()
    last = _last
    if (
        last is not None
        and last[0] is robot
        and last[1] is abstraction
        and last[2] is reward
        and last[3] == key
    ):
        return last[4].copy()
    u = follower_action(robot, abstraction, reward, q)
    _last = (robot, abstraction, reward, key, u.copy())
    return u


def follower_action(
    robot: Robot, abstraction: StateAbstraction, reward: PseudoReward, q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """:func:`guide_follower_action` computed afresh (not given again from the last call)."""
    guide = reward.guide
    if guide.configurations is not None and robot.kind == "planar":
        # The final option ends at the task's goal, whose heading may count.
        reversible = robot.turning_radius == 0.0 and reward.option.kind != "final"
        occupancy = abstraction.occupancy if isinstance(abstraction, Abstraction) else None
        return follow_path(
            robot,
            guide.configurations,
            q,
            lookahead=FOLLOW_LOOKAHEAD,
            reversible=reversible,
            occupancy=occupancy,
        )
    if guide.configurations is not None and robot.kind == "arm":
        return follow_configuration_path(robot, guide.configurations, q)
    p = abstraction.position(q)
    points = guide.points
    aim = points[min(reward.nearest(p) + 1, len(points) - 1)]
    if robot.kind != "planar":
        return robot.clip_action(robot.difference(aim, q))
    u = np.zeros(robot.dim)
    u[:2] = aim - p
    if "yaw" in robot.dof_names:
        k = robot.dof_names.index("yaw")
        u[k] = math.remainder(math.atan2(u[1], u[0]) - q[k], 2 * math.pi)
    occupancy = abstraction.occupancy if isinstance(abstraction, Abstraction) else None
    return _on_the_map(robot, occupancy, q, robot.clip_action(u))


def _on_the_map(
    robot: Robot, occupancy: OccupancyMap | None, q: NDArray[np.float64], u: NDArray[np.float64]
) -> NDArray[np.float64]:
    """A car's step with its manoeuvre turned round where it would drive into a wall (given the
    map and ``CAR_MANEUVER == "clear"``); any other step as it is."""
    if occupancy is None or robot.turning_radius == 0 or CAR_MANEUVER != "clear":
        return u
    return clear_maneuver(robot, occupancy, q, u)


def follow_path(
    robot: Robot,
    path: NDArray[np.float64],
    q: NDArray[np.float64],
    *,
    lookahead: float = FOLLOW_LOOKAHEAD,
    reversible: bool = False,
    occupancy: OccupancyMap | None = None,
) -> NDArray[np.float64]:
    """Step toward the configuration of ``path`` ``lookahead`` [m] beyond the nearest one.

    A car follows the same way: stepping toward the look-ahead point makes its controller steer
    hard for a small heading error, and under the injected noise that beats regulated pure
    pursuit (:func:`~sharp_mj.options.pursuit.pursue_path`, selected with
    ``CAR_FOLLOWER = "pursuit"``; docs/option_learning.md has the measurements).

    The nearest configuration minimises ``|dxy| + 0.5 |dyaw|`` (``|dxy|`` without a yaw DOF;
    with ``reversible``, ``dyaw`` to the nearer of a heading and its reverse, which is then also
    the turn the step asks for: a base that turns in place drives both ways, and its footprint
    is centred on its configuration point, so a heading and its reverse are the same pose to
    follow from).
    The position step keeps the direction to the look-ahead point (scaled down to the step
    bound, not clipped per axis), so the control noise on a short step does not swing a wheeled
    base's heading. ``path`` holds configurations of a planar robot.

    Given the ``occupancy`` map, a car's step that would make its controller manoeuvre into a
    wall is turned round (:func:`~sharp_mj.options.maneuver.clear_maneuver`).
    """
    if CAR_FOLLOWER == "pursuit" and robot.turning_radius > 0 and "yaw" in robot.dof_names:
        return pursue_path(robot, path, q, lookahead=lookahead)
    d, dxy, nearest = nearest_configuration(robot, path, q, reversible=reversible)
    ahead = np.flatnonzero(dxy[nearest:] >= lookahead)
    aim = nearest + int(ahead[0]) if ahead.size else len(path) - 1
    u = d[aim].copy()
    bound = float(robot.step_bound[0])
    if dxy[aim] > bound:
        u[:2] *= bound / dxy[aim]
    return _on_the_map(robot, occupancy, q, robot.clip_action(u))
