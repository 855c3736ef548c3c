"""The built-in test environments: S1, S2, L1, L2, L3 (navigation) and M1, M2 (manipulation)."""

from __future__ import annotations

import functools
import json
from importlib import resources
from pathlib import Path

from sharp_mj.core.exceptions import MapError
from sharp_mj.core.maps import load_map
from sharp_mj.core.world import Scene, scene_from_map
from sharp_mj.tasks.registry import EnvironmentSpec, TaskDefinition

PLANAR_ROBOTS = ("point", "husky", "limo")
ARM_ROBOTS = ("fetch",)
NAVIGATION = {"s1": "small", "s2": "small", "l1": "large", "l2": "large", "l3": "large"}
MANIPULATION = ("m1", "m2")
TIME_LIMITS = {"small": 120.0, "large": 600.0, "manipulation": 30.0}  # [s]


def maps_dir() -> Path:
    """Folder of the shipped map files."""
    return Path(str(resources.files("sharp_mj.tasks").joinpath("maps")))


def map_scene(path: Path) -> Scene:
    """The scene of a ROS map file."""
    return scene_from_map(load_map(path))


def navigation_tasks(json_path: Path) -> tuple[TaskDefinition, ...]:
    """The fixed tasks stored beside a shipped map."""
    try:
        meta = json.loads(json_path.read_text())
        return tuple(
            TaskDefinition(start=tuple(t["start"]), goal=tuple(t["goal"])) for t in meta["tasks"]
        )
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MapError(f"{json_path}: cannot read the environment's tasks ({exc})") from None


def manipulation_tasks(name: str) -> tuple[TaskDefinition, ...]:
    from sharp_mj.environments import scenes

    return tuple(
        TaskDefinition(start=tuple(t.start), goal=tuple(t.goal), goal_position=tuple(t.goal_ee))
        for t in scenes.TASKS[name]
    )


def manipulation_scene(name: str) -> Scene:
    from sharp_mj.environments import scenes

    return scenes.scene(name)


def builtin_environments() -> list[EnvironmentSpec]:
    """Specs of the built-in environments (nothing is loaded until it is used)."""
    specs = []
    for name, size in NAVIGATION.items():
        yaml_path = maps_dir() / f"{name}.yaml"
        json_path = maps_dir() / f"{name}.json"
        specs.append(
            EnvironmentSpec(
                name=name,
                kind="navigation",
                robots=PLANAR_ROBOTS,
                scene_factory=functools.partial(map_scene, yaml_path),
                tasks_factory=functools.partial(navigation_tasks, json_path),
                time_limit=TIME_LIMITS[size],
                tags=("navigation", size, "test"),
                map_path=yaml_path,
            )
        )
    for name in MANIPULATION:
        specs.append(
            EnvironmentSpec(
                name=name,
                kind="manipulation",
                robots=ARM_ROBOTS,
                scene_factory=functools.partial(manipulation_scene, name),
                tasks_factory=functools.partial(manipulation_tasks, name),
                time_limit=TIME_LIMITS["manipulation"],
                tags=("manipulation", "test"),
            )
        )
    return specs
