"""Option guides (paper Def. 8): epsilon-clear motion plans between an option's set centres.

A guide runs from the centre of the initiation set to the centre of the termination set, every
point inside the option's allowed abstract states, consecutive points closer than the threshold
``t``, and every point with a collision-free epsilon-neighbourhood. For the planar robots guides
are planned with OMPL in the plane of the robot's position: a point is valid when the free-space
clearance there is at least the robot's inscribed radius plus ``epsilon`` (a distance-transform
lookup, so planning is fast) and it lies in an allowed state. When no guide exists at the asked
``epsilon``, smaller clearances are tried down to zero; no guide at all means the option is
infeasible (Alg. 1 lines 19-21).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.abstraction import Abstraction
from sharp_mj.ompl_adapter import PlanningSpace, plan_path
from sharp_mj.options import Option
from sharp_mj.robot import Robot

DEFAULT_EPSILON = 0.15  # [m]
GUIDE_SPACING = 0.2  # [m], guide points are at most this far apart (and closer than t)
EPSILON_FALLBACKS = (1.0, 0.5, 0.0)  # fractions of epsilon tried in turn


@dataclass(frozen=True, eq=False)
class Guide:
    """An option guide.

    Attributes:
        option_id: The option it belongs to.
        points: ``(n, k)`` guide points ``p_1..p_n`` in the abstraction's position space.
        epsilon: The clearance (beyond the robot's inscribed radius) it was planned with [m].
        planning_time_s: Wall time spent planning it [s].
    """

    option_id: str
    points: NDArray[np.float64]
    epsilon: float
    planning_time_s: float

    @property
    def length(self) -> float:
        """Arc length of the guide [m]."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


class PlanarGuidePlanner:
    """Plans guides for one planar robot on one abstraction.

    Args:
        abstraction: The abstraction (map, states).
        robot: The planar robot (its footprint sets the clearance).
        epsilon: Wanted clearance beyond the inscribed radius [m].
        time_limit_s: OMPL time limit per attempt [s].
    """

    def __init__(
        self,
        abstraction: Abstraction,
        robot: Robot,
        *,
        epsilon: float = DEFAULT_EPSILON,
        time_limit_s: float = 1.0,
    ) -> None:
        if robot.footprint is None:
            raise ValueError(f"robot {robot.name!r} is not a planar robot")
        self.abstraction = abstraction
        occ = abstraction.occupancy
        self._clearance = ndimage.distance_transform_edt(occ.free) * occ.resolution
        self._inscribed = robot.footprint.inscribed_radius
        self.epsilon = float(epsilon)
        self.time_limit_s = float(time_limit_s)
        xmin, xmax, ymin, ymax = occ.bounds
        self._space = PlanningSpace.real_vector([xmin, ymin], [xmax, ymax])

    def clearance_at(self, xy: NDArray[np.float64]) -> float:
        """Free-space clearance [m] at a point (0 outside the map)."""
        occ = self.abstraction.occupancy
        row, col = occ.cell_of(xy)
        rows, cols = self._clearance.shape
        if not (0 <= row < rows and 0 <= col < cols):
            return 0.0
        return float(self._clearance[row, col])

    def plan(self, option: Option, *, seed: int, spacing: float | None = None) -> Guide | None:
        """The guide of ``option``, or ``None`` if none exists (the option is infeasible)."""
        start = np.asarray(option.initiation.center, dtype=float)
        goal = np.asarray(option.termination.center, dtype=float)
        allowed = set(option.allowed)
        step = min(spacing or GUIDE_SPACING, 0.9 * option.termination.radius)
        spent = 0.0
        for fraction in EPSILON_FALLBACKS:
            need = self._inscribed + fraction * self.epsilon

            def valid(p: NDArray[np.float64], need: float = need) -> bool:
                return self.clearance_at(p) >= need and self.abstraction.alpha(p) in allowed

            result = plan_path(
                self._space,
                valid,
                start,
                goal,
                planner="rrt_connect",
                time_limit_s=self.time_limit_s,
                seed=seed,
                max_step=step,
            )
            spent += result.planning_time_s
            if result.solved:
                return Guide(option.id, np.array(result.path), fraction * self.epsilon, spent)
        return None
