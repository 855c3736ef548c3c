"""The option prior's observation: the option as the robot sees it, in its own frame.

The paper's option observation (:func:`~sharp_mj.options.observation.option_observation`) holds the
robot's position relative to the termination centre and its yaw in the map frame, so a policy
learned on it is tied to where the option lies and how it is turned. A policy meant for every
option of a robot, on maps it has never seen (:mod:`sharp_mj.learning.prior`), needs an observation
that only depends on the option's shape near the robot. :func:`local_observation` gives, in the
*local frame* (origin at the robot, x axis along its heading; for a robot without a yaw DOF,
along the guide's direction at the nearest guide point):

- the guide at :data:`LOOKAHEAD` arc lengths beyond the nearest guide point (the path to follow
  and its curvature ahead), as ``(x, y)`` each;
- where the guide holds configurations (bases with a yaw DOF), the heading error to the guide's
  heading at those points, as cosine and sine;
- the termination centre (its direction, clipped to :data:`GOAL_RANGE`), the arc length still to
  go (clipped to :data:`TO_GO_RANGE`) and the termination radius;
- :data:`RAY_COUNT` range readings of the occupancy map around the robot, up to :data:`RAY_RANGE`
  (what a planar lidar would give; obstacles next to the guide that the policy must avoid);
- the guide follower's action (the action a residual policy corrects), in the local frame.

Nothing in it depends on the map frame: translating and rotating the map, the guide and the robot
together leaves it unchanged (up to the map's grid). A residual policy on this observation gives
its correction in the local frame too; :func:`to_map_frame` turns it back.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Robot
from sharp_mj.options.pseudo_reward import PseudoReward

if TYPE_CHECKING:
    from sharp_mj.options.guide import Guide

LOOKAHEAD = (0.0, 0.3, 0.6, 1.2)  # [m] of arc length beyond the nearest guide point
GOAL_RANGE = 2.0  # [m]
TO_GO_RANGE = 5.0  # [m]
RAY_COUNT = 8
RAY_RANGE = 1.0  # [m]
RAY_STEP = 0.05  # [m]
# A residual policy on this observation corrects the guide follower by at most this share of the
# step bound (see :func:`sharp_mj.options.observation.intended_change`).
LOCAL_RESIDUAL_SCALE = 0.3
_RAY_RADII = np.arange(RAY_STEP, RAY_RANGE + 1e-9, RAY_STEP)


def local_observation_size(robot: Robot) -> int:
    """Length of :func:`local_observation` for ``robot``."""
    return 2 * len(LOOKAHEAD) + 2 * len(LOOKAHEAD) + 2 + 2 + RAY_COUNT + robot.dim


def _at_arc(
    values: NDArray[np.float64], arc: NDArray[np.float64], s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``values`` (per guide point) linearly interpolated at arc lengths ``s``."""
    return np.stack([np.interp(s, arc, values[:, k]) for k in range(values.shape[1])], axis=1)


@functools.lru_cache(maxsize=256)
def _unwrapped_yaw(guide: Guide, k: int) -> NDArray[np.float64]:
    """Column ``k`` (the yaw) of ``guide``'s configurations, unwrapped; once per guide (guides
    are immutable and hashed by identity)."""
    return np.unwrap(np.asarray(guide.configurations)[:, k])


def _yaw_index(robot: Robot) -> int | None:
    return robot.dof_names.index("yaw") if "yaw" in robot.dof_names else None


def frame_heading(robot: Robot, reward: PseudoReward, q: NDArray[np.float64]) -> float:
    """Heading of the local frame at ``q`` [rad, map frame]."""
    k = _yaw_index(robot)
    if k is not None:
        return float(q[k])
    points = reward.guide.points
    arc = reward.guide.arc_lengths
    nearest = reward.nearest(q[:2])
    ahead = _at_arc(points, arc, np.array([arc[nearest] + LOOKAHEAD[1]]))[0] - points[nearest]
    if np.linalg.norm(ahead) < 1e-9:  # at the end of the guide: face the termination centre
        ahead = np.asarray(reward.option.termination.center) - q[:2]
    return math.atan2(ahead[1], ahead[0]) if np.linalg.norm(ahead) > 1e-9 else 0.0


def _rotation(angle: float) -> NDArray[np.float64]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def to_map_frame(u_local: NDArray[np.float64], heading: float) -> NDArray[np.float64]:
    """An intended change given in the local frame (heading ``heading``), in the map frame."""
    u = np.array(u_local, dtype=float)
    u[:2] = _rotation(heading) @ u[:2]
    return u


def to_local_frame(u_map: NDArray[np.float64], heading: float) -> NDArray[np.float64]:
    """An intended change given in the map frame, in the local frame of heading ``heading``."""
    return to_map_frame(u_map, -heading)


def ranges(occupancy: OccupancyMap, position: NDArray[np.float64], heading: float) -> NDArray:
    """:data:`RAY_COUNT` distances to the first occupied cell, rays evenly around ``heading``."""
    angles = heading + 2 * math.pi * np.arange(RAY_COUNT) / RAY_COUNT
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    samples = position + directions[:, None, :] * _RAY_RADII[None, :, None]
    hit = occupancy.is_occupied_at(samples)  # (rays, radii)
    first = np.where(hit.any(axis=1), hit.argmax(axis=1), len(_RAY_RADII))
    out = np.full(RAY_COUNT, RAY_RANGE)
    hit_rays = first < len(_RAY_RADII)
    out[hit_rays] = _RAY_RADII[first[hit_rays]] - RAY_STEP
    return out


def local_observation(
    robot: Robot,
    occupancy: OccupancyMap,
    reward: PseudoReward,
    q: NDArray[np.float64],
    follower: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The observation described in the module docs; ``follower`` is the guide follower's action
    (map frame) at ``q``."""
    q = np.asarray(q, dtype=float)
    p = q[:2]
    heading = frame_heading(robot, reward, q)
    to_local = _rotation(-heading)
    guide = reward.guide
    arc = guide.arc_lengths
    nearest = reward.nearest(p)
    s = np.minimum(arc[nearest] + np.asarray(LOOKAHEAD), arc[-1])
    ahead = (_at_arc(guide.points, arc, s) - p) @ to_local.T
    heading_error = np.zeros((len(LOOKAHEAD), 2))
    k = _yaw_index(robot)
    if k is not None and guide.configurations is not None:
        yaw = _unwrapped_yaw(guide, k)
        error = np.interp(s, arc, yaw) - q[k]
        heading_error = np.stack([np.cos(error), np.sin(error)], axis=1)
    centre = (np.asarray(reward.option.termination.center) - p) @ to_local.T
    norm = float(np.linalg.norm(centre))
    if norm > GOAL_RANGE:
        centre *= GOAL_RANGE / norm
    to_go = min(float(arc[-1] - arc[nearest]), TO_GO_RANGE)
    return np.concatenate(
        [
            ahead.ravel(),
            heading_error.ravel(),
            centre,
            [to_go, reward.option.termination.radius],
            ranges(occupancy, p, heading),
            to_local_frame(follower, heading) / robot.step_bound,
        ]
    )
