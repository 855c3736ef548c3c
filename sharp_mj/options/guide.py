"""Option guides (paper Def. 8): epsilon-clear motion plans between an option's set centres.

A guide runs from the centre of the initiation set to the centre of the termination set, every
point inside the option's allowed abstract states, consecutive points closer than the threshold
``t``, and every point with a collision-free epsilon-neighbourhood. For the planar robots guides
are planned with OMPL in the plane of the robot's position: a point is valid when the free-space
clearance there is at least the robot's inscribed radius plus ``epsilon`` (a distance-transform
lookup, so planning is fast) and it lies in an allowed state, at least ``state_margin`` from any
other abstract state (so that the control noise does not push a robot following the guide into a
foreign state, which would end the option as a drift). When no guide exists with these margins,
smaller ones are tried down to zero; no guide at all means the option is infeasible (Alg. 1 lines
19-21).

A sampling planner's path runs close to corners. Guides are therefore *centred* afterwards: each
inner point climbs the clearance field (and is smoothed toward its neighbours) for a few
iterations, as long as it stays valid and its clearance is below the robot's circumscribed radius
plus ``epsilon``, so a large base following the guide can turn without touching walls. The result
is resampled to the required spacing and re-checked point by point.

A base with a yaw DOF (Husky, Limo) is not a disc: a position path that is clear for the inscribed
radius can still make a 1 m long base scrape a door jamb where it turns. Given the world, the
planner therefore *lifts* the position guide into the robot's configuration space: it plans again
with OMPL in SE(2) (straight segments with turning in place) or, for a car-like base with a
turning radius, along Reeds-Shepp curves, checking the robot's real footprint against obstacles
inflated by ``epsilon`` (halved and then zero when nothing is found), with the same state
constraints on the position. The guide's ``points`` are then the positions of that plan and its
``configurations`` the plan itself, which the guide follower tracks. The start and end headings
are the position guide's directions there, forwards or backwards. For a base that turns in place
the plan's headings are then replaced by those it drives with, along the direction of travel
(forwards or backwards, whichever turns it least), wherever those are valid. Each smaller margin
is tried from the best-ranked pair of headings, the last (zero) from every pair; a car's lift
tries both start headings first and keeps the plan that reverses least (:func:`~sharp_mj.options.pursuit.car_path_cost`).
When no configuration-space plan is found the option is infeasible for the base, as when no
position guide exists: the guide follower on such a position guide seldom reaches the
termination set (docs/option_learning.md).

The planning spaces of a guide span the bounding box of the option's allowed states (one cell
wider), not the whole map: no valid point lies outside it, and on a 75 m map RRT-Connect then
samples two rooms rather than the building. Each RRT-Connect attempt stops after ``max_checks``
validity checks (about a second on this CPU), not after a time: an attempt that finds nothing then
fails on every machine and under any load, so the same seed gives the same guide (the time limit
is a backstop, ten times as long). The end headings of a lift are the 16 headings relative to the
position guide's direction there, and where fewer than two of those are valid (a base in a tight
spot), the 48 between them.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.abstraction.planar import Abstraction
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.robot import Robot
from sharp_mj.core.seeding import derive_seed
from sharp_mj.core.world import World
from sharp_mj.motion.ompl_adapter import PlanningSpace, plan_path
from sharp_mj.options.endpoints import Option
from sharp_mj.options.headings import (
    direction,
    end_headings,
    headings_along_travel,
    resample,
)
from sharp_mj.options.pursuit import car_path_cost

DEFAULT_EPSILON = 0.15  # [m]
DEFAULT_STATE_MARGIN = 0.3  # [m]
CENTRING_ITERATIONS = 30
CENTRING_STEP = 0.04  # [m] per iteration
GUIDE_SPACING = 0.2  # [m], guide points are at most this far apart (and closer than t)
FALLBACKS = (1.0, 0.5, 0.0)  # fractions of epsilon and of the state margin tried in turn
LIFT_FALLBACKS = FALLBACKS  # the same for a guide's lift into configuration space
# A car's lift at each margin: "forward" searches (from either start heading, twice seeded) for
# a Reeds-Shepp plan that arrives along the guide without reversing and keeps the cheapest found
# (:func:`~sharp_mj.options.pursuit.car_path_cost`); "first" keeps the first plan found, as for the other bases.
CAR_LIFT = "forward"
GUIDE_CHECKS = 15_000  # validity checks per RRT-Connect attempt
GUIDE_TIME_LIMIT = 10.0  # [s] per attempt, a backstop for a slow machine
# A thorough search (``plan(..., thorough=True)``) spends this many times the validity checks
# per attempt: a solve searches so once more for an option found infeasible when no plan is left
# without it.
THOROUGH_CHECKS = 4


@dataclass(frozen=True, eq=False)
class Guide:
    """An option guide.

    Attributes:
        option_id: The option it belongs to.
        points: ``(n, k)`` guide points ``p_1..p_n`` in the abstraction's position space.
        epsilon: The clearance (beyond the robot's inscribed radius) it was planned with [m].
        planning_time_s: Wall time spent planning it [s].
        configurations: ``(n, dim)`` robot configurations along the guide when it was planned in
            configuration space (bases with a yaw DOF), else ``None``; ``points`` are then their
            positions.
    """

    option_id: str
    points: NDArray[np.float64]
    epsilon: float
    planning_time_s: float
    configurations: NDArray[np.float64] | None = None

    @property
    def length(self) -> float:
        """Arc length of the guide [m]."""
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())

    @functools.cached_property
    def arc_lengths(self) -> NDArray[np.float64]:
        """Arc length from the first guide point to each point [m] (computed once)."""
        segments = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(segments)])


class GuidePlanner(Protocol):
    """What option refinement needs of a guide planner (planar or arm)."""

    def plan(
        self, option: Option, *, seed: int, spacing: float | None = None, thorough: bool = False
    ) -> Guide | None: ...


class PlanarGuidePlanner:
    """Plans guides for one planar robot on one abstraction.

    Args:
        abstraction: The abstraction (map, states).
        robot: The planar robot (its footprint sets the clearance).
        epsilon: Wanted clearance beyond the inscribed radius [m].
        state_margin: Wanted distance from abstract states the option may not visit [m].
        max_checks: Validity checks per RRT-Connect attempt (see the module docs).
        time_limit_s: OMPL time limit per attempt [s], a backstop.
        world: The robot's world; with it, guides of bases with a yaw DOF are planned in
            configuration space with the real footprint (see the module docs).
    """

    def __init__(
        self,
        abstraction: Abstraction,
        robot: Robot,
        *,
        world: World | None = None,
        epsilon: float = DEFAULT_EPSILON,
        state_margin: float = DEFAULT_STATE_MARGIN,
        max_checks: int = GUIDE_CHECKS,
        time_limit_s: float = GUIDE_TIME_LIMIT,
    ) -> None:
        if robot.footprint is None:
            raise ArgumentError(f"robot {robot.name!r} is not a planar robot")
        self.abstraction = abstraction
        occ = abstraction.occupancy
        self._clearance = ndimage.distance_transform_edt(occ.free) * occ.resolution
        self._inscribed = robot.footprint.inscribed_radius
        self._circumscribed = robot.footprint.circumscribed_radius
        self._gradient = self._clearance_gradient()
        self.epsilon = float(epsilon)
        self.state_margin = float(state_margin)
        self.max_checks = int(max_checks)
        self.time_limit_s = float(time_limit_s)
        self._world = world if world is not None and "yaw" in robot.dof_names else None
        self._robot = robot
        self._checkers: dict[float, CollisionChecker] = {}

    def clearance_at(self, xy: NDArray[np.float64]) -> float:
        """Free-space clearance [m] at a point (0 outside the map)."""
        occ = self.abstraction.occupancy
        row, col = occ.cell_of(xy)
        rows, cols = self._clearance.shape
        if not (0 <= row < rows and 0 <= col < cols):
            return 0.0
        return float(self._clearance[row, col])

    def _clearance_gradient(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        res = self.abstraction.occupancy.resolution
        d_row, d_col = np.gradient(self._clearance, res)
        return d_col, d_row  # d/dx, d/dy

    def centre(
        self, points: NDArray[np.float64], valid: Callable[[NDArray[np.float64]], bool], step: float
    ) -> NDArray[np.float64]:
        """Move inner guide points toward more clearance and smooth them (see module docs)."""
        occ = self.abstraction.occupancy
        grad_x, grad_y = self._gradient
        target = self._circumscribed + self.epsilon
        pts = np.array(points, dtype=float)
        for _ in range(CENTRING_ITERATIONS):
            moved = False
            for k in range(1, len(pts) - 1):
                p = pts[k]
                row, col = occ.cell_of(p)
                g = np.array([grad_x[row, col], grad_y[row, col]])
                push = (
                    g / (np.linalg.norm(g) + 1e-9) * CENTRING_STEP
                    if self.clearance_at(p) < target
                    else 0.0
                )
                smooth = 0.25 * ((pts[k - 1] + pts[k + 1]) / 2 - p)
                candidate = p + push + smooth
                if (
                    valid(candidate)
                    and valid((candidate + pts[k - 1]) / 2)
                    and valid((candidate + pts[k + 1]) / 2)
                ):
                    pts[k] = candidate
                    moved = True
            if not moved:
                break
        return resample(pts, step)

    def _inside_distance(self, allowed: tuple[int, ...]) -> NDArray[np.float64]:
        """Distance [m] from each cell to the nearest free cell of a state not in ``allowed``."""
        labels = self.abstraction.labels
        foreign = (labels >= 0) & ~np.isin(labels, allowed)
        if not foreign.any():
            return np.full(labels.shape, np.inf)
        res = self.abstraction.occupancy.resolution
        return np.asarray(ndimage.distance_transform_edt(~foreign) * res)

    def plan(
        self, option: Option, *, seed: int, spacing: float | None = None, thorough: bool = False
    ) -> Guide | None:
        """The guide of ``option``, or ``None`` if none exists (the option is infeasible);
        ``thorough``: :data:`THOROUGH_CHECKS` times the validity checks per attempt."""
        in_states = _StateTest(
            set(option.allowed), self._inside_distance(option.allowed), self.abstraction
        )
        step = min(spacing or GUIDE_SPACING, 0.9 * option.termination.radius)
        bounds = self.allowed_bounds(option.allowed)
        search = _Search(seed, step, THOROUGH_CHECKS if thorough else 1)
        guide = self._plan_positions(option, in_states, bounds, search)
        if guide is None or self._world is None:
            return guide
        return self._lift(option, guide, in_states, bounds, search)

    def allowed_bounds(self, allowed: tuple[int, ...]) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` [m] of the cells of the abstract states ``allowed``, one
        cell wider on each side (within the map): the planning spaces of the option's guide.
        Every valid guide point lies in those states, so the bounds lose no guide, and the
        planner samples where a guide can be (two rooms of a 75 m building, not all of it)."""
        occ = self.abstraction.occupancy
        rows, cols = np.nonzero(np.isin(self.abstraction.labels, allowed))
        if rows.size == 0:
            return occ.bounds
        xmin, xmax, ymin, ymax = occ.bounds
        (x0, y0), (x1, y1) = occ.center_of(
            np.array([[rows.min() - 1, cols.min() - 1], [rows.max() + 1, cols.max() + 1]])
        )
        half = occ.resolution / 2
        return (
            max(xmin, x0 - half),
            min(xmax, x1 + half),
            max(ymin, y0 - half),
            min(ymax, y1 + half),
        )

    def _solve(
        self,
        space: PlanningSpace,
        valid: Callable[[NDArray[np.float64]], bool],
        start: NDArray[np.float64],
        goal: NDArray[np.float64],
        search: _Search,
    ) -> tuple[NDArray[np.float64] | None, float]:
        """One RRT-Connect attempt: the path (``None`` if unsolved) and the seconds it took."""
        t0 = time.perf_counter()
        result = plan_path(
            space,
            valid,
            start,
            goal,
            planner="rrt_connect",
            time_limit_s=self.time_limit_s * search.scale,
            max_checks=self.max_checks * search.scale,
            seed=search.seed,
            max_step=search.step,
        )
        return (np.array(result.path) if result.solved else None), time.perf_counter() - t0

    def _checker(self, margin: float) -> CollisionChecker:
        if margin not in self._checkers:
            assert self._world is not None
            self._checkers[margin] = CollisionChecker(self._world, margin=margin)
        return self._checkers[margin]

    def _lift(
        self,
        option: Option,
        guide: Guide,
        in_states: _StateTest,
        bounds: tuple[float, float, float, float],
        search: _Search,
    ) -> Guide | None:
        """Plan ``guide`` again in configuration space with the real footprint (module docs);
        ``None`` when there is no such plan."""
        radius = self._robot.turning_radius
        if radius > 0:
            space = PlanningSpace.reeds_shepp(*bounds, turning_radius=radius)
        else:
            space = PlanningSpace.se2(*bounds)
        pts = guide.points
        first = direction(pts[0], pts[min(3, len(pts) - 1)])
        last = direction(pts[max(0, len(pts) - 4)], pts[-1])
        spent = guide.planning_time_s
        for fraction in LIFT_FALLBACKS:
            checker = self._checker(fraction * self.epsilon)
            margin = fraction * self.state_margin

            def valid(
                q: NDArray[np.float64], checker: CollisionChecker = checker, margin: float = margin
            ) -> bool:
                return in_states(q[:2], margin) and checker.is_free(q)

            starts = end_headings(pts[0], first, valid)
            goals = end_headings(pts[-1], last, valid)
            pairs = [(a, b) for a in starts for b in goals]
            tries = [(pair, search) for pair in pairs]
            if fraction != LIFT_FALLBACKS[-1]:
                tries = tries[:1]
            if radius > 0 and CAR_LIFT == "forward" and goals:
                # Arriving along the guide's direction, from either start heading; seeded again
                # where that found a plan that reverses.
                forward = [((a, goals[0]), search) for a in starts]
                reseeded = replace(search, seed=derive_seed(search.seed, "lift:again"))
                others = [t for t in tries if t[0][1] is not goals[0]]
                tries = forward + [(pair, reseeded) for pair, _ in forward] + others
            best: tuple[float, NDArray[np.float64]] | None = None
            for (start, goal), attempt in tries:
                if attempt is not search and best is None:
                    continue  # seeded again only to improve on a plan found
                q, seconds = self._solve(space, valid, start, goal, attempt)
                spent += seconds
                if q is None:
                    continue
                if radius == 0.0:
                    t0 = time.perf_counter()
                    q = headings_along_travel(q, valid)
                    spent += time.perf_counter() - t0
                    best = (0.0, q)
                    break
                cost, reverse = car_path_cost(q)
                if best is None or cost < best[0]:
                    best = (cost, q)
                if CAR_LIFT != "forward" or reverse == 0.0:
                    break
            if best is not None:
                q = best[1]
                return Guide(
                    option.id, q[:, :2].copy(), fraction * self.epsilon, spent, configurations=q
                )
        return None

    def _plan_positions(
        self,
        option: Option,
        in_states: _StateTest,
        bounds: tuple[float, float, float, float],
        search: _Search,
    ) -> Guide | None:
        """The position guide: planned in the plane, centred (module docs)."""
        xmin, xmax, ymin, ymax = bounds
        space = PlanningSpace.real_vector([xmin, ymin], [xmax, ymax])
        start = np.asarray(option.initiation.center, dtype=float)
        goal = np.asarray(option.termination.center, dtype=float)
        spent = 0.0
        for fraction in FALLBACKS:
            need = self._inscribed + fraction * self.epsilon
            margin = fraction * self.state_margin

            def valid(p: NDArray[np.float64], need: float = need, margin: float = margin) -> bool:
                return self.clearance_at(p) >= need and in_states(p, margin)

            path, seconds = self._solve(space, valid, start, goal, search)
            spent += seconds
            if path is not None:
                t0 = time.perf_counter()
                points = self.centre(path, valid, search.step)
                if not all(valid(p) for p in points):
                    points = path  # centring cut a corner: keep the plan
                spent += time.perf_counter() - t0
                return Guide(option.id, points, fraction * self.epsilon, spent)
        return None


@dataclass(frozen=True)
class _Search:
    """One guide search's RRT-Connect seed, guide spacing and multiple of the validity checks
    (and the time limit) per attempt."""

    seed: int
    step: float
    scale: int


@dataclass(frozen=True, eq=False)
class _StateTest:
    """Whether a position lies in an option's allowed states, ``margin`` [m] from the others."""

    allowed: set[int]
    inside: NDArray[np.float64]  # distance to the nearest foreign state, per cell
    abstraction: Abstraction

    def __call__(self, p: NDArray[np.float64], margin: float) -> bool:
        if self.abstraction.alpha(p) not in self.allowed:
            return False
        if margin <= 0.0:
            return True
        row, col = self.abstraction.occupancy.cell_of(p)
        return bool(self.inside[row, col] >= margin)
