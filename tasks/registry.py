"""Environment definitions and the registry that holds them.

An :class:`EnvironmentSpec` names an environment, says which robots can use it, how to build its
scene, and which fixed test tasks it has. The registry is explicit: built-in environments are
registered by :func:`sharp_mj.tasks.builtin_environments`, a user's by
:func:`sharp_mj.tasks.register_environment` or a ``sharp_mj.plugins`` entry point.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from sharp_mj.core.exceptions import DuplicateNameError, UnknownNameError
from sharp_mj.core.world import Scene

EnvironmentKind = Literal["navigation", "manipulation"]


@dataclass(frozen=True)
class TaskDefinition:
    """One fixed test task.

    Attributes:
        start: Start configuration: ``(x, y, yaw)`` for navigation (robots without a yaw DOF use
            ``(x, y)``), the joint configuration for an arm.
        goal: Goal configuration, in the same form.
        goal_position: For an arm, the goal end-effector position ``(x, y, z)`` in [m].
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    goal_position: tuple[float, ...] | None = None


@dataclass(frozen=True, eq=False)
class EnvironmentSpec:
    """An environment: a scene, its test tasks, and the robots that can use it.

    Attributes:
        name: Registry name (lower case).
        kind: ``"navigation"`` (planar robots on an occupancy map) or ``"manipulation"``.
        robots: Names of the robots that can use it.
        scene_factory: Builds the scene (called once, then cached).
        tasks_factory: Gives the fixed test tasks (called once, then cached).
        time_limit: Episode time limit in [s].
        tags: Labels for :meth:`EnvironmentRegistry.tagged`.
        map_path: The ROS map YAML file, for map-based environments.
    """

    name: str
    kind: EnvironmentKind
    robots: tuple[str, ...]
    scene_factory: Callable[[], Scene] = field(repr=False)
    tasks_factory: Callable[[], tuple[TaskDefinition, ...]] = field(repr=False)
    time_limit: float = 120.0
    tags: tuple[str, ...] = ()
    map_path: Path | None = None

    def scene(self) -> Scene:
        return _cached_scene(self)

    def tasks(self) -> tuple[TaskDefinition, ...]:
        return _cached_tasks(self)


@functools.cache
def _cached_scene(spec: EnvironmentSpec) -> Scene:
    return spec.scene_factory()


@functools.cache
def _cached_tasks(spec: EnvironmentSpec) -> tuple[TaskDefinition, ...]:
    return tuple(spec.tasks_factory())


class EnvironmentRegistry(Mapping[str, EnvironmentSpec]):
    """Name -> :class:`EnvironmentSpec`, with tags; rejects duplicate names."""

    def __init__(self) -> None:
        self._specs: dict[str, EnvironmentSpec] = {}

    def register(self, spec: EnvironmentSpec, *, replace: bool = False) -> EnvironmentSpec:
        key = spec.name.lower()
        if key in self._specs and not replace:
            raise DuplicateNameError(f"an environment named {key!r} is registered already")
        self._specs[key] = spec
        return spec

    def __getitem__(self, name: str) -> EnvironmentSpec:
        try:
            return self._specs[name.lower()]
        except (KeyError, AttributeError):
            raise UnknownNameError("environment", name, self._specs) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)

    def tagged(self, *tags: str) -> tuple[str, ...]:
        """Names of the environments carrying every tag in ``tags``."""
        return tuple(n for n, s in self._specs.items() if set(tags) <= set(s.tags))
