"""The option task: learn one option on the real task's robot, physics and control noise.

An :class:`OptionTask` is a :class:`~sharp_mj.tasks.ReachTask` whose episodes start in the
option's initiation set, whose reward is the option's pseudo-reward (Def. 9), and which ends on
reaching the termination set (success), drifting into a foreign abstract state, or a collision
(failures, rewarded ``r_p``). Its observation and how a policy's action becomes the robot's
intended change are :mod:`sharp_mj.options.observation`.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from dm_env import specs
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ArgumentError, UnknownNameError
from sharp_mj.core.noise import ControlNoise
from sharp_mj.core.robot import Robot
from sharp_mj.options.arm_guide import sample_arm_start
from sharp_mj.options.endpoints import Option, StateAbstraction
from sharp_mj.options.guide import Guide
from sharp_mj.options.observation import (
    OBSERVATIONS,
    intended_change,
    policy_observation,
)
from sharp_mj.options.pseudo_reward import PseudoReward, RewardEvent
from sharp_mj.options.termination import HandoverTest
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.physics import RobotPhysics
from sharp_mj.tasks.reach import Goal, ReachTask, StartJitter, Status

_START_TRIES = 200
# Episode step limit per metre of guide. A full step covers 0.1 m; the point robot realises about
# 0.08 m per step along a guide, a skid-steer base that turns and lands short about 0.04 m.
STEPS_PER_METRE = 40
MIN_STEPS = 80


def step_limit(guide: Guide) -> int:
    """The episode length of an option with ``guide``: :data:`STEPS_PER_METRE` per metre of
    guide, at least :data:`MIN_STEPS`."""
    return max(MIN_STEPS, math.ceil(STEPS_PER_METRE * guide.length))


class OptionTask(ReachTask):
    """Learn or evaluate one option.

    Args:
        checker: Collision checker of the world.
        abstraction: The state abstraction (``alpha`` and ``position``).
        reward: The option's pseudo-reward (it holds the option and its guide).
        noise: The real task's control noise.
        seed: Root seed of the episodes.
        start_configuration: For the initial option, the configuration episodes start from.
        jitter: For the initial option, the real task's start perturbation.
        residual: Interpret actions as corrections of the guide follower
            (:func:`~sharp_mj.options.follower.guide_follower_action`): the intended change is the
            follower's plus the given one (clipped to the step bound).
        arrivals: Physics states (:meth:`RobotPhysics.state`) in which a preceding option
            hands the robot over, moving; see :mod:`sharp_mj.learning.handover`.
        arrival_share: Share of episodes that start from one of ``arrivals`` (drawn uniformly)
            instead of a sampled configuration at rest.
        observation: ``"paper"`` (:func:`~sharp_mj.options.observation.option_observation`),
            ``"motion"`` (:func:`~sharp_mj.options.observation.motion_observation`) or ``"local"`` (the robot-frame observation of an option
            prior; actions are then in the robot's frame too).
        residual_scale: The largest residual correction in step bounds (``None``: the
            observation's own, see :func:`~sharp_mj.options.observation.intended_change`).
    """

    def __init__(
        self,
        *,
        checker: CollisionChecker,
        abstraction: StateAbstraction,
        reward: PseudoReward,
        noise: ControlNoise,
        seed: int = 0,
        start_configuration: ArrayLike | None = None,
        jitter: StartJitter | None = None,
        residual: bool = False,
        arrivals: Sequence[NDArray[np.float64]] = (),
        arrival_share: float = 0.0,
        observation: str = "paper",
        residual_scale: float | None = None,
    ) -> None:
        if observation not in OBSERVATIONS:
            raise UnknownNameError("option observation", observation, OBSERVATIONS)
        if not 0.0 <= arrival_share <= 1.0:
            raise ArgumentError(f"arrival_share must lie in [0, 1], got {arrival_share}")
        if arrival_share > 0.0 and not arrivals:
            raise ArgumentError("arrival_share > 0 needs arrival states")
        option = reward.option
        robot = checker.world.robot
        centre = np.asarray(option.termination.center, dtype=float)
        configurations = reward.guide.configurations
        arm = robot.kind == "arm"
        if arm and configurations is None:
            raise ArgumentError(f"an arm option needs a configuration-space guide ({option.id!r})")
        configurations = configurations if configurations is not None else np.empty((0, 0))
        start = (
            np.asarray(start_configuration, dtype=float)
            if start_configuration is not None
            else np.array(configurations[0])
            if arm
            else self._configuration_at(robot, option.initiation.center, 0.0)
        )
        goal_q = np.array(configurations[-1]) if arm else self._configuration_at(robot, centre, 0.0)
        goal = Goal(tuple(goal_q.tolist()), tuple(centre.tolist()), option.termination.radius)
        super().__init__(
            checker=checker, start=start, goal=goal, noise=noise, seed=seed, jitter=jitter
        )
        self._abstraction = abstraction
        self._reward_fn = reward
        self._option = option
        handover = HandoverTest.of(checker.world)
        self._clear = None if start_configuration is not None else handover.clear  # sampled starts
        self._handover = None if option.kind == "final" else handover
        self._residual = bool(residual)
        self._start_configuration = None if start_configuration is None else start.copy()
        self._arrivals = tuple(np.array(a, dtype=float) for a in arrivals)
        self._arrival_share = float(arrival_share)
        self._pending_state: NDArray[np.float64] | None = None
        self._potential = 0.0
        self._observation = observation
        self._residual_scale = residual_scale
        self._obs_dim = len(
            policy_observation(
                robot, abstraction, reward, start, observation, velocity=np.zeros(robot.dim)
            )
        )
        # Off while a policy that ignores its observation acts (the guide follower, see
        # :func:`~sharp_mj.learning.policy_action.constant_action`): observations are then zeros.
        self.observe = True
        self._outcome_key: tuple[int, float, bytes, str | None] | None = None
        self._outcome_value: tuple[bool, float, RewardEvent] = (False, 0.0, RewardEvent.PROGRESS)

    @staticmethod
    def _configuration_at(robot: Robot, position: ArrayLike, yaw: float) -> NDArray[np.float64]:
        p = np.asarray(position, dtype=float)
        if robot.kind != "planar":
            raise NotImplementedError("arm options set their start configuration explicitly")
        return np.array([p[0], p[1], yaw][: robot.dim])

    @property
    def option(self) -> Option:
        return self._option

    @property
    def abstraction(self) -> StateAbstraction:
        return self._abstraction

    @property
    def pseudo_reward(self) -> PseudoReward:
        return self._reward_fn

    @property
    def residual(self) -> bool:
        return self._residual

    @property
    def observation(self) -> str:
        return self._observation

    @property
    def residual_scale(self) -> float | None:
        return self._residual_scale

    def environment_kwargs(self) -> dict[str, Any]:
        """What :func:`make_option_environment` needs besides the base environment and the
        abstraction to build this task again (another process's copy runs the same episodes)."""
        return {
            "reward": self._reward_fn,
            "seed": self.seed,
            "start_configuration": self._start_configuration,
            "residual": self._residual,
            "arrivals": self._arrivals,
            "arrival_share": self._arrival_share,
            "observation": self._observation,
            "residual_scale": self._residual_scale,
        }

    def before_step(self, action: ArrayLike, physics: RobotPhysics) -> None:
        if self._residual or self._observation == "local":
            u = np.asarray(action, dtype=float)
            if u.shape == (self._robot.dim,):  # a bad shape fails in super()
                action = intended_change(
                    self._robot, self._abstraction, self._reward_fn, physics.configuration(), u,
                    residual=self._residual, kind=self._observation, scale=self._residual_scale,
                )  # fmt: skip
        super().before_step(action, physics)

    def step_limit(self) -> int:
        """Episode length for this option, from its guide length."""
        return step_limit(self._reward_fn.guide)

    # -- episodes --------------------------------------------------------------------------------
    def _sample_start(self, rng: np.random.Generator) -> NDArray[np.float64]:
        if self._arrival_share > 0.0 and rng.random() < self._arrival_share:
            self._pending_state = self._arrivals[int(rng.integers(len(self._arrivals)))]
            return self._start  # at rest here for a moment; initialize_episode restores the state
        if self._clear is None:
            return super()._sample_start(rng)
        region = self._option.initiation
        robot = self._robot
        if robot.kind == "arm":
            return sample_arm_start(
                rng,
                robot,
                self._reward_fn.guide,
                region,
                self._abstraction,
                self._checker,
            )
        centre = np.asarray(region.center)
        for _ in range(_START_TRIES):
            r = region.radius * math.sqrt(rng.random())
            angle = rng.uniform(-math.pi, math.pi)
            p = centre + r * np.array([math.cos(angle), math.sin(angle)])
            q = self._configuration_at(robot, p, rng.uniform(-math.pi, math.pi))
            if region.contains(p, self._abstraction.alpha(q)) and self._clear.is_free(q):
                return q
        guide = self._reward_fn.guide
        if guide.configurations is not None:
            return np.array(guide.configurations[0], dtype=float)
        return self._configuration_at(robot, centre, 0.0)

    def observation_spec(self, physics: RobotPhysics) -> collections.OrderedDict:
        return collections.OrderedDict(
            observation=specs.Array((self._obs_dim,), np.float64, "observation")
        )

    def get_observation(self, physics: RobotPhysics) -> collections.OrderedDict:
        if not self.observe:
            return collections.OrderedDict(observation=np.zeros(self._obs_dim))
        q = physics.configuration()
        velocity = physics.velocity() if self._observation == "motion" else None
        obs = policy_observation(
            self._robot, self._abstraction, self._reward_fn, q, self._observation,
            velocity=velocity,
        )  # fmt: skip
        return collections.OrderedDict(observation=obs)

    def _outcome(self, physics: RobotPhysics) -> tuple[bool, float, RewardEvent]:
        """``(in collision, reward, event)`` of the physics state; computed once per state, since
        the environment asks for the reward, the termination and the status after each step."""
        key = physics.state_key()
        if self._outcome_key != key:
            collision = physics.in_collision()
            reward, event = (
                (self._reward_fn.r_p, RewardEvent.DRIFTED) if collision else self._evaluate(physics)
            )
            self._outcome_key, self._outcome_value = key, (collision, reward, event)
        return self._outcome_value

    def _evaluate(self, physics: RobotPhysics) -> tuple[float, RewardEvent]:
        q = physics.configuration()
        p = self._abstraction.position(q)
        reward, event = self._reward_fn(p, self._abstraction.alpha(q))
        if (
            event is RewardEvent.TERMINATED
            and self._handover is not None
            and not self._handover(q, self._option.termination)
        ):
            return self._reward_fn.progress_term(p), RewardEvent.PROGRESS
        return reward, event

    def initialize_episode(self, physics: RobotPhysics) -> None:
        self._pending_state = None
        super().initialize_episode(physics)
        if self._pending_state is not None:
            physics.set_state(self._pending_state)
        self._potential = self._reward_fn.potential(
            self._abstraction.position(physics.configuration())
        )

    def get_reward(self, physics: RobotPhysics) -> float:
        if physics.divergence is not None:
            return self._reward_fn.r_p
        collision, reward, event = self._outcome(physics)
        if collision:
            return self._reward_fn.r_p
        if self._reward_fn.variant == "potential" and event is RewardEvent.PROGRESS:
            # A progress state's reward is its potential (the arc-length term at its position).
            reward, self._potential = reward - self._potential, reward
        return reward

    def _status_of(self, physics: RobotPhysics) -> Status:
        if physics.divergence is not None:
            return Status.PHYSICS_ERROR
        collision, _, event = self._outcome(physics)
        if collision:
            return Status.COLLISION
        if event is RewardEvent.TERMINATED:
            return Status.REACHED_GOAL
        if event is RewardEvent.DRIFTED:
            return Status.DRIFT
        return Status.RUNNING


def make_option_environment(
    base: SharpEnvironment,
    abstraction: StateAbstraction,
    reward: PseudoReward,
    *,
    seed: int,
    start_configuration: ArrayLike | None = None,
    description: dict[str, Any] | None = None,
    residual: bool = False,
    arrivals: Sequence[NDArray[np.float64]] = (),
    arrival_share: float = 0.0,
    observation: str = "paper",
    residual_scale: float | None = None,
) -> SharpEnvironment:
    """An environment for one option, sharing ``base``'s world, robot and noise (and, for an
    initial option, its start perturbation); ``residual``, ``arrivals``, ``arrival_share``,
    ``observation`` and ``residual_scale`` as in :class:`OptionTask`."""
    world = base.physics.world
    task = OptionTask(
        checker=CollisionChecker(world),
        abstraction=abstraction,
        reward=reward,
        noise=base.task.noise,
        seed=seed,
        start_configuration=start_configuration,
        jitter=base.task.jitter if start_configuration is not None else None,
        residual=residual,
        arrivals=arrivals,
        arrival_share=arrival_share,
        observation=observation,
        residual_scale=residual_scale,
    )
    robot = world.robot
    return SharpEnvironment(
        RobotPhysics.from_world(world),
        task,
        description=description or {**base.description, "option": reward.option.id},
        time_limit=task.step_limit() * robot.control_period,
        n_sub_steps=robot.n_sub_steps,
    )
