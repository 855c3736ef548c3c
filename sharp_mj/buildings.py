"""The five navigation test environments S1, S2 (15 x 15 m), L1, L2, L3 (75 x 75 m) and their tasks.

:func:`building` gives an environment's :class:`~sharp_mj.floorplan.FloorPlan` (layouts in
:mod:`sharp_mj.building_plans`, written by hand, not by the training generator), :data:`TASKS`
its five fixed tasks (:class:`NavTask`), :func:`validate_tasks` checks the tasks' rules and
:func:`write_environment` writes the ROS ``map_server`` files shipped in ``tasks/maps``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sharp_mj.building_plans import PLAN_BUILDERS
from sharp_mj.exceptions import TaskError, UnknownNameError
from sharp_mj.floorplan import (
    PASSAGE_RADIUS,
    RESOLUTION,
    FloorPlan,
    clearance_grid,
    disc_components,
    rasterize,
    room_of,
)
from sharp_mj.maps import OccupancyMap, load_map, save_map

# [m], least clearance of a start or goal: the Husky's circumscribed radius (~0.6 m) plus margin.
START_CLEARANCE = 0.75
MIN_TASK_DISTANCE = {"small": 7.0, "large": 35.0}  # [m], start to goal, 15 m and 75 m maps


@dataclass(frozen=True)
class NavTask:
    """A navigation task: start and goal configurations ``(x [m], y [m], yaw [rad])``."""

    start: tuple[float, float, float]
    goal: tuple[float, float, float]

    def __post_init__(self) -> None:
        for label in ("start", "goal"):
            value = getattr(self, label)
            if len(value) != 3 or not all(math.isfinite(float(v)) for v in value):
                raise TaskError(f"{label} must be three finite numbers (x, y, yaw), got {value!r}")
            object.__setattr__(self, label, tuple(float(v) for v in value))

    @property
    def distance(self) -> float:
        """Straight-line distance from start to goal [m]."""
        return math.dist(self.start[:2], self.goal[:2])


ENVIRONMENT_NAMES: tuple[str, ...] = tuple(PLAN_BUILDERS)
"""Names of the test environments."""


@cache
def building(name: str) -> FloorPlan:
    """The floor plan of the test environment ``name`` (one of :data:`ENVIRONMENT_NAMES`)."""
    if name not in PLAN_BUILDERS:
        raise UnknownNameError("environment", name, ENVIRONMENT_NAMES)
    return PLAN_BUILDERS[name]()


class _Environments(Mapping[str, FloorPlan]):
    """Read-only mapping from environment name to floor plan, built on first access."""

    def __getitem__(self, name: str) -> FloorPlan:
        return building(name)

    def __iter__(self) -> Iterator[str]:
        return iter(ENVIRONMENT_NAMES)

    def __contains__(self, name: object) -> bool:
        return name in ENVIRONMENT_NAMES

    def __len__(self) -> int:
        return len(ENVIRONMENT_NAMES)


ENVIRONMENTS: Mapping[str, FloorPlan] = _Environments()
"""The test environments' floor plans by name (``ENVIRONMENTS["l1"]`` is ``building("l1")``)."""


def tasks(name: str) -> tuple[NavTask, ...]:
    """The five fixed tasks of environment ``name``."""
    if name not in TASKS:
        raise UnknownNameError("environment", name, ENVIRONMENT_NAMES)
    return TASKS[name]


# Start and goal of each task: a point with clearance >= 1 m drawn in each of two rooms (fixed
# seed), far apart; start yaw faces the goal. Checked by validate_tasks.
TASKS: dict[str, tuple[NavTask, ...]] = {
    "s1": (
        NavTask((2.45, 11.15, -0.68), (11.25, 4.05, 0.48)),  # office_nw -> office_se, 11.3 m
        NavTask((1.45, 2.15, 0.19), (11.25, 4.05, -0.53)),  # office_sw -> office_se, 10.0 m
        NavTask((1.45, 2.15, 1.46), (2.45, 11.15, -3.13)),  # office_sw -> office_nw, 9.1 m
        NavTask((5.35, 13.45, -1.37), (7.25, 4.05, 1.85)),  # meeting -> lab, 9.6 m
        NavTask((5.35, 13.45, -0.7), (12.05, 7.75, 0.12)),  # meeting -> corridor, 8.8 m
    ),
    "s2": (
        NavTask((4.05, 12.25, -1.71), (2.65, 1.95, -2.29)),  # room_w2 -> room_w0, 10.4 m
        NavTask((8.25, 2.55, 1.98), (4.05, 12.25, 0.73)),  # hall -> room_w2, 10.6 m
        NavTask((5.85, 12.35, -1.33), (8.25, 2.55, -0.61)),  # corridor -> hall, 10.1 m
        NavTask((13.15, 9.85, -2.5), (2.65, 1.95, 1.67)),  # store -> room_w0, 13.1 m
        NavTask((1.75, 7.85, 0.17), (13.15, 9.85, -2.72)),  # room_w1 -> store, 11.6 m
    ),
    "l1": (
        NavTask((28.75, 3.55, 1.87), (13.05, 54.65, 2.92)),  # south0_e_0 -> north0_e_2, 53.5 m
        NavTask((61.45, 61.75, -2.81), (16.15, 46.15, -2.95)),  # north2_w_3 -> north0_e_1, 47.9 m
        NavTask((2.75, 48.35, -1.04), (28.75, 3.55, -2.38)),  # north0_w_1 -> south0_e_0, 51.8 m
        NavTask((18.95, 26.75, 0.28), (70.65, 41.45, -0.21)),  # south0_w_3 -> north2_e_0, 53.7 m
        NavTask((71.05, 16.45, 2.54), (32.25, 43.25, -1.84)),  # lab_back -> north1_w_0, 47.2 m
    ),
    "l2": (
        NavTask((69.25, 35.05, 3.1), (17.35, 37.15, 2.48)),  # outer_e_2 -> inner_w_1, 51.9 m
        NavTask((5.45, 25.25, -0.46), (49.45, 3.45, 2.38)),  # outer_w_1 -> outer_s_4, 49.1 m
        NavTask((44.05, 7.75, 2.58), (7.55, 30.95, -1.85)),  # outer_s_3 -> outer_w_2, 43.2 m
        NavTask((49.45, 3.45, 1.45), (58.05, 71.65, 0.32)),  # outer_s_4 -> outer_n_5, 68.7 m
        NavTask((72.35, 8.55, 1.56), (72.95, 51.05, -1.49)),  # corner_se -> outer_e_4, 42.5 m
    ),
    "l3": (
        NavTask((64.15, 62.95, -2.67), (15.15, 37.75, 1.74)),  # warehouse -> bridge_ac, 55.1 m
        NavTask((60.15, 21.15, 3.14), (12.75, 21.35, 2.8)),  # gallery_2_4 -> gallery_2_0, 47.4 m
        NavTask((14.05, 12.75, -0.03), (55.45, 11.45, 3.1)),  # gallery_1_0 -> gallery_1_4, 41.4 m
        NavTask((46.65, 1.95, 2.11), (9.05, 64.85, -0.09)),  # gallery_0_3 -> office_n_1, 73.3 m
        NavTask((14.05, 12.75, 1.73), (4.75, 69.15, -2.27)),  # gallery_1_0 -> office_n_0, 57.2 m
    ),
}


def task_problems(
    plan: FloorPlan, task: NavTask, *, occ_map: OccupancyMap | None = None
) -> list[str]:
    """What is wrong with ``task`` in ``plan`` (empty if nothing).

    A task must start and end in different rooms, further apart than
    :data:`MIN_TASK_DISTANCE`, each with clearance of at least :data:`START_CLEARANCE`, and be
    joined through free space for a disc of :data:`~sharp_mj.floorplan.PASSAGE_RADIUS`.
    """
    occ_map = occ_map if occ_map is not None else rasterize(plan)
    clearance = clearance_grid(occ_map)
    labels, _ = disc_components(occ_map, PASSAGE_RADIUS)
    problems = []
    ends = {"start": task.start[:2], "goal": task.goal[:2]}
    cells = {}
    for label, xy in ends.items():
        if not bool(occ_map.contains(np.asarray(xy))):
            problems.append(f"{label} {xy} lies outside the map")
            continue
        cells[label] = tuple(occ_map.cell_of(np.asarray(xy)))
        if clearance[cells[label]] < START_CLEARANCE:
            problems.append(
                f"{label} {xy} has clearance {clearance[cells[label]]:.2f} m < {START_CLEARANCE} m"
            )
    rooms = [room_of(plan, xy) for xy in ends.values()]
    if rooms[0] is None or rooms[1] is None or rooms[0] == rooms[1]:
        names = [r.name if r else None for r in rooms]
        problems.append(f"start and goal must lie in two different rooms, got {names}")
    limit = MIN_TASK_DISTANCE["small" if max(plan.size) <= 20 else "large"]
    if task.distance <= limit:
        problems.append(f"start and goal are {task.distance:.1f} m apart, need more than {limit} m")
    if len(cells) == 2 and (
        labels[cells["start"]] == 0 or labels[cells["start"]] != labels[cells["goal"]]
    ):
        problems.append(f"start and goal are not connected for a {PASSAGE_RADIUS} m disc")
    return problems


def validate_tasks(name: str) -> None:
    """Raise :class:`TaskError` listing every problem of the tasks of environment ``name``."""
    plan, occ_map = building(name), rasterize(building(name))
    problems = [
        f"{name} task {i}: {problem}"
        for i, task in enumerate(tasks(name))
        for problem in task_problems(plan, task, occ_map=occ_map)
    ]
    if len(tasks(name)) != 5:
        problems.append(f"{name} has {len(tasks(name))} tasks, expected 5")
    if problems:
        raise TaskError("; ".join(problems))


def environment_record(name: str) -> dict[str, Any]:
    """Rooms, doors, furniture, tasks and size of environment ``name`` as JSON-ready data."""
    plan = building(name)
    return {
        "name": name,
        "size": list(plan.size),
        "resolution": RESOLUTION,
        "map": f"{name}.yaml",
        "rooms": [{"name": r.name, "rect": r.rect.as_list()} for r in plan.rooms],
        "doors": [
            {"center": list(d.center), "width": d.width, "axis": d.axis, "rooms": list(d.rooms)}
            for d in plan.doors
        ],
        "furniture": [f.as_list() for f in plan.furniture],
        "tasks": [
            {"start": [round(v, 3) for v in t.start], "goal": [round(v, 3) for v in t.goal]}
            for t in tasks(name)
        ],
    }


def dumps_record(record: dict[str, Any]) -> str:
    """JSON text of a record: one top-level key per line, one list item per line, keys in order."""
    lines = []
    for key, value in record.items():
        if isinstance(value, list) and value and isinstance(value[0], dict | list):
            items = ",\n".join(f"  {json.dumps(item)}" for item in value)
            lines.append(f" {json.dumps(key)}: [\n{items}\n ]")
        else:
            lines.append(f" {json.dumps(key)}: {json.dumps(value)}")
    return "{\n" + ",\n".join(lines) + "\n}\n"


def write_environment(name: str, directory: str | Path) -> tuple[Path, Path, Path]:
    """Write ``<name>.yaml``, ``<name>.png`` (ROS ``map_server``) and ``<name>.json``."""
    directory = Path(directory)
    yaml_path = save_map(rasterize(building(name)), directory / f"{name}.yaml", image_format="png")
    json_path = directory / f"{name}.json"
    json_path.write_text(dumps_record(environment_record(name)))
    return yaml_path, yaml_path.with_suffix(".png"), json_path


def shipped_maps_dir() -> Path:
    """Folder of the map files shipped with the package (``tasks/maps``)."""
    return Path(str(resources.files("sharp_mj.tasks").joinpath("maps")))


def shipped_map(name: str) -> OccupancyMap:
    """The shipped occupancy map of environment ``name``."""
    if name not in PLAN_BUILDERS:
        raise UnknownNameError("environment", name, ENVIRONMENT_NAMES)
    return load_map(shipped_maps_dir() / f"{name}.yaml")
