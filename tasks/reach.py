"""The reach task: drive the robot from a start configuration to a goal under control noise.

The task follows dm_control's split: it holds no simulation state, only the task definition, the
noise model and the random streams, and asks :class:`~sharp_mj.tasks.physics.RobotPhysics` every
geometric question. An action is the intended change ``u`` of each configuration DOF (paper
Sec. 2); :meth:`ReachTask.before_step` clips it to the robot's step bounds, perturbs the target
``x + u`` with the task's :class:`~sharp_mj.core.noise.ControlNoise`, and hands the result to the
default controller.
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass

import numpy as np
from dm_control.rl import control
from dm_env import specs
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ArgumentError, InvalidActionError, TaskError
from sharp_mj.core.noise import ControlNoise
from sharp_mj.core.seeding import EpisodeSeeds
from sharp_mj.core.validation import float_array
from sharp_mj.tasks.physics import RobotPhysics

GOAL_TOLERANCE = 0.25  # [m], Nav2's default xy goal tolerance
ARM_GOAL_TOLERANCE = 0.05  # [m], end-effector position tolerance for the arm
_JITTER_TRIES = 50


class Status(enum.Enum):
    """How an episode stands or ended."""

    RUNNING = "running"
    REACHED_GOAL = "reached_goal"
    COLLISION = "collision"
    DRIFT = "drift"
    TIMEOUT = "timeout"
    PHYSICS_ERROR = "physics_error"

    @property
    def terminal(self) -> bool:
        return self is not Status.RUNNING


@dataclass(frozen=True)
class Goal:
    """A goal region.

    Attributes:
        configuration: The goal configuration.
        position: The goal point constrained by ``tolerance``: ``(x, y)`` for a mobile base, the
            end-effector position for an arm.
        tolerance: Largest distance in [m] between :meth:`RobotPhysics.position` and ``position``.
        yaw_tolerance: If set, largest yaw error in [rad] (planar robots with a yaw DOF).
    """

    configuration: tuple[float, ...]
    position: tuple[float, ...]
    tolerance: float = GOAL_TOLERANCE
    yaw_tolerance: float | None = None

    def distance(self, physics: RobotPhysics) -> float:
        return float(np.linalg.norm(physics.position() - np.asarray(self.position)))

    def reached(self, physics: RobotPhysics) -> bool:
        if self.distance(physics) > self.tolerance:
            return False
        if self.yaw_tolerance is None:
            return True
        yaw_index = physics.robot.dof_names.index("yaw")
        error = physics.robot.difference(physics.configuration(), self.configuration)[yaw_index]
        return abs(float(error)) <= self.yaw_tolerance


@dataclass(frozen=True)
class StartJitter:
    """Random perturbation of the start configuration drawn from the initial-state stream.

    Attributes:
        scale: Per-DOF half-width of the uniform perturbation, in configuration units.
    """

    scale: tuple[float, ...]


class ReachTask(control.Task):
    """Reach ``goal`` from ``start`` under noise, without touching an obstacle.

    Args:
        physics_checker: Collision checker of the same world, used to keep jittered starts free.
        start: Start configuration.
        goal: The goal region.
        noise: Control noise applied to every target.
        seed: Root seed of the run; episode ``k`` uses ``EpisodeSeeds(seed, k)``.
        jitter: Start perturbation (``None`` for none).
        sparse_reward: Reward 1 on reaching the goal and 0 otherwise (dm_control convention).
    """

    def __init__(
        self,
        *,
        checker: CollisionChecker,
        start: ArrayLike,
        goal: Goal,
        noise: ControlNoise,
        seed: int = 0,
        jitter: StartJitter | None = None,
    ) -> None:
        self._checker = checker
        self._robot = checker.world.robot
        self._start = self._robot.normalize(np.asarray(start, dtype=float))
        self._goal = goal
        self._noise = noise
        self._seed = int(seed)
        self._jitter = jitter
        self._next_episode = 0
        self._seeds = EpisodeSeeds(self._seed, 0)
        self._noise_rng = self._seeds.generator("control_noise")
        self.intended_change = np.zeros(self._robot.dim)  # the last step's clipped action
        self._goal_array = np.array(goal.configuration, dtype=float)
        self._status_key: tuple[int, float, bytes, str | None] | None = None
        self._status = Status.RUNNING
        bound = self._robot.step_bound
        self._action_spec = specs.BoundedArray(
            shape=(self._robot.dim,),
            dtype=np.float64,
            minimum=-bound,
            maximum=bound,
            name="intended_change",
        )

    # -- definition ---------------------------------------------------------------------------
    @property
    def start(self) -> NDArray[np.float64]:
        return self._start.copy()

    @property
    def goal(self) -> Goal:
        return self._goal

    @property
    def noise(self) -> ControlNoise:
        return self._noise

    @property
    def seed(self) -> int:
        return self._seed

    @property
    def jitter(self) -> StartJitter | None:
        return self._jitter

    @property
    def episode_seeds(self) -> EpisodeSeeds:
        """Seeds of the current (most recently started) episode."""
        return self._seeds

    def reseed(self, seed: int) -> None:
        """Use ``seed`` as the root seed from the next reset on, starting again at episode 0."""
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ArgumentError(f"seed must be a non-negative int, got {seed!r}")
        self._seed = int(seed)
        self._next_episode = 0

    @property
    def next_episode(self) -> int:
        """The index of the episode the next reset starts."""
        return self._next_episode

    def set_next_episode(self, episode: int) -> None:
        """Make the next reset start episode ``episode`` (to re-simulate a recorded episode)."""
        if episode < 0:
            raise ArgumentError(f"episode must be >= 0, got {episode}")
        self._next_episode = int(episode)

    # -- dm_control Task interface ---------------------------------------------------------------
    def action_spec(self, physics: RobotPhysics) -> specs.BoundedArray:
        return self._action_spec

    def observation_spec(self, physics: RobotPhysics) -> collections.OrderedDict:
        d = (self._robot.dim,)
        return collections.OrderedDict(
            configuration=specs.Array(d, np.float64, "configuration"),
            velocity=specs.Array(d, np.float64, "velocity"),
            goal=specs.Array(d, np.float64, "goal"),
        )

    def initialize_episode(self, physics: RobotPhysics) -> None:
        self._seeds = EpisodeSeeds(self._seed, self._next_episode)
        self._next_episode += 1
        self._noise_rng = self._seeds.generator("control_noise")
        physics.set_configuration(self._sample_start(self._seeds.generator("initial_state")))

    def _sample_start(self, rng: np.random.Generator) -> NDArray[np.float64]:
        if self._jitter is None:
            return self._start
        scale = np.asarray(self._jitter.scale, dtype=float)
        for _ in range(_JITTER_TRIES):
            q = self._robot.normalize(self._start + rng.uniform(-scale, scale))
            if self._checker.is_free(q):
                return q
        return self._start

    def before_step(self, action: ArrayLike, physics: RobotPhysics) -> None:
        u = float_array(
            action, f"{self._robot.name}: an action", error=InvalidActionError, copy=False
        )
        if u.shape != (self._robot.dim,):
            raise InvalidActionError(
                f"{self._robot.name}: an action has shape ({self._robot.dim},) "
                f"({', '.join(self._robot.dof_names)}), got {u.shape}"
            )
        if not all(map(math.isfinite, u.tolist())):
            raise InvalidActionError(f"{self._robot.name}: the action holds NaN or inf: {u}")
        self.intended_change = self._robot.clip_action(u)
        target = physics.configuration() + self.intended_change
        physics.set_target(self._robot.normalize(self._noise.perturb(target, self._noise_rng)))

    def get_observation(self, physics: RobotPhysics) -> collections.OrderedDict:
        return collections.OrderedDict(
            configuration=physics.configuration(),
            velocity=physics.velocity(),
            goal=self._goal_array.copy(),
        )

    def get_reward(self, physics: RobotPhysics) -> float:
        return 1.0 if self.status(physics) is Status.REACHED_GOAL else 0.0

    def get_termination(self, physics: RobotPhysics) -> float | None:
        return 0.0 if self.status(physics).terminal else None

    def status(self, physics: RobotPhysics) -> Status:
        """Where the episode stands (the environment adds TIMEOUT at its time limit). Computed
        once per physics state: the reward, the termination and the environment each ask."""
        key = physics.state_key()
        if key != self._status_key:
            self._status_key, self._status = key, self._status_of(physics)
        return self._status

    def _status_of(self, physics: RobotPhysics) -> Status:
        if physics.divergence is not None:
            return Status.PHYSICS_ERROR
        if physics.in_collision():
            return Status.COLLISION
        if self._goal.reached(physics):
            return Status.REACHED_GOAL
        return Status.RUNNING


def validate_configuration(checker: CollisionChecker, q: NDArray[np.float64], what: str) -> None:
    """Raise :class:`TaskError` if ``q`` is outside the world or in collision."""
    robot = checker.world.robot
    if q.shape != (robot.dim,) or not np.all(np.isfinite(q)):
        raise TaskError(
            f"{what} must be {robot.dim} finite numbers ({', '.join(robot.dof_names)}), got {q}"
        )
    if robot.kind == "planar":
        xmin, xmax, ymin, ymax = checker.world.scene.bounds
        if not (xmin <= q[0] <= xmax and ymin <= q[1] <= ymax):
            raise TaskError(
                f"{what} ({q[0]:.3f}, {q[1]:.3f}) lies outside the map "
                f"[{xmin:.2f}, {xmax:.2f}] x [{ymin:.2f}, {ymax:.2f}]"
            )
    else:
        lo, hi = robot.lower, robot.upper
        bad = [n for n, v, a, b in zip(robot.dof_names, q, lo, hi, strict=True) if not a <= v <= b]
        if bad:
            raise TaskError(f"{what} is outside the joint limits of {', '.join(bad)}: {q}")
    if checker.in_collision(q):
        raise TaskError(
            f"{what} {np.round(q, 3).tolist()} is in collision for robot {robot.name!r}"
        )
