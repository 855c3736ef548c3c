"""Time the map pipeline: floor plan -> occupancy map -> box scene -> MuJoCo model.

    python tools/bench_maps.py                 # L1 (75 x 75 m)
    python tools/bench_maps.py --env s1 --env l1 --env l2 --env l3 --repeats 5

For each environment: building the plan, rasterising it at 0.1 m, merging occupied cells into
boxes (sharp_mj.core.world.scene_from_map) and compiling the point robot in it
(sharp_mj.core.world.build_world). Times are the median of ``--repeats`` runs. Also times the
training-map generator (``--training N`` plans). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from typing import TypeVar

from sharp_mj.core.world import build_world, scene_from_map
from sharp_mj.environments import buildings
from sharp_mj.environments.floorgen import training_floorplans
from sharp_mj.environments.floorplan import rasterize
from sharp_mj.robots_xml import get_robot

T = TypeVar("T")


def timed(fn: Callable[[], T], repeats: int) -> tuple[T, float]:
    """The result of ``fn`` and its median wall time over ``repeats`` calls [ms]."""
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append((time.perf_counter() - start) * 1e3)
    assert result is not None
    return result, statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--env", action="append", choices=buildings.ENVIRONMENT_NAMES)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--training", type=int, default=30, help="training plans to time (0: skip)")
    args = parser.parse_args(argv)
    robot = get_robot("point")
    print(
        "| map | size [m] | grid | rooms | doors | plan [ms] | rasterize [ms] | "
        "scene_from_map [ms] | boxes | build_world [ms] | geoms |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.env or ["l1"]:
        builder = buildings.PLAN_BUILDERS[name]
        plan, t_plan = timed(builder, args.repeats)
        occ, t_raster = timed(lambda p=plan: rasterize(p), args.repeats)
        scene, t_scene = timed(lambda o=occ: scene_from_map(o), args.repeats)
        world, t_world = timed(lambda s=scene: build_world(robot, s), args.repeats)
        rows, cols = occ.shape
        print(
            f"| {name} | {plan.size[0]:g} x {plan.size[1]:g} | {rows} x {cols} | "
            f"{len(plan.rooms)} | {len(plan.doors)} | {t_plan:.1f} | {t_raster:.1f} | "
            f"{t_scene:.0f} | {len(scene.boxes)} | {t_world:.0f} | {world.model.ngeom} |"
        )
    if args.training > 0:
        start = time.perf_counter()
        plans = training_floorplans(args.training, seed=0)
        elapsed = time.perf_counter() - start
        rooms = sum(len(p.rooms) for p in plans) / len(plans)
        doors = sum(len(p.doors) for p in plans) / len(plans)
        print(
            f"\ntraining_floorplans({args.training}): {elapsed:.2f} s "
            f"({elapsed / args.training * 1e3:.0f} ms per plan; mean {rooms:.1f} rooms, "
            f"{doors:.1f} doors)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
