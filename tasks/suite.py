"""``load()``: the one entry point that builds an environment, like ``dm_control.suite.load``."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import TaskError
from sharp_mj.core.noise import ControlNoise, noise_model
from sharp_mj.core.robot import Robot
from sharp_mj.core.world import World, build_world
from sharp_mj.robots_xml import get_robot
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.physics import RobotPhysics
from sharp_mj.tasks.reach import (
    ARM_GOAL_TOLERANCE,
    GOAL_TOLERANCE,
    Goal,
    ReachTask,
    StartJitter,
    validate_configuration,
)
from sharp_mj.tasks.registry import EnvironmentSpec, TaskDefinition

TASK_KWARGS = (
    "task_id",
    "start",
    "goal",
    "noise",
    "noise_model",
    "seed",
    "goal_tolerance",
    "yaw_tolerance",
    "start_jitter",
    "time_limit",
)
ENVIRONMENT_KWARGS = ("flat_observation", "time_limit")
PLANAR_JITTER = (0.1, 0.1, 0.1)  # [m, m, rad] half-widths of the start perturbation
ARM_JITTER = 0.02  # [rad or m] per joint


def _check_keys(given: Mapping[str, Any], allowed: Sequence[str], what: str) -> None:
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise TaskError(
            f"unknown {what} {', '.join(map(repr, unknown))}; valid: {', '.join(allowed)}"
        )


def configuration_from(robot: Robot, values: Sequence[float], what: str) -> np.ndarray:
    """A task's pose as ``robot``'s configuration (a planar robot without yaw drops it)."""
    try:
        q = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise TaskError(f"{what} must be a sequence of numbers, got {values!r}") from None
    if q.ndim != 1:
        raise TaskError(f"{what} must be a flat sequence of numbers, got shape {q.shape}")
    if robot.kind == "planar" and q.size in (2, 3):
        if robot.dim == 2:
            q = q[:2]
        elif q.size == 2:
            q = np.append(q, 0.0)
    if q.shape != (robot.dim,):
        raise TaskError(
            f"{what} for robot {robot.name!r} needs {robot.dim} values "
            f"({', '.join(robot.dof_names)}), got {q.size}"
        )
    return q


def _goal_position(world: World, robot: Robot, q: np.ndarray) -> tuple[float, ...]:
    if robot.kind == "planar":
        return (float(q[0]), float(q[1]))
    model = world.model
    data = mujoco.MjData(model)
    binding = robot.bind(model)
    binding.set_configuration(data, q)
    mujoco.mj_kinematics(model, data)
    return tuple(float(v) for v in binding.end_effector_position(data))


def _number(kwargs: Mapping[str, Any], key: str, default: float, *, minimum: float = 0.0) -> float:
    value = kwargs.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TaskError(f"{key} must be a finite number, got {value!r}")
    if value < minimum:
        raise TaskError(f"{key} must be >= {minimum}, got {value}")
    return float(value)


def _task_definition(spec: EnvironmentSpec, kwargs: Mapping[str, Any]) -> TaskDefinition | None:
    if "task_id" not in kwargs:
        return None
    task_id = kwargs["task_id"]
    tasks = spec.tasks()
    if isinstance(task_id, bool) or not isinstance(task_id, int) or not 0 <= task_id < len(tasks):
        choices = ", ".join(str(i) for i in range(len(tasks))) or "none: give start and goal"
        raise TaskError(f"environment {spec.name!r} has no task {task_id!r}; task ids: {choices}")
    return tasks[task_id]


def build_environment(
    robot: Robot,
    spec: EnvironmentSpec,
    *,
    task_kwargs: Mapping[str, Any] | None = None,
    environment_kwargs: Mapping[str, Any] | None = None,
) -> SharpEnvironment:
    """Build the environment of ``robot`` in ``spec`` (see :func:`sharp_mj.tasks.load`)."""
    kwargs = dict(task_kwargs or {})
    env_kwargs = dict(environment_kwargs or {})
    _check_keys(kwargs, TASK_KWARGS, "task_kwargs")
    _check_keys(env_kwargs, ENVIRONMENT_KWARGS, "environment_kwargs")
    if robot.name not in spec.robots:
        raise TaskError(
            f"robot {robot.name!r} cannot use environment {spec.name!r}; "
            f"robots for it: {', '.join(spec.robots)}"
        )
    if "task_id" in kwargs and ("start" in kwargs or "goal" in kwargs):
        raise TaskError("give either task_id or start and goal, not both")
    definition = _task_definition(spec, kwargs)
    if definition is None:
        if "start" not in kwargs or "goal" not in kwargs:
            n = len(spec.tasks())
            hint = f"task_id in 0..{n - 1}, or " if n else ""
            raise TaskError(f"environment {spec.name!r} needs {hint}start and goal in task_kwargs")
        definition = TaskDefinition(tuple(kwargs["start"]), tuple(kwargs["goal"]))
        task_id = None
    else:
        task_id = kwargs["task_id"]

    world = build_world(robot, spec.scene())
    checker = CollisionChecker(world)
    start = configuration_from(robot, definition.start, "start")
    goal_q = configuration_from(robot, definition.goal, "goal")
    where = f"environment {spec.name!r}" + (f" task {task_id}" if task_id is not None else "")
    validate_configuration(checker, robot.normalize(start), f"{where}: start")
    validate_configuration(checker, robot.normalize(goal_q), f"{where}: goal")

    arm = robot.kind == "arm"
    tolerance = _number(kwargs, "goal_tolerance", ARM_GOAL_TOLERANCE if arm else GOAL_TOLERANCE)
    yaw_tol = kwargs.get("yaw_tolerance")
    if yaw_tol is not None:
        if "yaw" not in robot.dof_names:
            raise TaskError(f"robot {robot.name!r} has no yaw DOF; drop yaw_tolerance")
        yaw_tol = _number(kwargs, "yaw_tolerance", 0.0)
    position = definition.goal_position or _goal_position(world, robot, goal_q)
    goal = Goal(tuple(goal_q.tolist()), tuple(position), tolerance, yaw_tol)

    delta = _number(kwargs, "noise", robot.default_noise)
    model_name = kwargs.get("noise_model", "truncated_gaussian")
    noise = ControlNoise(delta, robot.step_bound, noise_model(model_name))

    seed = kwargs.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise TaskError(f"seed must be a non-negative int, got {seed!r}")
    jitter_scale = _number(kwargs, "start_jitter", 1.0) if "start_jitter" in kwargs else 1.0
    jitter = None
    if jitter_scale > 0:
        base = np.full(robot.dim, ARM_JITTER) if arm else np.asarray(PLANAR_JITTER[: robot.dim])
        jitter = StartJitter(tuple((jitter_scale * base).tolist()))

    task = ReachTask(checker=checker, start=start, goal=goal, noise=noise, seed=seed, jitter=jitter)
    physics = RobotPhysics.from_world(world)
    time_limit = _number(env_kwargs, "time_limit", _number(kwargs, "time_limit", spec.time_limit))
    if time_limit <= 0:
        raise TaskError(f"time_limit must be positive, got {time_limit}")
    description = {"robot": robot.name, "env": spec.name, "task_kwargs": _jsonable(kwargs)}
    return SharpEnvironment(
        physics,
        task,
        description=description,
        time_limit=time_limit,
        n_sub_steps=robot.n_sub_steps,
        flat_observation=bool(env_kwargs.get("flat_observation", False)),
    )


def _jsonable(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in kwargs.items():
        if isinstance(value, np.ndarray | tuple | list):
            out[key] = [float(v) for v in np.asarray(value, dtype=float).ravel()]
        elif isinstance(value, np.generic):
            out[key] = value.item()
        else:
            out[key] = value
    return out


def user_map_environment(path: Path, robots: Sequence[str]) -> EnvironmentSpec:
    """An environment for a user's own ROS map file (tasks come from ``task_kwargs``)."""
    from sharp_mj.core.maps import load_map
    from sharp_mj.core.world import scene_from_map

    occ = load_map(path)  # fail early with a clear message
    scene = scene_from_map(occ)
    return EnvironmentSpec(
        name=str(path),
        kind="navigation",
        robots=tuple(robots),
        scene_factory=lambda: scene,
        tasks_factory=tuple,
        time_limit=max(120.0, 4.0 * sum(occ.size)),
        tags=("navigation", "user"),
        map_path=path,
    )


def robot_by_name(name: str) -> Robot:
    return get_robot(name)
