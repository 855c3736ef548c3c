"""The dm_control task suite of sharp-mj.

``load(robot, env, task_kwargs=..., environment_kwargs=...)`` mirrors ``dm_control.suite.load``::

    from sharp_mj import tasks
    env = tasks.load("husky", "s1", task_kwargs={"task_id": 3, "noise": 0.5, "seed": 7})

``env`` may also be the path of a ROS map YAML file, with ``start`` and ``goal`` in ``task_kwargs``.
:data:`ALL_TASKS` lists the built-in ``(robot, environment)`` pairs; :func:`all_tasks` adds those of
registered plugins. Unknown names raise :class:`ValueError` listing the choices.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sharp_mj.robots_xml import get_robot, register_robot, robot_names
from sharp_mj.tasks.builtin import builtin_environments
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.physics import RobotPhysics
from sharp_mj.tasks.plugins import PluginError, load_plugins
from sharp_mj.tasks.reach import Goal, ReachTask, Status
from sharp_mj.tasks.registry import EnvironmentRegistry, EnvironmentSpec, TaskDefinition
from sharp_mj.tasks.suite import build_environment, user_map_environment

ENVIRONMENTS = EnvironmentRegistry()
for _spec in builtin_environments():
    ENVIRONMENTS.register(_spec)
del _spec

ALL_TASKS: tuple[tuple[str, str], ...] = tuple(
    (robot, name) for name, spec in ENVIRONMENTS.items() for robot in spec.robots
)
"""Built-in ``(robot, environment)`` pairs."""


def register_environment(spec: EnvironmentSpec, *, replace: bool = False) -> EnvironmentSpec:
    """Add an environment to the suite (see :class:`EnvironmentSpec`)."""
    return ENVIRONMENTS.register(spec, replace=replace)


def all_tasks() -> tuple[tuple[str, str], ...]:
    """Every ``(robot, environment)`` pair, plugins included."""
    load_plugins()
    available = set(robot_names())
    return tuple(
        (robot, name)
        for name, spec in ENVIRONMENTS.items()
        for robot in spec.robots
        if robot in available
    )


def environment_spec(env: str | Path, *, robot: str | None = None) -> EnvironmentSpec:
    """The spec of a registered environment, or of a user's map file (``*.yaml``)."""
    load_plugins()
    text = str(env)
    if text.endswith((".yaml", ".yml")) or Path(text).suffix in (".yaml", ".yml"):
        robots = (robot,) if robot else tuple(r for r in robot_names() if r != "fetch")
        return user_map_environment(Path(text), robots)
    return ENVIRONMENTS[text]


def load(
    robot: str,
    env: str | Path,
    *,
    task_kwargs: Mapping[str, Any] | None = None,
    environment_kwargs: Mapping[str, Any] | None = None,
) -> SharpEnvironment:
    """Build a :class:`SharpEnvironment` of ``robot`` in ``env``.

    Args:
        robot: Robot name (see :func:`sharp_mj.robots_xml.robot_names`).
        env: Environment name (``"s1"``, ``"m2"``...) or the path of a ROS map YAML file.
        task_kwargs: ``task_id`` (built-in tasks) or ``start`` and ``goal``; ``noise`` (radius
            delta as a fraction of the step bound), ``noise_model`` (``"truncated_gaussian"`` or
            ``"uniform_ball"``), ``seed`` (root seed), ``goal_tolerance`` [m], ``yaw_tolerance``
            [rad], ``start_jitter`` (scale of the start perturbation, 0 for none),
            ``time_limit`` [s].
        environment_kwargs: ``flat_observation``, ``time_limit`` [s].

    Raises:
        UnknownNameError: for an unknown robot or environment (lists the choices).
        TaskError: for bad task arguments, or a start or goal in collision or off the map.
        MapError: for a missing or malformed map file.
    """
    load_plugins()
    robot_obj = get_robot(robot)
    spec = environment_spec(env, robot=robot)
    return build_environment(
        robot_obj, spec, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs
    )


__all__ = [
    "ALL_TASKS",
    "ENVIRONMENTS",
    "EnvironmentRegistry",
    "EnvironmentSpec",
    "Goal",
    "PluginError",
    "ReachTask",
    "RobotPhysics",
    "SharpEnvironment",
    "Status",
    "TaskDefinition",
    "all_tasks",
    "environment_spec",
    "get_robot",
    "load",
    "load_plugins",
    "register_environment",
    "register_robot",
]
