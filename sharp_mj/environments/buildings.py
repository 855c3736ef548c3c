"""The five navigation test environments S1, S2 (15 x 15 m), L1, L2, L3 (75 x 75 m) and their tasks.

:func:`building` gives an environment's :class:`~sharp_mj.environments.floorplan.FloorPlan` (layouts in
:mod:`sharp_mj.environments.building_plans`, written by hand, not by the training generator), :data:`TASKS`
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

from sharp_mj.core.exceptions import TaskError, UnknownNameError
from sharp_mj.core.maps import OccupancyMap, load_map, save_map
from sharp_mj.environments.building_plans import PLAN_BUILDERS
from sharp_mj.environments.floorplan import (
    PASSAGE_RADIUS,
    RESOLUTION,
    FloorPlan,
    clearance_grid,
    disc_components,
    rasterize,
    room_of,
)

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
        NavTask((1.35, 13.45, -0.67), (12.75, 4.35, -0.33)),  # office_nw -> office_se, 14.6 m
        NavTask((12.25, 7.75, -2.67), (2.15, 2.55, -0.85)),  # corridor -> office_sw, 11.4 m
        NavTask((13.05, 10.05, 2.98), (2.85, 11.75, -1.91)),  # office_ne -> office_nw, 10.3 m
        NavTask((13.45, 11.25, -1.8), (11.55, 3.25, 0.6)),  # office_ne -> office_se, 8.2 m
        NavTask((5.95, 13.75, -1.5), (6.65, 4.05, -0.41)),  # meeting -> lab, 9.7 m
    ),
    "s2": (
        NavTask((3.45, 1.65, 1.1), (9.05, 12.55, -2.56)),  # room_w0 -> office_n, 12.3 m
        NavTask((3.65, 12.35, -0.05), (12.15, 11.95, -3.06)),  # room_w2 -> store, 8.5 m
        NavTask((1.25, 2.65, 1.32), (3.35, 10.95, 0.66)),  # room_w0 -> room_w2, 8.6 m
        NavTask((1.55, 7.15, 0.38), (9.35, 10.25, -0.05)),  # room_w1 -> office_n, 8.4 m
        NavTask((10.45, 1.35, 1.97), (6.15, 11.55, 0.64)),  # hall -> corridor, 11.1 m
    ),
    "l1": (
        NavTask((6.35, 41.05, -0.73), (45.35, 5.95, -0.61)),  # north0_w_0 -> south1_w_0, 52.5 m
        NavTask((1.65, 72.45, -1.26), (17.35, 23.05, 1.67)),  # north0_w_5 -> south0_w_3, 51.8 m
        NavTask((22.05, 28.05, 1.85), (9.85, 71.35, -2.72)),  # south0 -> north0, 45.0 m
        NavTask((62.65, 37.55, 2.69), (1.85, 66.85, 0.67)),  # spine -> north0_w_4, 67.5 m
        NavTask((68.55, 43.15, -2.94), (17.95, 32.95, 2.24)),  # north2_e_0 -> south0_w_4, 51.6 m
    ),
    "l2": (
        NavTask((57.95, 15.55, 1.9), (40.35, 66.35, 2.45)),  # inner_s_4 -> outer_n_3, 53.8 m
        NavTask((57.75, 35.55, -2.76), (3.45, 13.45, -1.79)),  # inner_e_1 -> outer_w_0, 58.6 m
        NavTask((15.25, 52.65, 0.31), (70.65, 70.35, 0.94)),  # inner_w_2 -> corner_ne, 58.2 m
        NavTask((48.65, 71.85, -2.31), (11.35, 30.55, 1.37)),  # outer_n_4 -> ring_w, 55.7 m
        NavTask((15.15, 63.75, -0.29), (63.55, 49.55, 2.15)),  # ring_n -> ring_e, 50.4 m
    ),
    "l3": (
        NavTask((14.05, 49.95, -0.65), (73.65, 4.85, -2.68)),  # office_s_2 -> gallery_0_5, 74.7 m
        NavTask((65.35, 7.15, 2.73), (15.15, 29.05, 2.22)),  # gallery_0_5 -> bridge_ac, 54.8 m
        NavTask((55.15, 37.95, -2.42), (15.85, 3.45, -2.09)),  # bridge_bc -> gallery_0_0, 52.3 m
        NavTask((27.25, 5.95, 0.85), (63.85, 47.35, 1.96)),  # gallery_0_1 -> depot_2, 55.3 m
        NavTask((19.65, 17.95, 0.12), (66.15, 23.55, -1.28)),  # gallery_2_0 -> gallery_2_5, 46.8 m
    ),
}


def task_problems(
    plan: FloorPlan, task: NavTask, *, occ_map: OccupancyMap | None = None
) -> list[str]:
    """What is wrong with ``task`` in ``plan`` (empty if nothing).

    A task must start and end in different rooms, further apart than
    :data:`MIN_TASK_DISTANCE`, each with clearance of at least :data:`START_CLEARANCE`, and be
    joined through free space for a disc of :data:`~sharp_mj.environments.floorplan.PASSAGE_RADIUS`.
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
