"""The composed policy (paper Sec. 3.3): a finite-state controller over the plan's options.

The controller has one state per option ``pi_0, pi_1, ..., pi_n, pi_{n+1}``; in state ``q_i`` it
acts with ``pi_i`` and it moves to ``q_{i+1}`` when the robot reaches a configuration in the
initiation set of option ``i + 1`` (for a robot with a footprint: once it may be handed over, as
in the option tasks, see :class:`~sharp_mj.options.termination.HandoverTest`). :func:`execute` runs it
on a real task under control noise and reports the outcome: reached goal, collision, drift (the
robot entered an abstract state that neither the active option nor the next one may visit),
timeout or physics error.

Given a :class:`Recovery`, an execution that drifts, or whose active option runs past its own
step limit without handing over (the length of the option's evaluation episodes), plans again
from where the robot is and goes on with the new stages, as Nav2's recoveries let a navigation
go on; at most ``Recovery.limit`` times per execution. Collisions stay terminal. Without one it
is the paper's composed policy: a drift ends the execution.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.robot import Robot
from sharp_mj.learning.policy_action import Policy, constant_action, deterministic_action
from sharp_mj.options.endpoints import Option, Region
from sharp_mj.options.observation import intended_change, policy_observation
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import StateAbstraction, step_limit
from sharp_mj.planning.result import ExecutionResult, Recovered
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.reach import Status


@dataclass(frozen=True, eq=False)
class Stage:
    """One controller state: an option, its pseudo-reward (which holds its guide) and policy.

    ``residual`` policies were learned as corrections of the guide follower (see
    :class:`~sharp_mj.options.task.OptionTask`); their action is added to the follower's.
    ``observation`` is the policy's observation kind (``"local"``: the robot-frame observation
    and actions of :mod:`sharp_mj.options.local_observation`); ``residual_scale`` the largest
    correction it was learned with (``None``: the observation's own).
    """

    option: Option
    reward: PseudoReward
    policy: Policy
    residual: bool = False
    observation: str = "paper"
    residual_scale: float | None = None

    @property
    def step_limit(self) -> int:
        """The length of the option's evaluation episodes: past it, the option made no progress."""
        return step_limit(self.reward.guide)


class Recovery(Protocol):
    """Plans the stages that go on from configuration ``q`` (empty: no plan)."""

    limit: int  # recoveries per execution

    def replan(self, q: NDArray[np.float64]) -> Sequence[Stage]: ...


class ComposedPolicy:
    """Finite-state controller over ``stages`` (in plan order).

    ``settled(q, region)`` says whether the robot at ``q`` in the next option's initiation set
    ``region`` may be handed over (``None``: whenever it is in the set).
    """

    def __init__(
        self,
        stages: Sequence[Stage],
        abstraction: StateAbstraction,
        robot: Robot,
        *,
        settled: Callable[[NDArray[np.float64], Region], bool] | None = None,
    ) -> None:
        if not stages:
            raise ArgumentError("a composed policy needs at least one stage")
        self.settled = settled
        self.plan = tuple(stages)
        self.stages = self.plan  # the plan, or the stages of the last recovery
        self.abstraction = abstraction
        self.robot = robot
        self.index = 0

    @property
    def option_ids(self) -> tuple[str, ...]:
        return tuple(s.option.id for s in self.stages)

    @property
    def active(self) -> Stage:
        return self.stages[self.index]

    def reset(self) -> None:
        self.stages, self.index = self.plan, 0

    def follow(self, stages: Sequence[Stage]) -> None:
        """Go on with ``stages`` (a recovery's) until the next :meth:`reset`."""
        if not stages:
            raise ArgumentError("a composed policy needs at least one stage")
        self.stages, self.index = tuple(stages), 0

    def update(self, q: NDArray[np.float64]) -> bool:
        """Advance through every stage whose initiation set holds ``q``; True if it switched."""
        position = self.abstraction.position(q)
        state = self.abstraction.alpha(q)
        switched = False
        while self.index + 1 < len(self.stages):
            initiation = self.stages[self.index + 1].option.initiation
            if not initiation.contains(position, state):
                break
            if self.settled is not None and not self.settled(q, initiation):
                break
            self.index += 1
            switched = True
        return switched

    def drifted(self, q: NDArray[np.float64]) -> bool:
        """Whether ``q`` lies in a state neither the active nor the next option may visit."""
        state = self.abstraction.alpha(q)
        allowed = set(self.active.option.allowed)
        if self.index + 1 < len(self.stages):
            allowed |= set(self.stages[self.index + 1].option.allowed)
        return state not in allowed

    def action(
        self, q: NDArray[np.float64], velocity: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """The active option's action for configuration ``q`` and the measured ``velocity``
        (which a ``"motion"`` observation needs), an intended change ``u``."""
        stage = self.active
        normalised = constant_action(stage.policy)  # the guide follower needs no observation
        if normalised is None:
            obs = policy_observation(
                self.robot, self.abstraction, stage.reward, q, stage.observation,
                velocity=velocity,
            )  # fmt: skip
            normalised = deterministic_action(stage.policy, obs)
        u = np.clip(np.asarray(normalised, dtype=float), -1.0, 1.0) * self.robot.step_bound
        if stage.residual or stage.observation == "local":
            u = intended_change(
                self.robot, self.abstraction, stage.reward, q, u,
                residual=stage.residual, kind=stage.observation, scale=stage.residual_scale,
            )  # fmt: skip
        return u


def execute(
    policy: ComposedPolicy, env: SharpEnvironment, *, recovery: Recovery | None = None
) -> ExecutionResult:
    """Run one episode of ``policy`` on ``env`` (the real task, with its noise), recovering
    with ``recovery`` where given (module docs)."""
    ts = env.reset()
    policy.reset()
    q = env.physics.configuration()
    policy.update(q)
    env.set_option(policy.active.option.id)
    visited = [policy.active.option.id]
    recoveries: list[Recovered] = []
    # the step at which the active option has run for its step limit (computed at take-over)
    stalled = policy.active.step_limit if recovery is not None else -1
    while not ts.last():
        # only a "motion" stage observes the velocity: no extra work in the step otherwise
        velocity = env.physics.velocity() if policy.active.observation == "motion" else None
        ts = env.step(policy.action(q, velocity))
        if ts.last():
            break
        q = env.physics.configuration()
        if policy.update(q):
            env.set_option(policy.active.option.id)
            visited.append(policy.active.option.id)
            if recovery is not None:
                stalled = env.steps + policy.active.step_limit
        if policy.drifted(q):
            reason = "drift"
        elif env.steps == stalled:
            reason = "no_progress"
        else:
            continue
        if recovery is not None and len(recoveries) < recovery.limit:
            stages = tuple(recovery.replan(q))
            state = policy.abstraction.alpha(q)
            ids = tuple(s.option.id for s in stages)
            env.note_recovery(reason, state, ids)
            recoveries.append(Recovered(env.steps, reason, state, ids))
            if stages:
                policy.follow(stages)
                policy.update(q)
                env.set_option(policy.active.option.id)
                visited.append(policy.active.option.id)
                stalled = env.steps + policy.active.step_limit
                continue
        if reason == "drift":
            env.abort(Status.DRIFT)
            break
    return ExecutionResult(
        env.status.value,
        env.steps,
        tuple(visited),
        env.task.goal.distance(env.physics),
        tuple(recoveries),
    )
