"""The collision function f(x) of the paper (Sec. 2), answered by MuJoCo.

The checker owns a planner-only copy of the world's model with the floor's contacts disabled, and
its own :class:`mujoco.MjData`, so planning never disturbs a simulation. A configuration is in
collision when any contact exists after ``mj_kinematics`` + ``mj_collision``: by the contact
convention in :mod:`sharp_mj.core.robot` that is robot-obstacle contact, or arm self-contact. One
checker per thread.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.world import World


class CollisionChecker:
    """``f(x)`` for one robot in one world.

    Args:
        world: The compiled world.
        margin: Extra clearance in [m]: geoms closer than this count as touching (obstacle
            inflation, e.g. for epsilon-clear option guides).
    """

    def __init__(self, world: World, *, margin: float = 0.0) -> None:
        if not np.isfinite(margin) or margin < 0:
            raise ArgumentError(f"margin must be a finite number >= 0, got {margin}")
        self.world = world
        self.margin = float(margin)
        model = copy.deepcopy(world.model)
        model.geom_contype[world.floor_geom] = 0
        model.geom_conaffinity[world.floor_geom] = 0
        if margin > 0:
            model.geom_margin[world.obstacle_geoms] = margin
            # The midphase's bounding volumes of a body with several geoms are built when the
            # model compiles, without a margin set afterwards: with it on, the margin is ignored.
            model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
        self.model = model
        self.data = mujoco.MjData(model)
        self.binding = world.robot.bind(model)
        self.checks = 0

    def in_collision(self, q: ArrayLike) -> bool:
        """``f(q) = 1``: the robot at configuration ``q`` touches an obstacle (or itself)."""
        self.checks += 1
        self.binding.set_configuration(self.data, q)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_collision(self.model, self.data)
        if self.margin == 0.0:
            return self.data.ncon > 0
        return bool(np.any(self.data.contact.dist[: self.data.ncon] < self.margin))

    def is_free(self, q: ArrayLike) -> bool:
        """``f(q) = 0``; the form OMPL validity checkers want."""
        return not self.in_collision(q)

    def free_mask(self, qs: ArrayLike) -> NDArray[np.bool_]:
        """:meth:`is_free` for each row of ``qs``."""
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        return np.fromiter((self.is_free(q) for q in qs), dtype=bool, count=len(qs))
