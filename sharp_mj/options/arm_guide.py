"""Options of an arm: configuration targets, option guides in the 8-D configuration space, and the
configuration-space path follower (paper Sec. 4, the Fetch; HARP's Fetch pipeline).

The workspace abstraction (:mod:`sharp_mj.abstraction.workspace_abstraction`) gives each option 3-D
endpoints: region centroids and interface points of the end effector. :class:`ArmGuidePlanner`
turns them into configuration targets with inverse kinematics (:mod:`sharp_mj.motion.arm_ik`, warm-started
from the nominal pose, the result's end effector in the wanted cell) and plans the option guide
with RRT-Connect in the configuration space: every state collision-free with ``epsilon`` of
clearance (halved, then zero, as for planar guides) and its end effector inside the option's
allowed cells. The guide keeps the configurations and, as its points, the end effector's
positions, so the pseudo-reward (Def. 9) is measured where the abstraction lives. The task's own
start and goal configurations are pinned (:meth:`ArmGuidePlanner.pin`), so ``pi_0`` starts at the
real start and ``pi_{n+1}`` ends at the real goal configuration.

:func:`follow_configuration_path` is the arm's guide follower: a step toward the path
configuration a given number of step bounds beyond the nearest one, scaled uniformly so that no
joint exceeds its step bound (the direction in configuration space is kept).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.abstraction.workspace_abstraction import WorkspaceAbstraction
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import IKError, ModelError
from sharp_mj.core.robot import Robot
from sharp_mj.core.world import World
from sharp_mj.motion.arm_ik import ArmIK
from sharp_mj.motion.ompl_adapter import PlanningSpace, plan_path
from sharp_mj.options.endpoints import Option, Region, StateAbstraction
from sharp_mj.options.guide import FALLBACKS, THOROUGH_CHECKS, Guide

ARM_EPSILON = 0.05  # [m], wanted clearance of an arm guide
ARM_RADIUS = 0.1  # [m], threshold distance t of an arm's initiation and termination sets
ARM_EE_STEP = 0.05  # [m], end-effector travel per control step, for A*'s first cost estimates
ARM_GUIDE_CHECKS = 25_000  # validity checks per RRT-Connect attempt (docs/manipulation.md)
# ... four times that in a thorough search, which the task's own first and last legs always get:
# no plan goes around them, and a way out through a window may need more (docs/manipulation.md).
ARM_TASK_GUIDE_CHECKS = THOROUGH_CHECKS * ARM_GUIDE_CHECKS
ARM_GUIDE_TIME_LIMIT = 50.0  # [s] per attempt, a backstop for a slow machine
ARM_GUIDE_STEP = 0.05  # [rad] / [m], largest joint change between consecutive guide states
ARM_LOOKAHEAD = 1.0  # [step bounds], how far ahead of the nearest guide state the follower aims
VALIDITY_RESOLUTION = 0.01  # [rad] / [m], motion checks along a guide (boards are 2-4 cm thin)
ARM_RESIDUAL_SCALE = 0.3  # largest correction of the follower by a residual policy [step bounds]
ARM_TARGET_TOLERANCE = 1.5  # [step bounds], an arm's largest joint distance from a set's target
ARM_START_SPREAD = ARM_TARGET_TOLERANCE  # [step bounds], option starts around the guide's start
_IK_TRIES = 8


def follow_configuration_path(
    robot: Robot,
    path: NDArray[np.float64],
    q: NDArray[np.float64],
    *,
    lookahead: float = ARM_LOOKAHEAD,
) -> NDArray[np.float64]:
    """Step toward the state of ``path`` ``lookahead`` step bounds beyond the nearest one.

    Distances are measured in step bounds (each joint's change divided by its bound, largest over
    the joints), so the nearest state and the look-ahead weigh a slow torso like a fast wrist.
    """
    bound = robot.step_bound
    d = np.asarray(path, dtype=float) - q
    scaled = np.max(np.abs(d) / bound, axis=1)
    nearest = int(np.argmin(scaled))
    along = np.max(np.abs(path[nearest:] - path[nearest]) / bound, axis=1)
    ahead = np.flatnonzero(along >= lookahead)
    aim = nearest + int(ahead[0]) if ahead.size else len(path) - 1
    u = d[aim]
    size = float(np.max(np.abs(u) / bound))
    if size > 1.0:
        u = u / size
    return robot.clip_action(u)


class ArmGuidePlanner:
    """Plans the option guides of an arm on a workspace abstraction.

    Args:
        abstraction: The workspace abstraction.
        world: The arm in its scene.
        epsilon: Wanted clearance of guide states [m] (with the fallbacks of planar guides).
        max_checks: Validity checks per RRT-Connect attempt: an attempt that finds nothing
            fails alike on any machine and under any load, so the same seed gives the same
            guide (narrow windows need several seconds of checks).
        task_checks: The same in a thorough search (``plan(..., thorough=True)``), which the
            task's own first and last legs (initial and final options) always get: a plan
            cannot go around them.
        time_limit_s: RRT-Connect time limit per attempt [s], a backstop.
        step: Largest joint change between consecutive guide states.
    """

    def __init__(
        self,
        abstraction: WorkspaceAbstraction,
        world: World,
        *,
        epsilon: float = ARM_EPSILON,
        max_checks: int = ARM_GUIDE_CHECKS,
        task_checks: int = ARM_TASK_GUIDE_CHECKS,
        time_limit_s: float = ARM_GUIDE_TIME_LIMIT,
        step: float = ARM_GUIDE_STEP,
    ) -> None:
        if world.robot.kind != "arm":
            raise ModelError(f"robot {world.robot.name!r} is not an arm")
        self.abstraction = abstraction
        self.world = world
        self.robot = world.robot
        self.epsilon = float(epsilon)
        self.max_checks = int(max_checks)
        self.task_checks = int(task_checks)
        self.time_limit_s = float(time_limit_s)
        self.step = float(step)
        self._space = PlanningSpace.real_vector(self.robot.lower, self.robot.upper)
        self._checkers = {f: CollisionChecker(world, margin=f * epsilon) for f in FALLBACKS}
        self._ik = ArmIK(world, margin=0.5 * epsilon)
        self._pinned: dict[tuple[float, ...], NDArray[np.float64]] = {}
        self._targets: dict[
            tuple[tuple[float, ...], tuple[int, ...]], NDArray[np.float64] | None
        ] = {}

    def pin(self, q: ArrayLike) -> tuple[float, ...]:
        """Use configuration ``q`` for any region centred on its end effector (the task's start and
        goal); returns that centre."""
        q = np.asarray(q, dtype=float)
        key = _key(self.abstraction.position(q))
        self._pinned[key] = q.copy()
        return key

    def target(self, region: Region) -> NDArray[np.float64] | None:
        """A collision-free configuration whose end effector is at ``region``'s centre, in one of
        its states; ``None`` if inverse kinematics finds none."""
        key = _key(region.center)
        if key in self._pinned:
            return self._pinned[key]
        cache = (key, tuple(region.states))
        if cache not in self._targets:
            self._targets[cache] = self._solve_target(region)
        return self._targets[cache]

    def _solve_target(self, region: Region) -> NDArray[np.float64] | None:
        for attempt in range(_IK_TRIES):
            try:
                solution = self._ik.solve(np.asarray(region.center), rng=attempt)
            except IKError:
                return None
            if self.abstraction.alpha(solution.q) in region.states:
                return np.array(solution.q)
        return None

    def plan(
        self, option: Option, *, seed: int, spacing: float | None = None, thorough: bool = False
    ) -> Guide | None:
        """The guide of ``option``, or ``None`` if none exists (the option is infeasible);
        ``thorough``: ``task_checks`` validity checks per attempt."""
        start, goal = self.target(option.initiation), self.target(option.termination)
        if start is None or goal is None:
            return None
        allowed = set(option.allowed)
        thorough = thorough or option.kind in ("initial", "final")
        checks = self.task_checks if thorough else self.max_checks
        # The backstop grows with the checks (a thorough attempt may take four times as long).
        time_limit = self.time_limit_s * max(1.0, checks / ARM_GUIDE_CHECKS)
        spent = 0.0
        for fraction, checker in self._checkers.items():

            def valid(q: NDArray[np.float64], checker: CollisionChecker = checker) -> bool:
                return checker.is_free(q) and self.abstraction.alpha(q) in allowed

            t0 = time.perf_counter()
            result = plan_path(
                self._space, valid, start, goal, planner="rrt_connect",
                time_limit_s=time_limit, max_checks=checks, seed=seed,
                max_step=spacing or self.step,
                validity_resolution=VALIDITY_RESOLUTION,
            )  # fmt: skip
            spent += time.perf_counter() - t0
            if result.solved:
                path = np.array(result.path)
                points = np.array([self.abstraction.position(q) for q in path])
                return Guide(option.id, points, fraction * self.epsilon, spent, configurations=path)
        return None


def sample_arm_start(
    rng: np.random.Generator,
    robot: Robot,
    guide: Guide,
    region: Region,
    abstraction: StateAbstraction,
    checker: CollisionChecker,
    *,
    tries: int = 20,
) -> NDArray[np.float64]:
    """A start configuration of an arm option: the guide's first configuration moved by up to
    :data:`ARM_START_SPREAD` step bounds per joint, collision-free and with its end effector in
    the initiation set (the guide's first configuration if no draw qualifies)."""
    if guide.configurations is None:
        raise ModelError(f"guide of {guide.option_id!r} has no configurations")
    q0 = np.asarray(guide.configurations[0], dtype=float)
    for _ in range(tries):
        q = q0 + rng.uniform(-1.0, 1.0, size=robot.dim) * ARM_START_SPREAD * robot.step_bound
        q = np.clip(q, robot.lower, robot.upper)
        if region.contains(abstraction.position(q), abstraction.alpha(q)) and checker.is_free(q):
            return q
    return q0.copy()


def _key(point: ArrayLike) -> tuple[float, ...]:
    return tuple(round(float(v), 4) for v in np.asarray(point, dtype=float))
