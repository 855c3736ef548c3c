"""RRT-replan, the paper's planning baseline (Sec. 4, [35]): plan, execute, replan where it failed.

OMPL's RRT plans from the robot's configuration to the goal configuration in the robot's own
space (the plane for the point robot, SE(2) for the Husky, Reeds-Shepp curves for the car-like
Limo, the joint box for the Fetch arm), checking the real footprint against obstacles inflated by ``epsilon`` (halved, then zero,
when nothing is found: the same fallbacks as SHARP's option guides). The plan is executed waypoint
by waypoint through the default controller under the task's control noise, with the same path
follower that SHARP's guide follower uses. When the execution ends away from the goal (the robot
left the plan by more than ``deviation``, or stopped making progress along it), a new plan starts
from where the robot is. A collision or the episode's step limit ends the attempt as a failure,
and the next attempt starts again from the task's start (a new episode, new noise). The loop runs
until an attempt reaches the goal or the budget runs out.

The computed solution is the path the successful attempt followed: the executed prefix of every
plan, then the last plan to the goal. Like the other methods' policies, it is executed 20 times
under noise (without replanning) for the success rate and the mean steps.

``ReplanSettings(execution="sequence")`` is RRT-replan as the paper describes it (method
``rrt-replan-paper``): the plan's configurations are handed to the low-level controller in
sequence (:class:`SequenceTracker`: one per control step), with no look-ahead and no
projection onto the path; the closed-loop path follower is the
stronger baseline that SHARP's guide follower shares.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.events import NULL_RECORDER, Recorder
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Robot
from sharp_mj.core.seeding import derive_seed
from sharp_mj.core.world import World
from sharp_mj.motion.ompl_adapter import PlanningSpace, plan_path
from sharp_mj.options.arm_guide import (
    ARM_EPSILON,
    ARM_GUIDE_STEP,
    VALIDITY_RESOLUTION,
    follow_configuration_path,
)
from sharp_mj.options.follower import FOLLOW_LOOKAHEAD, follow_path
from sharp_mj.options.guide import DEFAULT_EPSILON, FALLBACKS
from sharp_mj.planning.result import SolveResult, execute_controller, record_executions
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.reach import Status

ARM_DEVIATION = 3.0  # [step bounds], an arm's largest joint distance from its plan
ATTEMPT_EPISODES = 1_000_000  # attempts use episodes from here on; executions use 0, 1, ...


@dataclass(frozen=True)
class ReplanSettings:
    """Knobs of RRT-replan.

    Attributes:
        planner: OMPL planner name (see :data:`sharp_mj.motion.ompl_adapter.PLANNERS`).
        plan_checks: Validity checks of one planning query: a query that finds nothing within
            them fails alike on every machine and under any load (300,000 are about 5 s on the
            development CPU).
        plan_time_s: Time limit of one planning query [s], a backstop for a slow machine.
        epsilon: Obstacle inflation of the plans [m].
        deviation: Distance from the plan [m] beyond which the robot replans. For an arm the
            epsilon, deviation (in step bounds, see :func:`distance_to_path`) and waypoint
            spacing of :mod:`sharp_mj.options.arm_guide` are used.
        stall_steps: Control steps without progress along the plan after which it replans.
        lookahead: Look-ahead distance of the path follower [m].
        max_step: Spacing of the plan's waypoints [m].
        execution: ``"follower"`` (the closed-loop path follower, :func:`follow`) or
            ``"sequence"`` (the plan's configurations in order, :class:`SequenceTracker`).
    """

    planner: str = "rrt"
    plan_checks: int = 300_000
    plan_time_s: float = 50.0
    epsilon: float = DEFAULT_EPSILON
    deviation: float = 0.5
    stall_steps: int = 40
    lookahead: float = FOLLOW_LOOKAHEAD
    max_step: float = 0.1
    execution: Literal["follower", "sequence"] = "follower"


def follow(
    robot: Robot,
    path: NDArray[np.float64],
    q: NDArray[np.float64],
    lookahead: float,
    *,
    occupancy: OccupancyMap | None = None,
) -> NDArray[np.float64]:
    """The path follower of ``robot``: :func:`~sharp_mj.options.follower.follow_path` for a base
    (on the map ``occupancy``, as SHARP's guide follower),
    :func:`~sharp_mj.options.arm_guide.follow_configuration_path` for an arm (its own look-ahead)."""
    if robot.kind == "arm":
        return follow_configuration_path(robot, path, q)
    return follow_path(robot, path, q, lookahead=lookahead, occupancy=occupancy)


def distance_to_path(
    robot: Robot, path: NDArray[np.float64], q: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Distance from ``q`` to every path state: of the base's ``(x, y)`` [m], or for an arm the
    largest joint difference in step bounds."""
    if robot.kind == "arm":
        return np.max(np.abs(path - q) / robot.step_bound, axis=1)
    return np.linalg.norm(path[:, :2] - q[:2], axis=1)


class PathFollower:
    """Follows a fixed path with the robot's path follower (:func:`follow`; a controller)."""

    def __init__(
        self,
        robot: Robot,
        path: NDArray[np.float64],
        *,
        lookahead: float,
        occupancy: OccupancyMap | None = None,
    ) -> None:
        self.robot = robot
        self.path = np.asarray(path, dtype=float)
        self.lookahead = lookahead
        self.occupancy = occupancy

    def reset(self) -> None:
        pass

    def action(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return follow(self.robot, self.path, q, self.lookahead, occupancy=self.occupancy)


class SequenceTracker:
    """Hands a plan's configurations to the controller in order, one per control step: the
    action of step ``k`` is the change from where the robot is to configuration ``k + 1``
    (clipped to the step bounds), the last one held once reached. The plan's waypoints lie a
    step apart, so without noise this is the plan; with noise the robot lags or drifts, and
    only a new plan brings it back."""

    def __init__(self, robot: Robot, path: NDArray[np.float64]) -> None:
        self.robot = robot
        self.path = np.asarray(path, dtype=float)
        self.index = 0

    def reset(self) -> None:
        self.index = 0

    def action(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        self.index = min(self.index + 1, len(self.path) - 1)
        return self.robot.clip_action(self.robot.difference(self.path[self.index], q))


def controller(
    robot: Robot,
    path: NDArray[np.float64],
    settings: ReplanSettings,
    *,
    occupancy: OccupancyMap | None = None,
) -> PathFollower | SequenceTracker:
    """How a plan is executed under ``settings.execution`` (the follower on the map
    ``occupancy``)."""
    if settings.execution == "sequence":
        return SequenceTracker(robot, path)
    return PathFollower(robot, path, lookahead=settings.lookahead, occupancy=occupancy)


def planning_space(robot: Robot, world: World) -> PlanningSpace:
    """The space RRT plans in: the joint box of an arm, the plane or SE(2) of a base."""
    if robot.kind == "arm":
        return PlanningSpace.real_vector(robot.lower, robot.upper)
    xmin, xmax, ymin, ymax = world.scene.bounds
    if "yaw" not in robot.dof_names:
        return PlanningSpace.real_vector([xmin, ymin], [xmax, ymax])
    if robot.turning_radius > 0:
        return PlanningSpace.reeds_shepp(
            xmin, xmax, ymin, ymax, turning_radius=robot.turning_radius
        )
    return PlanningSpace.se2(xmin, xmax, ymin, ymax)


class RRTReplan:
    """RRT-replan on one task.

    Args:
        env: The real task (robot, map, start, goal, noise).
        budget_s: Wall-clock budget for reaching the goal once [s] (``None``: unlimited).
        executions: Noisy executions of the computed solution.
        seed: Root seed of the planner stream.
        settings: See :class:`ReplanSettings`.
        recorder: Receives the attempts (as ``training`` episodes) and the executions.
        progress: Called with one-line progress messages.
        disturb: Test hook, ``disturb(env, step)`` called after each attempt step (e.g. to push
            the robot off its plan).
    """

    def __init__(
        self,
        env: SharpEnvironment,
        *,
        budget_s: float | None,
        executions: int = 20,
        seed: int = 0,
        settings: ReplanSettings = ReplanSettings(),
        recorder: Recorder = NULL_RECORDER,
        progress: Callable[[str], None] | None = None,
        disturb: Callable[[SharpEnvironment, int], None] | None = None,
    ) -> None:
        self.env = env
        self.robot = env.physics.robot
        arm = self.robot.kind == "arm"
        if env.physics.world.scene.occupancy is None and not arm:
            raise ArgumentError("RRT-replan handles arms and map-based (navigation) environments")
        if arm:
            settings = replace(
                settings, epsilon=ARM_EPSILON, deviation=ARM_DEVIATION, max_step=ARM_GUIDE_STEP
            )
        self.budget_s = budget_s
        self.executions = executions
        self.seed = seed
        self.settings = settings
        self.recorder = recorder
        self.progress = progress or (lambda message: None)
        self.disturb = disturb
        self.space = planning_space(self.robot, env.physics.world)
        self.occupancy = env.physics.world.scene.occupancy
        self._checkers = {
            f: CollisionChecker(env.physics.world, margin=f * settings.epsilon) for f in FALLBACKS
        }
        self.plans = 0
        self.replans: list[str] = []  # why each replan happened: "off the plan" or "no progress"
        self.attempts = 0
        self.planning_time_s = 0.0

    @property
    def method(self) -> str:
        """The method's name: ``rrt-replan``, or ``rrt-replan-paper`` for the sequence."""
        return "rrt-replan-paper" if self.settings.execution == "sequence" else "rrt-replan"

    # -- planning ------------------------------------------------------------------------------
    def plan(self, q: NDArray[np.float64], deadline: float | None) -> NDArray[np.float64] | None:
        """An RRT plan from ``q`` to the goal (with the epsilon fallbacks), or ``None``."""
        goal = np.asarray(self.env.task.goal.configuration, dtype=float)
        for checker in self._checkers.values():
            limit = self.settings.plan_time_s
            if deadline is not None:
                limit = min(limit, deadline - time.monotonic())
                if limit <= 0:
                    return None
            result = plan_path(
                self.space,
                checker.is_free,
                q,
                goal,
                planner=self.settings.planner,
                time_limit_s=limit,
                max_checks=self.settings.plan_checks,
                seed=derive_seed(self.seed, f"rrt:{self.plans}"),
                max_step=self.settings.max_step,
                validity_resolution=VALIDITY_RESOLUTION if self.robot.kind == "arm" else None,
            )
            self.plans += 1
            self.planning_time_s += result.planning_time_s
            if result.solved:
                return np.array(result.path)
        return None

    # -- the plan-execute loop -------------------------------------------------------------------
    def _attempt(self, deadline: float | None) -> list[NDArray[np.float64]] | None:
        """One episode of plan-execute-replan; the followed segments if it reached the goal."""
        env = self.env
        ts = env.reset()
        q = env.physics.configuration()
        segments: list[NDArray[np.float64]] = []
        while not ts.last():
            path = self.plan(q, deadline)
            if path is None:
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                continue  # no plan from here in this query: try again with another seed
            best, since = 0, 0
            tracker = controller(self.robot, path, self.settings, occupancy=self.occupancy)
            while not ts.last():
                ts = env.step(tracker.action(q))
                q = env.physics.configuration()
                if self.disturb is not None and not ts.last():
                    self.disturb(env, env.steps)
                    q = env.physics.configuration()
                distance = distance_to_path(self.robot, path, q)
                nearest = int(np.argmin(distance))
                best, since = (nearest, 0) if nearest > best else (best, since + 1)
                off = distance[nearest] > self.settings.deviation
                if not ts.last() and (off or since >= self.settings.stall_steps):
                    self.replans.append("off the plan" if off else "no progress")
                    self.progress(f"  replanning at step {env.steps} ({self.replans[-1]})")
                    break
            segments.append(path if ts.last() else path[: best + 1])
        return segments if env.status is Status.REACHED_GOAL else None

    def solve(self) -> SolveResult:
        start = time.monotonic()
        deadline = None if self.budget_s is None else start + self.budget_s
        result = SolveResult(status="running", method=self.method)
        self.env.set_recorder(self.recorder, kind="training")
        self.env.task.set_next_episode(ATTEMPT_EPISODES)
        solution = None
        while deadline is None or time.monotonic() < deadline:
            self.attempts += 1
            self.progress(f"attempt {self.attempts}: planning from the start")
            segments = self._attempt(deadline)
            if segments is not None:
                solution = np.concatenate(segments)
                break
            self.progress(f"  attempt {self.attempts} ended: {self.env.status.value}")
        elapsed = time.monotonic() - start
        result.learning[self.method] = {
            "attempts": self.attempts,
            "plans": self.plans,
            "replans": len(self.replans),
            "off_plan_replans": self.replans.count("off the plan"),
            "planning_time_s": self.planning_time_s,
        }
        result.stage_times_s = {
            "planning": self.planning_time_s,
            "attempts": elapsed - self.planning_time_s,
        }
        if solution is None:
            result.status = "timeout"
            result.reason = f"the budget of {self.budget_s} s ran out before the goal was reached"
            return result
        result.status = "solved"
        result.time_to_policy_s = elapsed
        follower = controller(self.robot, solution, self.settings, occupancy=self.occupancy)
        record_executions(
            result,
            self.env,
            lambda env: execute_controller(follower, env),
            executions=self.executions,
            recorder=self.recorder,
        )
        return result
