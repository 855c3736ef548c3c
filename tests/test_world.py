"""World builder: rectangle merging, the compiled model, and the MuJoCo collision function."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.world import Scene, build_world, merge_rectangles, scene_from_map
from sharp_mj.environments.buildings import shipped_map
from sharp_mj.robots_xml import get_robot


def _cover(shape: tuple[int, int], rects: list[tuple[int, int, int, int]]) -> np.ndarray:
    count = np.zeros(shape, dtype=int)
    for r, c, h, w in rects:
        count[r : r + h, c : c + w] += 1
    return count


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_merge_rectangles_is_an_exact_disjoint_cover(seed: int) -> None:
    grid = np.random.default_rng(seed).random((40, 60)) < 0.3
    count = _cover(grid.shape, merge_rectangles(grid))
    assert count.max() <= 1, "rectangles overlap"
    np.testing.assert_array_equal(count == 1, grid)


def test_walls_merge_into_few_boxes(two_room_map: OccupancyMap) -> None:
    rects = merge_rectangles(two_room_map.occupied)
    assert len(rects) <= 8  # 4 outer walls and the two halves of the split wall
    np.testing.assert_array_equal(_cover(two_room_map.shape, rects) == 1, two_room_map.occupied)


def test_build_world_names_everything(two_room_map: OccupancyMap) -> None:
    world = build_world(get_robot("point"), scene_from_map(two_room_map))
    model = world.model
    for kind, count in (("geom", model.ngeom), ("body", model.nbody), ("joint", model.njnt)):
        for i in range(count):
            obj = getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}")
            if kind == "body" and i == 0:
                continue  # the world body
            assert mujoco.mj_id2name(model, obj, i), f"unnamed {kind} {i}"
    assert len(world.obstacle_geoms) == len(scene_from_map(two_room_map).boxes) + 4
    assert model.vis.quality.shadowsize == 0 and model.vis.quality.offsamples == 0
    assert model.nuserdata == 2


def test_collision_function(two_room_map: OccupancyMap) -> None:
    checker = CollisionChecker(build_world(get_robot("point"), scene_from_map(two_room_map)))
    assert checker.is_free([3.0, 5.0])
    assert checker.is_free([7.5, 5.05])  # in the door
    assert checker.in_collision([7.5, 2.0])  # inside the wall
    assert checker.in_collision([7.8, 2.0])  # disc radius 0.2 overlaps the wall at x <= 7.6
    assert checker.is_free([7.85, 2.0])
    assert checker.in_collision([0.25, 5.0])  # overlaps the boundary wall cells
    inflated = CollisionChecker(checker.world, margin=0.1)
    assert inflated.in_collision([7.85, 2.0]) and inflated.is_free([7.95, 2.0])


def test_margin_inflates_the_walls_of_a_real_map_for_a_base_of_several_geoms() -> None:
    # The Limo on S1, 8.3 m up, under the wall at y >= 8.5: its wheels are 0.09 m from it. The
    # margin must count for a robot of several geoms against a wall body of several geoms.
    world = build_world(get_robot("limo"), scene_from_map(shipped_map("s1")))
    below_wall = [3.08, 8.3, 0.0]
    assert CollisionChecker(world).is_free(below_wall)
    assert CollisionChecker(world, margin=0.05).is_free(below_wall)
    assert CollisionChecker(world, margin=0.15).in_collision(below_wall)
    assert CollisionChecker(world, margin=0.15).is_free([3.08, 8.2, 0.0])


def test_empty_scene_has_boundary_walls_only() -> None:
    world = build_world(get_robot("point"), Scene("empty", (), (-2.0, 2.0, -2.0, 2.0)))
    checker = CollisionChecker(world)
    assert checker.is_free([0.0, 0.0]) and checker.in_collision([1.9, 0.0])
