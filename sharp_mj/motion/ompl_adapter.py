"""Geometric motion planning with OMPL behind a small snake_case API.

:func:`plan_path` answers one query "a collision-free path from ``start`` to ``goal``" in a
:class:`PlanningSpace` (``R^n``, SE(2), Reeds-Shepp or Dubins) under an arbitrary Python validity
function ``is_valid(q) -> bool``, and returns a :class:`PlanResult` holding plain numpy data. Every
OMPL object lives and dies inside one call, so nothing of OMPL's leaks to the caller (and nanobind
reports no leaked instances at exit).

The value types live in :mod:`sharp_mj.motion.planning_space` and are re-exported here. The validity
function is the collision function ``f(x) = 0`` of the paper, optionally AND-ed with any other
condition (:func:`~sharp_mj.motion.planning_space.restrict_to_regions` keeps an option guide inside its
two abstract states).

Seeding: OMPL draws the seed of every random generator it creates from one process-global seed
generator. :func:`plan_path` reseeds it (``ompl.util.RNG.setSeed``) with its ``seed`` before it
creates any OMPL object, so planners that stop at their first exact solution (``rrt_connect``,
``rrt``, the KPIECE family, ``fmt``) give the same path for the same seed within one process and
across processes, provided the query ends the same way: a solve that the time limit stops depends
on how far the planner got, so it depends on the machine and its load. ``max_checks`` stops a solve
after a number of validity checks instead, which does not. Anytime planners (``rrt_star``,
``informed_rrt_star``, ``bit_star``, ``prm_star``) refine until the time limit, so their result
depends on how many iterations fit; PRM grows its roadmap in a second thread and is not
reproducible either. Because the seed is global, do not plan from two threads at once.

Importing this module sets OMPL's log level to ``LOG_NONE`` (OMPL otherwise prints on every solve).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from sharp_mj.core.exceptions import PlanningError, UnknownNameError
from sharp_mj.motion.planning_space import (
    SPACE_KINDS,
    PlanningSpace,
    PlanResult,
    PlanStatus,
    SpaceKind,
    Validity,
    restrict_to_regions,
    wrap_angle,
)

ou.setLogLevel(ou.LOG_NONE)

PLANNERS: Final[Mapping[str, Callable[[Any], Any]]] = MappingProxyType(
    {
        "rrt_connect": og.RRTConnect,
        "rrt": og.RRT,
        "rrt_star": og.RRTstar,
        "informed_rrt_star": og.InformedRRTstar,
        "bit_star": og.BITstar,
        "prm": og.PRM,
        "prm_star": og.PRMstar,
        "fmt": og.FMT,
        "kpiece": og.KPIECE1,
        "bkpiece": og.BKPIECE1,
        "lbkpiece": og.LBKPIECE1,
    }
)
"""Planner name -> OMPL planner class, each called with a ``SpaceInformation``.

SORRT* is left out because it ignored its time limit in an obstacle-free problem, and AORRTC
because it crashes when destroyed before it has solved anything.
"""

_MAX_SEED: Final = 2**32 - 2


class _Geometry:
    """One OMPL state space for a :class:`PlanningSpace`: the only place that converts states.

    States come from ``SpaceInformation.allocState``, whose states Python frees; states from
    ``StateSpace.allocState`` are never freed (about 120 bytes each for SE(2)).
    """

    def __init__(self, space: PlanningSpace) -> None:
        self.space = space
        self.dim = space.dim
        if space.is_se2:
            if space.kind == "se2":
                ompl_space = ob.SE2StateSpace()
            elif space.kind == "reeds_shepp":
                ompl_space = ob.ReedsSheppStateSpace(space.turning_radius)
            else:
                ompl_space = ob.DubinsStateSpace(space.turning_radius)
            bounds = ob.RealVectorBounds(2)
        else:
            ompl_space = ob.RealVectorStateSpace(self.dim)
            bounds = ob.RealVectorBounds(self.dim)
        for i, (lo, hi) in enumerate(zip(space.low, space.high, strict=True)):
            bounds.setLow(i, lo)
            bounds.setHigh(i, hi)
        ompl_space.setBounds(bounds)
        self.ompl_space = ompl_space
        self.si = ob.SpaceInformation(ompl_space)
        self.to_array: Callable[[Any], NDArray[np.float64]] = self._converter()

    def _converter(self) -> Callable[[Any], NDArray[np.float64]]:
        if self.space.is_se2:
            return lambda s: np.array((s.getX(), s.getY(), s.getYaw()))
        if self.dim == 2:
            return lambda s: np.array((s[0], s[1]))
        d = self.dim
        return lambda s: np.array(s[0:d])

    def state(self, q: NDArray[np.float64]) -> Any:
        """A new OMPL state holding ``q``."""
        s = self.si.allocState()
        if self.space.is_se2:
            s.setXY(float(q[0]), float(q[1]))
            s.setYaw(float(q[2]))
        else:
            s[0 : self.dim] = [float(v) for v in q]
        return s

    def distance(self, a: Any, b: Any) -> float:
        return float(self.ompl_space.distance(a, b))

    def interpolate(self, a: Any, b: Any, t: float) -> Any:
        out = self.si.allocState()
        self.ompl_space.interpolate(a, b, t, out)
        return out


class _CountingValidity:
    """Wraps ``is_valid``: counts calls, returns a real ``bool``, keeps the first exception."""

    def __init__(self, is_valid: Validity, to_array: Callable[[Any], NDArray[np.float64]]) -> None:
        self.is_valid = is_valid
        self.to_array = to_array
        self.calls = 0
        self.error: BaseException | None = None
        self.stop: Any = None  # the solve's termination condition, fired on an exception
        self.last_call: int | None = None  # fire ``stop`` at this call (a check budget)

    def check(self, q: NDArray[np.float64]) -> bool:
        self.calls += 1
        if self.calls == self.last_call and self.stop is not None:
            self.stop.terminate()
        if self.error is not None:
            return False
        try:
            return bool(self.is_valid(q))
        except Exception as exc:  # re-raised by plan_path after OMPL has returned
            self.error = exc
            if self.stop is not None:
                self.stop.terminate()
            return False

    def __call__(self, state: Any) -> bool:
        q = self.to_array(state)
        # Drop the wrapper now. A kept exception's traceback reaches this frame; a wrapper that
        # outlived its C++ state would stay in nanobind's table, keyed by address, and a new
        # state allocated there later would come back as that wrapper, of the wrong state type.
        del state
        return self.check(q)


def _check_options(
    planner: str,
    time_limit_s: float,
    seed: int,
    *,
    max_checks: int | None = None,
    **positive: float | None,
) -> None:
    if planner not in PLANNERS:
        raise UnknownNameError("planner", planner, PLANNERS)
    if not (math.isfinite(time_limit_s) and time_limit_s > 0):
        raise PlanningError(f"time_limit_s must be a finite number > 0, got {time_limit_s}")
    if (
        isinstance(seed, bool)
        or not isinstance(seed, int | np.integer)
        or not 0 <= seed <= _MAX_SEED
    ):
        raise PlanningError(f"seed must be an int in [0, {_MAX_SEED}], got {seed!r}")
    for name, value in positive.items():
        if value is not None and not (math.isfinite(value) and value > 0):
            raise PlanningError(f"{name} must be a finite number > 0 or None, got {value}")
    if max_checks is not None and (
        isinstance(max_checks, bool)
        or not isinstance(max_checks, int | np.integer)
        or max_checks < 1
    ):
        raise PlanningError(f"max_checks must be an int > 0 or None, got {max_checks!r}")


def _densify(geo: _Geometry, states: list[Any], max_step: float) -> list[Any]:
    """Insert interpolated states so that consecutive states are closer than ``max_step``."""
    out = states[:1]
    for a, b in zip(states[:-1], states[1:], strict=True):
        pieces = math.floor(geo.distance(a, b) / max_step) + 1
        out.extend(geo.interpolate(a, b, j / pieces) for j in range(1, pieces))
        out.append(b)
    return out


def plan_path(
    space: PlanningSpace,
    is_valid: Validity,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    planner: str = "rrt_connect",
    time_limit_s: float = 1.0,
    seed: int,
    goal_tolerance: float = 1e-3,
    simplify: bool = True,
    max_step: float | None = None,
    validity_resolution: float | None = None,
    accept_approximate: bool = False,
    max_checks: int | None = None,
) -> PlanResult:
    """Plan a path from ``start`` to ``goal`` whose every state satisfies ``is_valid``.

    Args:
        space: The configuration space.
        is_valid: ``is_valid(q) -> bool`` for a configuration vector ``q`` (a fresh array).
            Exceptions it raises stop the query and are re-raised.
        start: Start configuration; yaw is wrapped.
        goal: Goal configuration; yaw is wrapped.
        planner: A name from :data:`PLANNERS`.
        time_limit_s: Time budget [s] of the planner's solve.
        max_checks: If given, the solve also stops once it has made this many validity checks.
            A planner that stops at its first exact solution then gives the same result for the
            same seed on any machine and under any load, as long as ``time_limit_s`` does not
            end the solve first (make it a generous backstop).
        seed: Seed in ``[0, 2**32 - 2]``; OMPL's global seed is set to ``seed + 1``.
        goal_tolerance: Distance (the space's metric) within which the goal counts as reached.
        simplify: Shortcut and smooth the path until it stops improving (deterministic, not bound
            by ``time_limit_s``).
        max_step: If given, interpolate along the space's segments so that consecutive path
            points are closer than this distance.
        validity_resolution: Distance between states checked along each motion, in the space's
            units; ``None`` keeps OMPL's default of 1% of the space's maximum extent.
        accept_approximate: Return the path that got closest to the goal as ``APPROXIMATE``
            instead of ``NO_SOLUTION`` when no exact path is found.

    Returns:
        The result. An exact path starts at ``start`` and ends at ``goal`` exactly (or within
        ``goal_tolerance`` of it if the last motion to the exact goal is invalid).

    Raises:
        UnknownNameError: ``planner`` is not in :data:`PLANNERS`.
        PlanningError: Malformed arguments.
    """
    t0 = time.perf_counter()
    _check_options(
        planner, time_limit_s, seed,
        max_checks=max_checks, goal_tolerance=goal_tolerance, max_step=max_step,
        validity_resolution=validity_resolution,
    )  # fmt: skip
    q_start = space.normalize(start, what="start")
    q_goal = space.normalize(goal, what="goal")
    ou.RNG.setSeed(int(seed) + 1)  # before any OMPL object that owns a random generator
    geo = _Geometry(space)
    validity = _CountingValidity(is_valid, geo.to_array)

    def result(status: PlanStatus, path: NDArray[np.float64], length: float = 0.0) -> PlanResult:
        if validity.error is not None:
            raise validity.error
        path.setflags(write=False)
        return PlanResult(status, path, time.perf_counter() - t0, validity.calls, length)

    empty = np.empty((0, space.dim))
    if not (space.contains(q_start) and validity.check(q_start)):
        return result(PlanStatus.INVALID_START, empty)
    if not (space.contains(q_goal) and validity.check(q_goal)):
        return result(PlanStatus.INVALID_GOAL, empty)

    setup = og.SimpleSetup(geo.si)
    setup.setStateValidityChecker(validity)
    si = geo.si
    if validity_resolution is not None:
        si.setStateValidityCheckingResolution(
            validity_resolution / geo.ompl_space.getMaximumExtent()
        )
    goal_state = geo.state(q_goal)
    setup.setStartAndGoalStates(geo.state(q_start), goal_state, goal_tolerance)
    setup.setPlanner(PLANNERS[planner](si))
    # A C++-only condition: PRM evaluates it from a second thread, where a Python callable would
    # deadlock on the GIL that the solving thread holds.
    validity.stop = ob.timedPlannerTerminationCondition(time_limit_s)
    if max_checks is not None:
        validity.last_call = validity.calls + int(max_checks)
    ompl_status = setup.solve(validity.stop).getStatus()
    validity.last_call = None
    exact = ompl_status == ob.PlannerStatus.EXACT_SOLUTION
    approximate = ompl_status == ob.PlannerStatus.APPROXIMATE_SOLUTION and accept_approximate
    if ompl_status == ob.PlannerStatus.INVALID_START:
        return result(PlanStatus.INVALID_START, empty)
    if ompl_status == ob.PlannerStatus.INVALID_GOAL:
        return result(PlanStatus.INVALID_GOAL, empty)
    if not (exact or approximate) or validity.error is not None:
        return result(PlanStatus.NO_SOLUTION, empty)

    if simplify:
        setup.simplifySolution(0.0)  # 0 means "until no further improvement"
    states = list(setup.getSolutionPath().getStates())
    if (
        exact
        and geo.distance(states[-1], goal_state) > 0
        and si.checkMotion(states[-1], goal_state)
    ):
        states.append(goal_state)
    if max_step is not None:
        states = _densify(geo, states, max_step)
    length = sum(geo.distance(a, b) for a, b in zip(states[:-1], states[1:], strict=True))
    path = space.normalize_path([geo.to_array(s) for s in states])
    status = PlanStatus.EXACT if exact else PlanStatus.APPROXIMATE
    return result(status, path, float(length))


def path_length(space: PlanningSpace, path: ArrayLike) -> float:
    """Sum of the space's distances between consecutive points of ``path``; 0 for < 2 points."""
    points = space.normalize_path(path)
    geo = _Geometry(space)
    states = [geo.state(q) for q in points]
    return float(sum(geo.distance(a, b) for a, b in zip(states[:-1], states[1:], strict=True)))


def check_path(
    space: PlanningSpace, is_valid: Validity, path: ArrayLike, *, resolution: float
) -> bool:
    """Whether every point of the segments between consecutive path points is valid.

    Segments are the space's own (straight lines, or Reeds-Shepp / Dubins curves); each is checked
    at both ends and at interior points at most ``resolution`` apart (the space's distance). Points
    outside the bounds are invalid, and so is an empty path.
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise PlanningError(f"resolution must be a finite number > 0, got {resolution}")
    points = space.normalize_path(path)
    if len(points) == 0:
        return False
    geo = _Geometry(space)

    def ok(q: NDArray[np.float64]) -> bool:
        return space.contains(q) and bool(is_valid(q))

    if not ok(points[0]):
        return False
    states = [geo.state(q) for q in points]
    for a, b in zip(states[:-1], states[1:], strict=True):
        pieces = max(1, math.ceil(geo.distance(a, b) / resolution))
        for j in range(1, pieces + 1):
            s = b if j == pieces else geo.interpolate(a, b, j / pieces)
            if not ok(space.normalize(geo.to_array(s))):
                return False
    return True


__all__ = [
    "PLANNERS",
    "SPACE_KINDS",
    "PlanResult",
    "PlanStatus",
    "PlanningSpace",
    "SpaceKind",
    "Validity",
    "check_path",
    "path_length",
    "plan_path",
    "restrict_to_regions",
    "wrap_angle",
]
