"""Flat SAC, the paper's learning baseline (Sec. 4, [17]): one policy for the whole task.

A :class:`GoalTask` is the real task as one RL problem: episodes start at the task's start (with
its start perturbation), the reward is +1000 on reaching the goal and -1 per step otherwise, and a
collision ends the episode. The observation is the configuration (a yaw DOF as its cosine and
sine) and the vector from the robot to the goal position. The policy is SB3 SAC with the same
network, evaluation cadence, evaluation episodes and stopping rule as SHARP's options under the
chosen learning profile, acting directly (there is no guide to correct), from uniformly random
warm-up actions, under the same wall-clock budget.
"""

from __future__ import annotations

import collections
import math
import time
from typing import Any

import numpy as np
from dm_env import specs
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.events import NULL_RECORDER, Recorder
from sharp_mj.core.robot import Robot
from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.policy import learn_option
from sharp_mj.learning.policy_action import deterministic_action
from sharp_mj.learning.profile import profile
from sharp_mj.planning.result import SolveResult, execute_controller, record_executions
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.physics import RobotPhysics
from sharp_mj.tasks.reach import ReachTask, Status

GOAL_REWARD = 1000.0
STEP_REWARD = -1.0
MAX_STEPS = 400_000  # the step cap (and replay buffer size) under a wall-clock budget


def goal_observation(
    robot: Robot, q: NDArray[np.float64], position: NDArray[np.float64], goal: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Configuration features and the vector from ``position`` to the goal position."""
    parts = [np.asarray(q, dtype=float)]
    if "yaw" in robot.dof_names:
        k = robot.dof_names.index("yaw")
        parts = [np.delete(q, k), np.array([math.cos(q[k]), math.sin(q[k])])]
    parts.append(np.asarray(goal, dtype=float) - position)
    return np.concatenate(parts)


class GoalTask(ReachTask):
    """The whole task with the flat baseline's reward (module docs)."""

    def observation_spec(self, physics: RobotPhysics) -> collections.OrderedDict:
        size = len(self._observe(physics))
        return collections.OrderedDict(observation=specs.Array((size,), np.float64, "observation"))

    def _observe(self, physics: RobotPhysics) -> NDArray[np.float64]:
        return goal_observation(
            self._robot,
            physics.configuration(),
            physics.position(),
            np.asarray(self.goal.position, dtype=float),
        )

    def get_observation(self, physics: RobotPhysics) -> collections.OrderedDict:
        return collections.OrderedDict(observation=self._observe(physics))

    def get_reward(self, physics: RobotPhysics) -> float:
        return GOAL_REWARD if self.status(physics) is Status.REACHED_GOAL else STEP_REWARD


def make_goal_environment(base: SharpEnvironment, *, seed: int) -> SharpEnvironment:
    """The flat learning problem of ``base``'s task, on its world, noise and start perturbation."""
    world = base.physics.world
    task = GoalTask(
        checker=CollisionChecker(world),
        start=base.task.start,
        goal=base.task.goal,
        noise=base.task.noise,
        seed=seed,
        jitter=base.task.jitter,
    )
    robot = world.robot
    return SharpEnvironment(
        RobotPhysics.from_world(world),
        task,
        description={**base.description, "method": "sac"},
        time_limit=base.step_limit * robot.control_period,
        n_sub_steps=robot.n_sub_steps,
    )


class SACController:
    """The learned flat policy as a controller on the real task."""

    def __init__(self, model: Any, env: SharpEnvironment) -> None:
        self.model = model
        self.env = env
        self.robot = env.physics.robot
        self.goal = np.asarray(env.task.goal.position, dtype=float)

    def reset(self) -> None:
        pass

    def action(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        obs = goal_observation(self.robot, q, self.env.physics.position(), self.goal)
        normalised = deterministic_action(self.model, obs)
        return np.clip(np.asarray(normalised, dtype=float), -1.0, 1.0) * self.robot.step_bound


def solve_flat_sac(
    env: SharpEnvironment,
    *,
    budget_s: float | None,
    learning_profile: str = "fast",
    executions: int = 20,
    seed: int = 0,
    max_steps: int = MAX_STEPS,
    recorder: Recorder = NULL_RECORDER,
    progress: Any = None,
) -> SolveResult:
    """Learn one SAC policy for ``env``'s task within ``budget_s`` and execute it.

    ``solved`` means the profile's stopping criterion was met (e.g. >= 90 % evaluation success
    for ``fast``); the time to policy is the time at which it was.
    """
    say = progress or (lambda message: None)
    start = time.monotonic()
    prof = profile(
        learning_profile,
        action="direct",
        warmup="random",
        patience=None,
        give_up_after=None,
        max_steps=max_steps,
    )
    learn_seed = derive_seed(seed, "learn:flat")
    train = make_goal_environment(env, seed=learn_seed)
    evaluation = make_goal_environment(env, seed=learn_seed + 1)
    train.set_recorder(recorder, kind="training")
    evaluation.set_recorder(recorder, kind="evaluation")

    def report(steps: int, ev: Any) -> None:
        outcomes = ", ".join(f"{k} {v}" for k, v in sorted(ev.statuses.items()))
        say(
            f"  {steps} SAC steps, evaluation success {ev.success_rate:.0%} ({outcomes}), "
            f"{time.monotonic() - start:.0f} s elapsed"
        )

    deadline = None if budget_s is None else start + budget_s
    learned = learn_option(
        train, evaluation, prof, seed=learn_seed, deadline=deadline, on_evaluation=report
    )
    elapsed = time.monotonic() - start
    result = SolveResult(status="running", method="sac")
    ev = learned.evaluation
    result.learning["flat"] = {
        "steps": learned.steps,
        "time_s": learned.wall_time_s,
        "success_rate": ev.success_rate,
        "mean_steps": ev.mean_steps,
        "stopped": learned.stopped,
        "evaluations": [list(h) for h in learned.evaluations],
    }
    result.stage_times_s = {"learning": elapsed}
    if learned.stopped != "criterion":
        result.status = "timeout"
        result.reason = (
            f"no policy met the {prof.name} criterion within "
            + (f"the budget of {budget_s} s" if learned.stopped == "deadline" else "the step cap")
            + f" (best evaluation success {ev.success_rate:.0%})"
        )
        return result
    result.status = "solved"
    result.time_to_policy_s = elapsed
    controller = SACController(learned.model, env)
    record_executions(
        result,
        env,
        lambda env: execute_controller(controller, env),
        executions=executions,
        recorder=recorder,
    )
    return result
