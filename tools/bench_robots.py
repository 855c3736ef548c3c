"""Throughput of every registered robot: control steps/s and collision checks/s, as a markdown table.

For each robot in :func:`~sharp_mj.robots_xml.robot_names` (or the one given with ``--robot``):

* control steps/s: one control step is ``n_sub_steps`` physics steps with a default-controller
  tick every ``controller_substeps`` of them, in a raw ``mujoco`` loop on the robot in an empty
  world, driving toward a target that moves by the step bound every step;
* collision checks/s: :meth:`CollisionChecker.in_collision` on uniformly sampled configurations
  in a 15 x 15 m map with walls (planar robots sample ``(x, y)`` over the map and ``yaw`` over
  ``[-pi, pi)``; other robots sample their joint limits), with the fraction found in collision.

Robots whose module cannot be imported are listed as unavailable. Usage:
``python tools/bench_robots.py [--robot husky] [--steps 2000] [--checks 20000] [--seed 0]``
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.collision import CollisionChecker
from sharp_mj.maps import OccupancyMap
from sharp_mj.robot import Robot
from sharp_mj.robots_xml import get_robot, robot_names
from sharp_mj.world import Scene, build_world, scene_from_map


@dataclass(frozen=True)
class RobotBench:
    """Measured throughput of one robot.

    Attributes:
        name: Robot name.
        control_steps_per_s: Control steps (``n_sub_steps`` physics steps each) per second.
        physics_steps_per_s: Physics steps per second inside those control steps.
        checks_per_s: Collision checks per second.
        collision_fraction: Fraction of the sampled configurations in collision.
    """

    name: str
    control_steps_per_s: float
    physics_steps_per_s: float
    checks_per_s: float
    collision_fraction: float


def walls_map() -> OccupancyMap:
    """15 x 15 m at 0.05 m centred on the origin (where a fixed-base robot stands): two walls
    with doors and a 2 x 2 m block, none within 2.5 m of the origin."""
    grid = np.zeros((300, 300), dtype=bool)
    grid[:, 48:52] = True  # wall at x = -5 m
    grid[130:170, 48:52] = False  # 2 m door
    grid[248:252, 50:] = True  # wall at y = 5 m, east of x = -5 m
    grid[248:252, 200:240] = False
    grid[40:80, 200:240] = True  # 2 x 2 m block
    return OccupancyMap(grid, 0.05, (-7.5, -7.5), "bench_walls")


def bench_control(robot: Robot, steps: int) -> tuple[float, float]:
    """Control steps/s and physics steps/s of the default controller in an empty world."""
    world = build_world(robot, Scene("empty", (), (-50.0, 50.0, -50.0, 50.0)))
    model, data = world.model, mujoco.MjData(world.model)
    binding = robot.bind(model)
    q = robot.normalize(np.clip(np.zeros(robot.dim), robot.lower, robot.upper))
    binding.set_configuration(data, q)
    mujoco.mj_forward(model, data)
    k, n = robot.controller_substeps, robot.n_sub_steps
    u = 0.5 * robot.step_bound * np.where(robot.angular, 1.0, 0.0)
    u[0] = robot.step_bound[0]
    start = time.perf_counter()
    for _ in range(steps):
        target = robot.normalize(binding.configuration(data) + u)
        for _ in range(n // k):
            data.ctrl[:] = binding.control(data, target)
            mujoco.mj_step(model, data, k)
    elapsed = time.perf_counter() - start
    return steps / elapsed, steps * n / elapsed


def sample_configurations(
    robot: Robot, scene: Scene, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """``n`` configurations: planar ones over the scene bounds, others over the joint limits."""
    low = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    high = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    if robot.kind == "planar":
        xmin, xmax, ymin, ymax = scene.bounds
        low[:2], high[:2] = (xmin, ymin), (xmax, ymax)
    return rng.uniform(low, high, size=(n, robot.dim))


def bench_checks(robot: Robot, checks: int, rng: np.random.Generator) -> tuple[float, float]:
    """Collision checks/s and the collision fraction on the walls map."""
    scene = scene_from_map(walls_map())
    checker = CollisionChecker(build_world(robot, scene))
    qs = sample_configurations(robot, scene, checks, rng)
    hits = 0
    start = time.perf_counter()
    for q in qs:
        hits += checker.in_collision(q)
    elapsed = time.perf_counter() - start
    return checks / elapsed, hits / checks


def bench(name: str, *, steps: int, checks: int, seed: int) -> RobotBench:
    robot = get_robot(name)
    control, physics = bench_control(robot, steps)
    rate, fraction = bench_checks(robot, checks, np.random.default_rng(seed))
    return RobotBench(name, control, physics, rate, fraction)


def main() -> None:
    names = robot_names()
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", choices=names, help="one robot (default: all registered)")
    parser.add_argument("--steps", type=int, default=2000, help="control steps to time")
    parser.add_argument("--checks", type=int, default=20000, help="collision checks to time")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampled configurations")
    args = parser.parse_args()
    if args.steps < 1 or args.checks < 1:
        parser.error("--steps and --checks must be positive")

    print("| robot | control steps/s | physics steps/s | collision checks/s | in collision |")
    print("|---|---|---|---|---|")
    for name in [args.robot] if args.robot else names:
        try:
            r = bench(name, steps=args.steps, checks=args.checks, seed=args.seed)
        except ImportError as exc:
            print(f"| {name} | unavailable ({exc}) | | | |")
            continue
        print(
            f"| {r.name} | {r.control_steps_per_s:,.0f} | {r.physics_steps_per_s:,.0f} "
            f"| {r.checks_per_s:,.0f} | {r.collision_fraction:.1%} |"
        )


if __name__ == "__main__":
    main()
