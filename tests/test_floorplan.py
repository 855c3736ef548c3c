"""Floor plans, the training-map generator, the test environments and their shipped map files."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from sharp_mj.core.exceptions import MapError, TaskError, UnknownNameError
from sharp_mj.core.maps import load_map
from sharp_mj.environments import buildings
from sharp_mj.environments.buildings import NavTask, task_problems
from sharp_mj.environments.floorgen import (
    DOOR_WIDTHS,
    generate_floorplan,
    is_connected,
    training_floorplans,
)
from sharp_mj.environments.floorplan import (
    PASSAGE_RADIUS,
    WALL_THICKNESS,
    Door,
    FloorPlan,
    Rect,
    Room,
    cells_in,
    clearance_grid,
    rasterize,
    room_of,
)
from sharp_mj.environments.layout import Layout
from tests.tool_scripts import load_tool

N_TRAINING = 30
ENVS = buildings.ENVIRONMENT_NAMES
ROOT = Path(__file__).resolve().parent.parent


@cache
def training() -> tuple[FloorPlan, ...]:
    return tuple(training_floorplans(N_TRAINING, seed=0))


@cache
def grid_of(plan: FloorPlan) -> np.ndarray:
    return rasterize(plan).occupied


def all_plans() -> list[tuple[str, FloorPlan]]:
    return [(p.name, p) for p in training()] + [(n, buildings.building(n)) for n in ENVS]


# -- value types and rasterisation --------------------------------------------------------------
def test_rasterize_marks_cells_whose_centre_lies_in_a_rect_and_closes_the_boundary() -> None:
    plan = FloorPlan(
        "tiny",
        (5.0, 4.0),
        walls=(Rect(1.0, 0.0, 1.2, 4.0),),
        rooms=(Room("a", Rect(0.1, 0.1, 1.0, 3.9)), Room("b", Rect(1.2, 0.1, 4.9, 3.9))),
        doors=(),
        furniture=(Rect(3.0, 2.0, 3.5, 2.3),),
    )
    occ = rasterize(plan)
    assert occ.shape == (40, 50) and occ.resolution == pytest.approx(0.1)
    assert occ.occupied[5:35, 10:12].all() and not occ.occupied[5:35, 9].any()
    assert not occ.occupied[5:35, 12].any()
    assert occ.occupied[20:23, 30:35].all() and occ.occupied[20:23, 30:35].sum() == 15
    assert not occ.occupied[19, 30:35].any() and not occ.occupied[23, 30:35].any()
    assert occ.occupied[[0, -1], :].all() and occ.occupied[:, [0, -1]].all()
    assert room_of(plan, (0.5, 2.0)) == plan.room("a")
    assert room_of(plan, (3.0, 1.0)) == plan.room("b")
    assert room_of(plan, (1.1, 2.0)) is None


def test_bad_values_raise_domain_errors() -> None:
    with pytest.raises(MapError, match="positive width"):
        Rect(2.0, 0.0, 1.0, 1.0)
    with pytest.raises(MapError, match="axis"):
        Door((1.0, 1.0), 1.2, "z", ("a", "b"))  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="'a'"):
        FloorPlan(
            "p", (5.0, 5.0), (), (Room("a", Rect(0, 0, 1, 1)),), (Door((1, 1), 1, "x", ("a", "c")),)
        )
    with pytest.raises(UnknownNameError, match="'l1', 'l2', 'l3', 's1', 's2'"):
        buildings.building("s3")
    with pytest.raises(MapError, match="seed"):
        generate_floorplan(-1)
    with pytest.raises(MapError, match="size"):
        generate_floorplan(1, size=(3.0, 20.0))
    lay = Layout("p", (10.0, 10.0))
    lay.cell("a", 0.1, 0.1, 5.0, 9.9)
    with pytest.raises(MapError, match="overlap"):
        lay.cell("b", 4.0, 0.1, 9.9, 9.9)
    lay.cell("b", 5.0, 0.1, 9.9, 9.9)
    with pytest.raises(MapError, match="does not fit"):
        lay.door("a", "b", width=1.4, at=0.5)
    with pytest.raises(UnknownNameError):
        lay.door("a", "zz")


def test_layout_shares_walls_and_cuts_doors() -> None:
    lay = Layout("two", (10.0, 6.0))
    lay.cell("west", 0.1, 0.1, 5.0, 5.9)
    lay.cell("east", 5.0, 0.1, 9.9, 5.9)
    door = lay.door("west", "east", width=1.2, at=3.0)
    plan = lay.build()
    occ = rasterize(plan)
    assert door.axis == "y" and door.center == (5.0, 3.0)
    assert occ.occupied[5:55, 49:51][~((np.arange(5, 55) >= 24) & (np.arange(5, 55) < 36))].all()
    assert not occ.occupied[24:36, 49:51].any()
    assert plan.room("west").rect == Rect(0.2, 0.2, 4.9, 5.8)
    assert is_connected(plan)
    no_door = Layout("two", (10.0, 6.0))
    for name, cell in lay.cells.items():
        no_door.cell(name, *cell.as_list())
    assert not is_connected(no_door.build())


# -- the generator -------------------------------------------------------------------------------
def test_generator_is_deterministic_and_seeds_differ() -> None:
    a, b, c = generate_floorplan(7), generate_floorplan(7), generate_floorplan(8)
    assert a == b
    assert np.array_equal(grid_of(a), grid_of(b))
    assert a != c
    assert grid_of(a).shape != grid_of(c).shape or not np.array_equal(grid_of(a), grid_of(c))
    fixed = generate_floorplan(7, size=(14.0, 22.0))
    assert fixed.size == (14.0, 22.0) and grid_of(fixed).shape == (220, 140)


def test_training_plans_are_distinct_and_vary_in_size() -> None:
    plans = training()
    assert len(plans) == N_TRAINING
    assert len({rasterize(p).sha256() for p in plans}) == N_TRAINING
    sizes = {p.size for p in plans}
    assert len(sizes) >= 10
    assert min(min(s) for s in sizes) >= 10 and max(max(s) for s in sizes) <= 30
    assert any(w == h for w, h in sizes) and any(w != h for w, h in sizes)
    assert (
        sum(any(r.name.startswith("corridor") for r in p.rooms) for p in plans) >= N_TRAINING // 2
    )
    assert sum(len(p.furniture) for p in plans) >= N_TRAINING
    assert training_floorplans(2, seed=0) == list(plans[:2])


def test_generator_doors_suit_the_husky_and_close_loops() -> None:
    plans = training()
    widths = {d.width for p in plans for d in p.doors}
    assert widths <= set(DOOR_WIDTHS) and min(widths) >= 1.1 and max(widths) <= 1.6
    loops = [len(p.doors) - (len(p.rooms) - 1) for p in plans]
    assert all(n >= 0 for n in loops) and sum(n > 0 for n in loops) >= N_TRAINING // 2


@pytest.mark.parametrize("index", range(N_TRAINING), ids=lambda i: f"train{i}")
def test_training_plan_doors_are_openings_and_rooms_are_connected(index: int) -> None:
    _check_doors(training()[index])
    assert is_connected(training()[index])


# -- the test environments -----------------------------------------------------------------------
def _check_doors(plan: FloorPlan) -> None:
    occ = rasterize(plan)
    clearance = clearance_grid(occ)
    for door in plan.doors:
        hole = cells_in(door.opening(), occ.shape, occ.resolution)
        cells = occ.occupied[hole]
        assert cells.size >= 2 * round(door.width / occ.resolution) and not cells.any(), door
        sides = door.sides(WALL_THICKNESS / 2 + 0.15)
        assert not occ.is_occupied_at(np.array(sides)).any(), door
        names = {getattr(room_of(plan, xy), "name", None) for xy in sides}
        assert names == set(door.rooms), (door, names)
        assert clearance[tuple(occ.cell_of(np.array(door.center)))] >= PASSAGE_RADIUS, door


@pytest.mark.parametrize("name", ENVS)
def test_environment_doors_are_openings_and_rooms_are_connected(name: str) -> None:
    plan = buildings.building(name)
    _check_doors(plan)
    assert is_connected(plan)
    assert len(plan.rooms) >= (6 if name.startswith("s") else 30)
    assert plan.size == ((15.0, 15.0) if name.startswith("s") else (75.0, 75.0))


@pytest.mark.parametrize("name", ENVS)
def test_environment_tasks_follow_the_rules(name: str) -> None:
    buildings.validate_tasks(name)
    plan = buildings.building(name)
    assert len(buildings.TASKS[name]) == 5 and buildings.tasks(name) == buildings.TASKS[name]
    occ = rasterize(plan)
    clearance = clearance_grid(occ)
    for task in buildings.TASKS[name]:
        assert task.distance > (7.0 if name.startswith("s") else 35.0)
        for xy in (task.start[:2], task.goal[:2]):
            assert clearance[tuple(occ.cell_of(np.array(xy)))] >= 0.75
        assert room_of(plan, task.start[:2]) != room_of(plan, task.goal[:2])


def test_task_rules_reject_bad_tasks() -> None:
    plan = buildings.building("s1")
    good = buildings.TASKS["s1"][0]
    assert task_problems(plan, good) == []
    in_wall = NavTask((5.0, 3.0, 0.0), good.goal)
    assert any("clearance" in p for p in task_problems(plan, in_wall))
    same_room = NavTask((1.5, 2.2, 0.0), (4.0, 5.5, 0.0))
    assert any("different rooms" in p for p in task_problems(plan, same_room))
    assert any("apart" in p for p in task_problems(plan, NavTask((2.0, 3.5, 0), (7.5, 4.5, 0))))
    lay = Layout("sealed", (15.0, 15.0))
    lay.cell("a", 0.1, 0.1, 7.0, 14.9)
    lay.cell("b", 7.0, 0.1, 14.9, 14.9)
    lay.door("a", "b", width=0.8)  # too narrow for the disc
    sealed = lay.build()
    problems = task_problems(sealed, NavTask((2.0, 7.0, 0.0), (12.0, 7.0, 0.0)))
    assert problems == [f"start and goal are not connected for a {PASSAGE_RADIUS} m disc"]
    with pytest.raises(TaskError, match="three finite numbers"):
        NavTask((1.0, 2.0), (3.0, 4.0, 0.0))  # type: ignore[arg-type]


def test_test_environments_are_not_training_maps_and_differ_from_each_other() -> None:
    train = [grid_of(p) for p in training()]
    train += [grid_of(generate_floorplan(s, size=(15.0, 15.0))) for s in range(10)]
    for name in ENVS:
        grid = grid_of(buildings.building(name))
        assert not any(g.shape == grid.shape and np.array_equal(g, grid) for g in train), name
    large = [grid_of(buildings.building(n)) for n in ("l1", "l2", "l3")]
    for i in range(3):
        for j in range(i + 1, 3):
            assert (large[i] != large[j]).mean() > 0.1


def test_environment_mapping() -> None:
    assert list(buildings.ENVIRONMENTS) == ["s1", "s2", "l1", "l2", "l3"]
    assert buildings.ENVIRONMENTS["l2"] is buildings.building("l2")
    assert "s1" in buildings.ENVIRONMENTS and "m1" not in buildings.ENVIRONMENTS
    with pytest.raises(UnknownNameError):
        buildings.tasks("m1")


# -- shipped files -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ENVS)
def test_shipped_maps_equal_regenerated_ones(name: str, tmp_path: Path) -> None:
    shipped_dir = buildings.shipped_maps_dir()
    assert shipped_dir.resolve() == (ROOT / "tasks" / "maps").resolve()
    shipped = load_map(shipped_dir / f"{name}.yaml")
    buildings.write_environment(name, tmp_path)
    fresh = load_map(tmp_path / f"{name}.yaml")
    assert np.array_equal(shipped.occupied, fresh.occupied)
    assert np.array_equal(shipped.occupied, grid_of(buildings.building(name)))
    assert shipped.resolution == pytest.approx(0.1) and shipped.origin == (0.0, 0.0)
    record = json.loads((shipped_dir / f"{name}.json").read_text())
    assert record == json.loads((tmp_path / f"{name}.json").read_text())
    assert record["tasks"] == [
        {"start": list(t.start), "goal": list(t.goal)} for t in buildings.TASKS[name]
    ]
    assert len(record["doors"]) == len(buildings.building(name).doors)


def test_make_maps_check_detects_a_difference(tmp_path: Path) -> None:
    make_maps = load_tool("make_maps")
    assert make_maps.main(["--check", "--env", "s1"]) == 0
    assert make_maps.main(["--out", str(tmp_path), "--env", "s1"]) == 0
    record = json.loads((tmp_path / "s1.json").read_text())
    record["tasks"][0]["goal"][0] += 0.5
    (tmp_path / "s1.json").write_text(json.dumps(record))
    assert make_maps.main(["--check", "--out", str(tmp_path), "--env", "s1"]) == 1
