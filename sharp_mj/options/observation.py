"""The option policy's observation and how its action becomes an intended change.

The paper's observation (:func:`option_observation`) is the configuration relative to the
termination centre (a yaw DOF as its cosine and sine) and the vector to the nearest guide point;
``"motion"`` adds the measured velocity, ``"local"`` is an option prior's robot-frame one. A
residual policy's action corrects the guide follower's (:func:`intended_change`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import ArgumentError, UnknownNameError
from sharp_mj.core.robot import Robot
from sharp_mj.options.arm_guide import ARM_RESIDUAL_SCALE
from sharp_mj.options.arm_observation import arm_local_observation
from sharp_mj.options.endpoints import StateAbstraction
from sharp_mj.options.follower import guide_follower_action
from sharp_mj.options.local_observation import (
    LOCAL_RESIDUAL_SCALE,
    frame_heading,
    local_observation,
    to_map_frame,
)
from sharp_mj.options.pseudo_reward import PseudoReward

OBSERVATIONS: tuple[str, ...] = ("paper", "motion", "local")


def policy_observation(
    robot: Robot,
    abstraction: StateAbstraction,
    reward: PseudoReward,
    q: NDArray[np.float64],
    kind: str = "paper",
    *,
    velocity: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """The option policy's observation at ``q``: the paper's (:func:`option_observation`), the
    paper's with the measured ``velocity`` (``"motion"``, :func:`motion_observation`), or the
    robot-frame one of an option prior (``"local"``: :mod:`sharp_mj.options.local_observation` for a
    planar robot, :mod:`sharp_mj.options.arm_observation` for an arm)."""
    if kind == "paper":
        return option_observation(robot, abstraction, reward, q)
    if kind == "motion":
        if velocity is None:
            raise ArgumentError("the motion option observation needs the measured velocity")
        return motion_observation(robot, abstraction, reward, q, velocity)
    if kind != "local":
        raise UnknownNameError("option observation", kind, OBSERVATIONS)
    follower = guide_follower_action(robot, abstraction, reward, q)
    if robot.kind == "arm" and hasattr(abstraction, "occupied"):
        return arm_local_observation(robot, abstraction, reward, q, follower)  # type: ignore[arg-type]
    occupancy = getattr(abstraction, "occupancy", None)
    if robot.kind != "planar" or occupancy is None:
        raise ArgumentError(
            f"the local option observation needs a planar robot on a map or an arm on a "
            f"workspace abstraction, not {robot.name!r} on {type(abstraction).__name__}"
        )
    return local_observation(robot, occupancy, reward, q, follower)


def intended_change(
    robot: Robot,
    abstraction: StateAbstraction,
    reward: PseudoReward,
    q: NDArray[np.float64],
    u: NDArray[np.float64],
    *,
    residual: bool,
    kind: str = "paper",
    scale: float | None = None,
) -> NDArray[np.float64]:
    """The intended change for a policy action ``u`` (in physical units) at ``q``.

    A planar ``"local"`` policy gives ``u`` in the robot's frame; a residual one a correction of the
    guide follower's action, a local residual one a correction of at most
    ``LOCAL_RESIDUAL_SCALE`` of the step bound (residual policy learning keeps the correction
    small, so that neither exploration nor an early policy undoes the follower); an arm's residual
    likewise at most ``ARM_RESIDUAL_SCALE`` (at the full step bound SAC undid the follower;
    docs/option_learning.md). ``scale``, where given, bounds a residual correction instead, in
    step bounds (a planar ``"paper"`` residual is not bounded otherwise).
    """
    u = np.asarray(u, dtype=float)
    if robot.kind == "arm":  # joint changes, the same in the shoulder frame as in the world's
        if residual:
            u = u * (ARM_RESIDUAL_SCALE if scale is None else scale)
    elif kind == "local":
        u = to_map_frame(u, frame_heading(robot, reward, q))
        if residual:
            u = u * (LOCAL_RESIDUAL_SCALE if scale is None else scale)
    elif residual and scale is not None:
        u = u * scale
    if residual:
        prior = guide_follower_action(robot, abstraction, reward, q)
        if u.shape == prior.shape:  # a bad shape fails later, with the robot's message
            u = robot.clip_action(prior + u)
    return u


def option_observation(
    robot: Robot, abstraction: StateAbstraction, reward: PseudoReward, q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The paper's option observation for configuration ``q``."""
    p = abstraction.position(q)
    nearest = reward.guide.points[reward.nearest(p)] - p
    centre = np.asarray(reward.option.termination.center)
    if robot.kind == "planar":
        parts = [p - centre]
        if "yaw" in robot.dof_names:
            yaw = q[robot.dof_names.index("yaw")]
            parts.append(np.array([math.cos(yaw), math.sin(yaw)]))
        parts.append(nearest)
        return np.concatenate(parts)
    return np.concatenate([q, p - centre, nearest])


def motion_observation(
    robot: Robot,
    abstraction: StateAbstraction,
    reward: PseudoReward,
    q: NDArray[np.float64],
    velocity: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The paper's option observation with ``velocity`` (:meth:`RobotPhysics.velocity`, the rate
    of each DOF) appended; a planar base's ``(vx, vy)`` turned into its own frame (forward and
    lateral speed), since its controller reacts to those (a car keeps going on full lock only while
    rolling toward its target)."""
    v = np.asarray(velocity, dtype=float)
    if robot.kind == "planar" and "yaw" in robot.dof_names:
        yaw = float(q[robot.dof_names.index("yaw")])
        c, s = math.cos(yaw), math.sin(yaw)
        v = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], *v[2:]])
    return np.concatenate([option_observation(robot, abstraction, reward, q), v])
