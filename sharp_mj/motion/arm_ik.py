"""Inverse kinematics of the Fetch arm with mink, checked against self-collision and obstacles.

:class:`ArmIK` holds one world's mink :class:`~mink.Configuration` (which owns its own
:class:`mujoco.MjData`, so no simulation state is touched), a :class:`~mink.FrameTask` on the
``ee`` site, a :class:`~mink.PostureTask` toward a nominal configuration (small cost, it keeps the
arm away from odd postures and regularises the redundant DOFs), a
:class:`~mink.ConfigurationLimit`, a :class:`~mink.VelocityLimit` that bounds each IK step to
0.5 rad per hinge (0.1 m for the torso; without it a far target makes the steps jump chaotically
between joint limits), and a :class:`~sharp_mj.core.collision.CollisionChecker`. Build it once per
world and thread and reuse it: construction costs about as much as a few solves.

A solve runs up to ``max_attempts`` attempts of at most ``max_iterations`` differential-IK steps
(``mink.solve_ik`` with the ``daqp`` QP solver, then ``integrate_inplace``). The first attempt
starts from the given initial configuration (default :data:`~sharp_mj.robots_xml.fetch.NOMINAL_Q`),
the next from the nominal configuration when the initial one differs, later ones from
collision-free configurations drawn uniformly inside the joint limits with an explicit
:class:`numpy.random.Generator`, so the same seed gives the same solution. An attempt stops when
the position error (and, for a target with an orientation, the orientation error) is within
tolerance, when it stalls, or after ``max_iterations`` steps. A converged configuration that is in
collision (with the checker's clearance margin) counts as a failed attempt. When no attempt gives
a collision-free configuration within tolerance, :class:`~sharp_mj.core.exceptions.IKError` is raised
with the best residual reached; a bad target never comes back as a solution.

How fast and how often it succeeds on the Fetch: docs/manipulation.md, "Inverse kinematics".
The module is one class, past 400 lines: its single and batched solves share the solver's state
(the mink configuration, tasks and limits, the checker); the checks of what it is asked and the
messages of a failure are in :mod:`sharp_mj.motion.ik_targets`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, overload

import mink
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ArgumentError, IKError, ModelError
from sharp_mj.core.seeding import as_generator
from sharp_mj.core.validation import float_array
from sharp_mj.core.world import World
from sharp_mj.motion.ik_targets import (
    ORIENTATION_WEIGHT,
    Attempt,
    check_options,
    check_position,
    check_rotation,
    failure,
    rotation_angle,
)
from sharp_mj.robots_xml.fetch import EE_SITE, NOMINAL_Q

SOLVER = "daqp"  # the only QP backend installed with mink
POSITION_TOLERANCE = 5e-3  # [m]
ORIENTATION_TOLERANCE = 1e-2  # [rad]
MAX_ITERATIONS = 100  # IK steps per attempt
MAX_ATTEMPTS = 20  # from the initial and the nominal configuration, then random restarts
POSTURE_COST = 1e-3
ORIENTATION_COST = 1.0

_DT = 0.1  # [s], integration step of the IK velocities; the QP's time scale, not physical time
_DAMPING = 1e-5  # Levenberg-Marquardt damping of the whole QP
_LM_DAMPING = 1e-3  # Levenberg-Marquardt damping of the frame task
_MAX_STEP = 0.5  # [rad] per IK step for hinges; slides get a fifth of it in [m]. Without this bound
# a far target makes full Newton steps jump chaotically between joint limits.
_STALL_ITERATIONS = 10  # an attempt stops after this many steps without progress ...
_STALL_PROGRESS = 1e-5  # [m] ... of at least this much in the score below
_RESTART_DRAWS = 100  # draws per restart to find a collision-free start (else the last draw)
_ONE_DOF_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass(frozen=True, eq=False)
class IKSolution:
    """A collision-free configuration that reaches an end-effector target.

    Attributes:
        q: The configuration in the order of the robot's DOFs (``Fetch.dofs``), in [m] and [rad];
            inside the joint limits; read-only.
        position_error: Distance of the ``ee`` site from the target position, in [m].
        orientation_error: Angle between the ``ee`` frame and the target orientation, in [rad];
            ``None`` for a position-only target.
        iterations: IK steps over all attempts.
        attempts: Attempts made; 1 when the first attempt (from the initial configuration)
            succeeded.
    """

    q: NDArray[np.float64]
    position_error: float
    orientation_error: float | None
    iterations: int
    attempts: int


class ArmIK:
    """Inverse kinematics of an arm robot in one world: mink tasks and a collision checker.

    Not thread-safe: use one instance per thread.

    Args:
        world: A world whose robot is an arm (``robot.kind == "arm"``) and whose model's joints
            are exactly the robot's DOFs (``model.nq == model.nv == robot.dim``).
        margin: Clearance in [m] a solution must keep from obstacles (see
            :class:`~sharp_mj.core.collision.CollisionChecker`); links must not touch each other.
        nominal: Configuration the posture task pulls toward and the default start of a solve;
            :data:`~sharp_mj.robots_xml.fetch.NOMINAL_Q` by default.
        posture_cost: Cost of the posture task (the frame task's position cost is 1).
        orientation_cost: Orientation cost of the frame task when a target has an orientation.
        site: Name of the end-effector site.

    Raises:
        ModelError: The robot is not an arm, or the model does not have the layout above.
        ValueError: A cost is not a positive finite number, the margin is negative, or ``nominal`` is
            malformed or outside the joint limits.
    """

    def __init__(
        self,
        world: World,
        *,
        margin: float = 0.0,
        nominal: ArrayLike = NOMINAL_Q,
        posture_cost: float = POSTURE_COST,
        orientation_cost: float = ORIENTATION_COST,
        site: str = EE_SITE,
    ) -> None:
        robot = world.robot
        if robot.kind != "arm":
            raise ModelError(
                f"arm IK needs an arm robot; robot {robot.name!r} in scene "
                f"{world.scene.name!r} is of kind {robot.kind!r}"
            )
        model = world.model
        if model.nq != robot.dim or model.nv != robot.dim:
            raise ModelError(
                f"arm IK needs a model whose joints are exactly the {robot.dim} DOFs of robot "
                f"{robot.name!r}; the model has nq={model.nq}, nv={model.nv}"
            )
        qadr: list[int] = []
        max_steps: list[float] = []
        for name in robot.dof_names:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0 or int(model.jnt_type[jid]) not in _ONE_DOF_JOINTS:
                raise ModelError(
                    f"arm IK: robot {robot.name!r} DOF {name!r} is not a hinge or slide joint of "
                    "the model"
                )
            qadr.append(int(model.jnt_qposadr[jid]))
            slide = int(model.jnt_type[jid]) == _ONE_DOF_JOINTS[1]
            max_steps.append(_MAX_STEP / 5 if slide else _MAX_STEP)
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        if self._site < 0:
            raise ModelError(f"arm IK: the model of robot {robot.name!r} has no site {site!r}")
        for label, cost in (("posture_cost", posture_cost), ("orientation_cost", orientation_cost)):
            if not (math.isfinite(cost) and cost > 0):
                raise ArgumentError(f"{label} must be a positive finite number, got {cost}")

        self.world = world
        self.model = model
        self.lower = robot.lower
        self.upper = robot.upper
        self._qadr = np.asarray(qadr, dtype=np.int64)
        self.nominal = self._check_configuration(nominal, "nominal")
        self.orientation_cost = float(orientation_cost)
        # mink's Configuration owns its own MjData; the model is only read.
        self.configuration = mink.Configuration(model)
        self.frame_task = mink.FrameTask(
            site, "site", position_cost=1.0, orientation_cost=0.0, lm_damping=_LM_DAMPING
        )
        self.posture_task = mink.PostureTask(model, cost=posture_cost)
        self.posture_task.set_target(self._qpos(self.nominal))
        self.checker = CollisionChecker(world, margin=margin)
        self.limits: list[mink.Limit] = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(
                model,
                {name: step / _DT for name, step in zip(robot.dof_names, max_steps, strict=True)},
            ),
        ]

    # -- solving ---------------------------------------------------------------------------------
    def solve(
        self,
        position: ArrayLike,
        rotation: ArrayLike | None = None,
        *,
        initial: ArrayLike | None = None,
        rng: np.random.Generator | int | None = 0,
        max_attempts: int = MAX_ATTEMPTS,
        max_iterations: int = MAX_ITERATIONS,
        position_tolerance: float = POSITION_TOLERANCE,
        orientation_tolerance: float = ORIENTATION_TOLERANCE,
    ) -> IKSolution:
        """A collision-free configuration putting the end effector at a target.

        Args:
            position: Target position of the ``ee`` site, ``(3,)`` in world [m].
            rotation: Target orientation of the ``ee`` frame as a 3x3 rotation matrix (world from
                site, as ``MjData.site_xmat``), or ``None`` for a position-only target.
            initial: Start configuration of the first attempt (the second starts from
                ``nominal``, the others from random configurations); ``nominal`` by default.
            rng: Generator (or seed) of the random restarts; ``None`` is not reproducible.
            max_attempts: Attempts in all, from ``initial``, ``nominal`` and then random
                collision-free configurations.
            max_iterations: IK steps per attempt.
            position_tolerance: Largest accepted position error in [m].
            orientation_tolerance: Largest accepted orientation error in [rad].

        Returns:
            The first collision-free configuration within tolerance.

        Raises:
            IKError: No attempt reached the target collision-free within tolerance.
            ValueError: A malformed target, initial configuration or option.
        """
        target = check_position(position)
        target_rotation = check_rotation(rotation)
        check_options(max_attempts, max_iterations, position_tolerance, orientation_tolerance)
        start = self.nominal if initial is None else self._check_configuration(initial, "initial")
        return self._solve(
            target,
            target_rotation,
            start,
            as_generator(rng),
            max_attempts,
            max_iterations,
            position_tolerance,
            orientation_tolerance,
        )

    @overload
    def solve_many(
        self,
        positions: ArrayLike,
        rotations: Sequence[ArrayLike | None] | NDArray[np.float64] | None = None,
        *,
        warm_start: bool = True,
        strict: Literal[True] = True,
        initial: ArrayLike | None = None,
        rng: np.random.Generator | int | None = 0,
        max_attempts: int = MAX_ATTEMPTS,
        max_iterations: int = MAX_ITERATIONS,
        position_tolerance: float = POSITION_TOLERANCE,
        orientation_tolerance: float = ORIENTATION_TOLERANCE,
    ) -> list[IKSolution]: ...

    @overload
    def solve_many(
        self,
        positions: ArrayLike,
        rotations: Sequence[ArrayLike | None] | NDArray[np.float64] | None = None,
        *,
        warm_start: bool = True,
        strict: Literal[False],
        initial: ArrayLike | None = None,
        rng: np.random.Generator | int | None = 0,
        max_attempts: int = MAX_ATTEMPTS,
        max_iterations: int = MAX_ITERATIONS,
        position_tolerance: float = POSITION_TOLERANCE,
        orientation_tolerance: float = ORIENTATION_TOLERANCE,
    ) -> list[IKSolution | None]: ...

    def solve_many(
        self,
        positions: ArrayLike,
        rotations: Sequence[ArrayLike | None] | NDArray[np.float64] | None = None,
        *,
        warm_start: bool = True,
        strict: bool = True,
        initial: ArrayLike | None = None,
        rng: np.random.Generator | int | None = 0,
        max_attempts: int = MAX_ATTEMPTS,
        max_iterations: int = MAX_ITERATIONS,
        position_tolerance: float = POSITION_TOLERANCE,
        orientation_tolerance: float = ORIENTATION_TOLERANCE,
    ) -> list[IKSolution] | list[IKSolution | None]:
        """:meth:`solve` for each of many targets (e.g. the centres of regions), in order.

        Args:
            positions: Target positions, ``(n, 3)`` in [m].
            rotations: ``n`` target orientations (3x3 matrices or ``None`` each), or ``None`` for
                position-only targets throughout.
            warm_start: Start each target from the previous target's solution (from ``initial``
                for the first target and after a failure); otherwise from ``initial`` each time.
            strict: Raise the first :class:`~sharp_mj.core.exceptions.IKError` (with a note naming the
                target's index); otherwise put ``None`` in place of an unreachable target.
            initial: Start configuration; ``nominal`` by default.
            rng: Generator (or seed) of the random restarts, shared by all targets in order.
            max_attempts: As in :meth:`solve`.
            max_iterations: As in :meth:`solve`.
            position_tolerance: As in :meth:`solve`.
            orientation_tolerance: As in :meth:`solve`.

        Returns:
            One solution per target (``None`` for a failed target when ``strict`` is false).

        Raises:
            IKError: ``strict`` and a target could not be reached.
            ValueError: A malformed target, initial configuration or option.
        """
        targets = np.array(positions, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != 3:
            raise ArgumentError(f"positions must have shape (n, 3), got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            bad = np.flatnonzero(~np.all(np.isfinite(targets), axis=1)).tolist()
            raise ArgumentError(f"positions hold non-finite values in rows {bad}")
        n = len(targets)
        if rotations is None:
            target_rotations: list[NDArray[np.float64] | None] = [None] * n
        else:
            if len(rotations) != n:
                raise ArgumentError(f"got {len(rotations)} rotations for {n} positions")
            target_rotations = [check_rotation(r) for r in rotations]
        check_options(max_attempts, max_iterations, position_tolerance, orientation_tolerance)
        first = self.nominal if initial is None else self._check_configuration(initial, "initial")
        gen = as_generator(rng)

        solutions: list[IKSolution | None] = []
        start = first
        for i, (target, target_rotation) in enumerate(zip(targets, target_rotations, strict=True)):
            try:
                solution = self._solve(
                    target,
                    target_rotation,
                    start,
                    gen,
                    max_attempts,
                    max_iterations,
                    position_tolerance,
                    orientation_tolerance,
                )
            except IKError as error:
                if strict:
                    error.add_note(f"target {i} of {n} in the batch")
                    raise
                solutions.append(None)
                start = first
                continue
            solutions.append(solution)
            start = solution.q if warm_start else first
        return solutions

    # -- internals -------------------------------------------------------------------------------
    def _solve(
        self,
        target: NDArray[np.float64],
        target_rotation: NDArray[np.float64] | None,
        start: NDArray[np.float64],
        rng: np.random.Generator,
        max_attempts: int,
        max_iterations: int,
        position_tolerance: float,
        orientation_tolerance: float,
    ) -> IKSolution:
        rotation = (
            mink.SO3.identity()
            if target_rotation is None
            else mink.SO3.from_matrix(target_rotation)
        )
        self.frame_task.set_target(mink.SE3.from_rotation_and_translation(rotation, target))
        self.frame_task.set_orientation_cost(
            0.0 if target_rotation is None else self.orientation_cost
        )
        starts = [start] if np.array_equal(start, self.nominal) else [start, self.nominal]
        best: Attempt | None = None
        best_free: Attempt | None = None
        iterations = 0
        for attempt in range(max_attempts):
            q0 = starts[attempt] if attempt < len(starts) else self._random_start(rng)
            result = self._attempt(
                target,
                target_rotation,
                q0,
                max_iterations,
                position_tolerance,
                orientation_tolerance,
            )
            iterations += result.iterations
            if result.converged and not result.in_collision:
                result.q.flags.writeable = False
                return IKSolution(
                    result.q,
                    result.position_error,
                    result.orientation_error,
                    iterations,
                    attempt + 1,
                )
            if best is None or result.score() < best.score():
                best = result
            if not result.in_collision and (
                best_free is None or result.score() < best_free.score()
            ):
                best_free = result
        assert best is not None  # max_attempts >= 1 was checked
        raise failure(
            target,
            target_rotation is not None,
            best,
            best_free,
            max_attempts,
            iterations,
            position_tolerance,
            orientation_tolerance,
            self.checker.margin,
        )

    def _attempt(
        self,
        target: NDArray[np.float64],
        target_rotation: NDArray[np.float64] | None,
        q0: NDArray[np.float64],
        max_iterations: int,
        position_tolerance: float,
        orientation_tolerance: float,
    ) -> Attempt:
        cfg = self.configuration
        tasks = [self.frame_task, self.posture_task]
        cfg.update(self._qpos(q0))
        best_score = math.inf
        stalled = 0
        steps = 0
        while True:
            perr, oerr = self._errors(target, target_rotation)
            if perr <= position_tolerance and (oerr is None or oerr <= orientation_tolerance):
                break
            score = perr + ORIENTATION_WEIGHT * (oerr or 0.0)
            if score < best_score - _STALL_PROGRESS:
                best_score, stalled = score, 0
            else:
                stalled += 1
            if steps >= max_iterations or stalled >= _STALL_ITERATIONS:
                break
            try:
                velocity = mink.solve_ik(
                    cfg, tasks, _DT, SOLVER, damping=_DAMPING, limits=self.limits
                )
            except mink.NoSolutionFound:
                break
            cfg.integrate_inplace(velocity, _DT)
            steps += 1
        q = cfg.data.qpos[self._qadr].copy()
        clipped = np.clip(q, self.lower, self.upper)
        if not np.array_equal(clipped, q):  # rounding at a limit; re-evaluate at the clipped q
            q = clipped
            cfg.update(self._qpos(q))
            perr, oerr = self._errors(target, target_rotation)
        converged = perr <= position_tolerance and (oerr is None or oerr <= orientation_tolerance)
        return Attempt(q, perr, oerr, converged, self.checker.in_collision(q), steps)

    def _errors(
        self, target: NDArray[np.float64], target_rotation: NDArray[np.float64] | None
    ) -> tuple[float, float | None]:
        data = self.configuration.data
        perr = float(np.linalg.norm(data.site_xpos[self._site] - target))
        if target_rotation is None:
            return perr, None
        return perr, rotation_angle(target_rotation, data.site_xmat[self._site].reshape(3, 3))

    def _random_start(self, rng: np.random.Generator) -> NDArray[np.float64]:
        q = rng.uniform(self.lower, self.upper)
        for _ in range(_RESTART_DRAWS - 1):
            if self.checker.is_free(q):
                break
            q = rng.uniform(self.lower, self.upper)
        return q

    def _qpos(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        qpos = self.model.qpos0.copy()
        qpos[self._qadr] = q
        return qpos

    def _check_configuration(self, q: ArrayLike, label: str) -> NDArray[np.float64]:
        arr = float_array(q, f"{label} configuration")
        if arr.shape != self.lower.shape:
            raise ArgumentError(
                f"{label} configuration must have shape {self.lower.shape}, got {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise ArgumentError(f"{label} configuration holds non-finite values: {arr.tolist()}")
        outside = np.flatnonzero((arr < self.lower - 1e-9) | (arr > self.upper + 1e-9))
        if outside.size:
            names = [self.world.robot.dof_names[i] for i in outside]
            raise ArgumentError(f"{label} configuration is outside the joint limits in {names}")
        return np.clip(arr, self.lower, self.upper)


def inverse_kinematics(
    world: World,
    position: ArrayLike,
    rotation: ArrayLike | None = None,
    *,
    margin: float = 0.0,
    initial: ArrayLike | None = None,
    rng: np.random.Generator | int | None = 0,
    max_attempts: int = MAX_ATTEMPTS,
    max_iterations: int = MAX_ITERATIONS,
    position_tolerance: float = POSITION_TOLERANCE,
    orientation_tolerance: float = ORIENTATION_TOLERANCE,
) -> IKSolution:
    """One IK solve in ``world``: :meth:`ArmIK.solve` on a fresh :class:`ArmIK`.

    Builds the solver each call (about 2 ms); keep an :class:`ArmIK` for repeated solves.

    Raises:
        IKError: No collision-free configuration reaches the target within tolerance.
        ModelError: The world's robot is not an arm.
        ValueError: A malformed target or option.
    """
    return ArmIK(world, margin=margin).solve(
        position,
        rotation,
        initial=initial,
        rng=rng,
        max_attempts=max_attempts,
        max_iterations=max_iterations,
        position_tolerance=position_tolerance,
        orientation_tolerance=orientation_tolerance,
    )
