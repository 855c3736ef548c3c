"""When a robot that has reached an option's termination set is handed over to the next option.

:class:`HandoverTest` is part of every option's termination condition (see
:class:`~sharp_mj.options.task.OptionTask`); its ``START_MARGIN``-inflated collision checker also
decides where option episodes may start.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.abstraction.workspace_abstraction import WorkspaceAbstraction
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.world import World
from sharp_mj.options.arm_guide import ARM_EPSILON, ARM_TARGET_TOLERANCE, ArmGuidePlanner
from sharp_mj.options.endpoints import Region

# Option episodes start anywhere in the initiation set, with any yaw, where the robot is clear of
# obstacles by START_MARGIN: the configurations in which an earlier option can deliver it (its
# guide is epsilon-clear). A base placed across a door, which no composed policy produces and
# which cannot turn there, is not a start.
START_MARGIN = 0.1  # [m]
# How much less free than its set's centre a base within half the set's radius may be and still be
# handed over: one map cell, the resolution of the distance transform.
CENTRE_SLACK = 0.1  # [m]


class HandoverTest:
    """When a robot in a termination set is handed over to the next option.

    A base whose centre has entered the set while its rear is still in a door would be handed to
    a successor that turns at once and sweeps its corners into the jamb (every failed Husky
    execution of the earlier composed policies did; docs/option_learning.md). So a robot with a footprint is handed over
    only once it is START_MARGIN clear and either free to turn in place (no obstacle within its
    circumscribed radius plus START_MARGIN) or within half the set's radius of its centre and as
    free as the centre, to within CENTRE_SLACK (a set in a narrow corridor, where turning is never
    free: there the centre is no freer than the rest of the corridor). The last condition keeps a
    base whose rear is still in a door from being handed over 0.2 m short of a centre where it
    could turn (Husky S2 task 1: four of 20 executions swept a corner into the jamb).
    """

    def __init__(self, world: World) -> None:
        robot = world.robot
        occupancy = world.scene.occupancy
        # START_MARGIN-inflated checker (a copy of the world's model); option tasks also sample
        # their starts with it.
        self.clear = CollisionChecker(world, margin=START_MARGIN)
        self._robot = robot
        self._arm_target: Callable[[Region], NDArray[np.float64] | None] | None = None
        self._active = robot.kind == "planar" and occupancy is not None
        if not self._active:
            return
        assert occupancy is not None
        self._occupancy = occupancy
        # Distance from each cell centre to the nearest obstacle cell, less half a cell.
        distance = ndimage.distance_transform_edt(occupancy.free) * occupancy.resolution
        self._distance = distance - 0.5 * occupancy.resolution
        footprint = robot.footprint
        radius = 0.0 if footprint is None else footprint.circumscribed_radius
        self._turning = radius + START_MARGIN

    @classmethod
    def of(cls, world: World) -> HandoverTest:
        """The test of ``world``, built once per world (a model copy and a distance transform)."""
        test = _HANDOVER_TESTS.get(world)
        if test is None:
            test = _HANDOVER_TESTS[world] = cls(world)
        return test

    def set_arm_targets(self, target: Callable[[Region], NDArray[np.float64] | None]) -> None:
        """For an arm: hand over only within :data:`~sharp_mj.options.arm_guide.ARM_TARGET_TOLERANCE`
        step bounds of the region's configuration target (``target(region)``, the inverse
        kinematics of its centre that the option guides start and end at), so that the next
        option starts where its guide and its training starts do, not at any configuration
        whose end effector happens to lie in the set (the arm is redundant)."""
        self._arm_target = target

    def __call__(self, q: NDArray[np.float64], region: Region) -> bool:
        if self._arm_target is not None:
            goal = self._arm_target(region)
            if goal is None:
                return True
            steps = np.max(np.abs(np.asarray(q) - goal) / self._robot.step_bound)
            return bool(steps <= ARM_TARGET_TOLERANCE)
        if not self._active:
            return True
        if not self.clear.is_free(q):
            return False
        p = np.asarray(q[:2], dtype=float)
        free = self._free_at(p)
        if free >= self._turning:
            return True
        centre = np.asarray(region.center, dtype=float)
        if np.linalg.norm(p - centre) > 0.5 * region.radius:
            return False
        return bool(free >= min(self._turning, self._free_at(centre)) - CENTRE_SLACK)

    def _free_at(self, p: NDArray[np.float64]) -> float:
        """Distance [m] from ``p`` to the nearest obstacle (0 off the map)."""
        row, col = self._occupancy.cell_of(p)
        rows, cols = self._distance.shape
        return float(self._distance[row, col]) if 0 <= row < rows and 0 <= col < cols else 0.0


_HANDOVER_TESTS: weakref.WeakKeyDictionary[World, HandoverTest] = weakref.WeakKeyDictionary()


def arm_guide_planner(
    abstraction: WorkspaceAbstraction, world: World, *, epsilon: float = ARM_EPSILON
) -> ArmGuidePlanner:
    """An arm's guide planner whose configuration targets the world's handover test also uses
    (:meth:`HandoverTest.set_arm_targets`): options then hand over where their guides start."""
    planner = ArmGuidePlanner(abstraction, world, epsilon=epsilon)
    HandoverTest.of(world).set_arm_targets(planner.target)
    return planner
