"""The option prior's observation for an arm: the option as the arm sees it, from its shoulder.

The paper's option observation of an arm (:func:`~sharp_mj.options.observation.option_observation`) holds
the configuration and the end effector's position relative to the termination centre in the world
frame, so a policy learned on it is tied to where in the workspace the option lies. An arm's
option prior (:mod:`sharp_mj.learning.prior`) acts on options of scenes it has never seen, so
:func:`arm_local_observation` describes an option by its shape near the arm:

- the configuration guide at :data:`ARM_LOOKAHEAD` path lengths beyond the nearest guide state
  (path length in step bounds, the largest joint change over its bound, as the guide follower
  measures it), each as its difference to the configuration in step bounds (clipped to
  :data:`ARM_AHEAD_RANGE`): the motion to follow and how it bends;
- the configuration, every joint but the shoulder pan scaled to its range to ``[-1, 1]`` (where
  gravity and the joint limits act);
- the termination centre relative to the end effector (clipped to :data:`ARM_GOAL_RANGE`), the
  path still to go in step bounds (clipped to :data:`ARM_TO_GO_RANGE`) and the termination radius;
- the end effector's clearance: its distance to the nearest occupied voxel of the abstraction's
  grid (clipped to :data:`ARM_CLEARANCE_RANGE`) and the unit vector from that voxel to it (zero
  beyond the range);
- the guide follower's action in step bounds (the action a residual policy corrects).

Vectors are given in the *shoulder frame*: the world frame turned about the vertical by the
shoulder-pan angle. Turning the scene, the option and its guide about the pan axis together, with
the pan joint turned by the same angle, leaves the observation unchanged (up to the voxel grid):
the same option in a cabinet to the robot's left or in front of it looks the same. A residual
policy's correction is a change of the joint targets, which that turn leaves unchanged too.
"""

from __future__ import annotations

import functools
import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sharp_mj.abstraction.workspace import VoxelGrid
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.robot import Robot
from sharp_mj.options.guide import Guide
from sharp_mj.options.pseudo_reward import PseudoReward

ARM_LOOKAHEAD = (0.0, 1.0, 2.0, 4.0)  # [step bounds] of guide path beyond the nearest state
ARM_AHEAD_RANGE = 5.0  # [step bounds], largest joint difference to a guide state given
ARM_GOAL_RANGE = 0.5  # [m]
ARM_TO_GO_RANGE = 10.0  # [step bounds]
ARM_CLEARANCE_RANGE = 0.3  # [m]
PAN_JOINT = "shoulder_pan"


class VoxelAbstraction(Protocol):
    """What the arm observation needs of an abstraction (a
    :class:`~sharp_mj.abstraction.workspace_abstraction.WorkspaceAbstraction`)."""

    grid: VoxelGrid
    occupied: NDArray[np.bool_]

    def position(self, q: ArrayLike) -> NDArray[np.float64]: ...


def arm_observation_size(robot: Robot) -> int:
    """Length of :func:`arm_local_observation` for ``robot``."""
    return robot.dim * len(ARM_LOOKAHEAD) + (robot.dim - 1) + 3 + 2 + 4 + robot.dim


@functools.lru_cache(maxsize=64)
def _path_arc(guide: Guide, bound: tuple[float, ...]) -> NDArray[np.float64]:
    """Path length of ``guide``'s configurations at each state, in step bounds; once per guide
    (guides are immutable and hashed by identity)."""
    path = np.asarray(guide.configurations, dtype=float)
    steps = np.max(np.abs(np.diff(path, axis=0)) / np.asarray(bound), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


# Per occupancy array (held here, so its id is not reused while cached): the index of the
# nearest occupied voxel per voxel, or None where none is occupied.
_NEAREST: dict[int, tuple[NDArray[np.bool_], NDArray[np.int64] | None]] = {}
_NEAREST_SIZE = 16


def _nearest_obstacle(occupied: NDArray[np.bool_]) -> NDArray[np.int64] | None:
    """Per voxel, the index ``(3,)`` of the nearest occupied voxel (``None`` if none is); one
    distance transform per occupancy array, which is made read-only (a change in place would
    leave the transform stale)."""
    cached = _NEAREST.get(id(occupied))
    if cached is not None and cached[0] is occupied:
        return cached[1]
    occupied.flags.writeable = False
    nearest = None
    if occupied.any():
        _, indices = ndimage.distance_transform_edt(~occupied, return_indices=True)
        nearest = np.moveaxis(np.asarray(indices, dtype=np.int64), 0, -1)
    if len(_NEAREST) >= _NEAREST_SIZE:
        _NEAREST.pop(next(iter(_NEAREST)))
    _NEAREST[id(occupied)] = (occupied, nearest)
    return nearest


def clearance(
    grid: VoxelGrid, occupied: NDArray[np.bool_], point: ArrayLike
) -> tuple[float, NDArray[np.float64]]:
    """Distance from ``point`` to the centre of the nearest occupied voxel less half a voxel
    (clipped to ``[0, ARM_CLEARANCE_RANGE]``) and the unit vector from that centre to ``point``
    (world frame; zero beyond the range). A point outside the grid is measured from the voxel
    nearest to it."""
    nearest = _nearest_obstacle(occupied)
    if nearest is None:
        return ARM_CLEARANCE_RANGE, np.zeros(3)
    p = np.asarray(point, dtype=float)
    cell = np.clip(grid.cell_of(p.reshape(1, 3))[0], 0, np.asarray(grid.shape) - 1)
    obstacle = grid.center_of(nearest[tuple(cell)].reshape(1, 3))[0]
    away = p - obstacle
    norm = float(np.linalg.norm(away))
    distance = min(max(norm - 0.5 * grid.resolution, 0.0), ARM_CLEARANCE_RANGE)
    if distance >= ARM_CLEARANCE_RANGE or norm < 1e-9:
        return distance, np.zeros(3)
    return distance, away / norm


def _shoulder_frame(angle: float) -> NDArray[np.float64]:
    """World to shoulder frame: a turn by ``-angle`` about the vertical."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def arm_local_observation(
    robot: Robot,
    abstraction: VoxelAbstraction,
    reward: PseudoReward,
    q: NDArray[np.float64],
    follower: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The observation described in the module docs; ``follower`` is the guide follower's action
    at ``q``."""
    guide = reward.guide
    if guide.configurations is None:
        raise ArgumentError(
            f"an arm option needs a configuration-space guide ({guide.option_id!r})"
        )
    q = np.asarray(q, dtype=float)
    bound = np.asarray(robot.step_bound, dtype=float)
    path = np.asarray(guide.configurations, dtype=float)
    arc = _path_arc(guide, tuple(bound.tolist()))
    nearest = int(np.argmin(np.max(np.abs(path - q) / bound, axis=1)))
    s = np.minimum(arc[nearest] + np.asarray(ARM_LOOKAHEAD), arc[-1])
    ahead = np.stack([np.interp(s, arc, path[:, j]) for j in range(robot.dim)], axis=1)
    ahead = np.clip((ahead - q) / bound, -ARM_AHEAD_RANGE, ARM_AHEAD_RANGE)
    pan = robot.dof_names.index(PAN_JOINT)
    lower, upper = np.asarray(robot.lower), np.asarray(robot.upper)
    scaled = np.delete(2.0 * (q - lower) / (upper - lower) - 1.0, pan)
    to_shoulder = _shoulder_frame(float(q[pan]))
    ee = abstraction.position(q)
    centre = to_shoulder @ (np.asarray(reward.option.termination.center, dtype=float) - ee)
    norm = float(np.linalg.norm(centre))
    if norm > ARM_GOAL_RANGE:
        centre *= ARM_GOAL_RANGE / norm
    to_go = min(float(arc[-1] - arc[nearest]), ARM_TO_GO_RANGE)
    distance, away = clearance(abstraction.grid, abstraction.occupied, ee)
    return np.concatenate(
        [
            ahead.ravel(),
            scaled,
            centre,
            [to_go, reward.option.termination.radius],
            [distance],
            to_shoulder @ away,
            np.asarray(follower, dtype=float) / bound,
        ]
    )
