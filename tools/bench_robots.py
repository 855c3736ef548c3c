"""Throughput of every registered robot: control steps/s and collision checks/s, as a markdown table.

For each robot in :func:`~sharp_mj.robots_xml.robot_names` (or the one given with ``--robot``):

* control steps/s: one control step is ``n_sub_steps`` physics steps with a default-controller
  tick every ``controller_substeps`` of them, in a raw ``mujoco`` loop on the robot in an empty
  world, driving toward a target that moves by the step bound every step;
* collision checks/s: :meth:`CollisionChecker.in_collision` on uniformly sampled configurations
  in a 15 x 15 m map with walls (planar robots sample ``(x, y)`` over the map and ``yaw`` over
  ``[-pi, pi)``; other robots sample their joint limits), with the fraction found in collision.

With ``--tracking``, a second table measures how the default controller of each planar robot
tracks targets, without noise, from rest at the origin:

* random targets: ``--targets`` targets uniform in a 4 x 4 m square around the start with a
  uniform yaw, each held for 12 s; the fraction whose position (0.05 m) and whose pose (0.05 m
  and 0.1 rad) is reached and stays so, and the median and largest time until it stays;
* full steps: 30 steps ``x <- x + u`` with ``u`` at the step bound along the heading, and 30 with
  ``u`` at the yaw bound; the mean progress per step over the last 20;
* guide arc: 40 steps aiming ``u`` (clipped to the step bound) at the point 0.1 m past the nearest
  point of a 1 m radius arc; the largest distance from the arc and the progress per step.

Robots whose module cannot be imported are listed as unavailable. Usage:
``python tools/bench_robots.py [--robot husky] [--steps 2000] [--checks 20000] [--seed 0]
[--tracking] [--targets 50]``
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Robot
from sharp_mj.core.world import Scene, build_world, scene_from_map
from sharp_mj.robots_xml import get_robot, robot_names

POS_TOL = 0.05  # [m]
YAW_TOL = 0.1  # [rad]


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


class _Sim:
    """A robot at rest at the origin of an empty world, stepped one control period at a time."""

    def __init__(self, robot: Robot, q0: NDArray[np.float64]) -> None:
        self.robot = robot
        world = build_world(robot, Scene("empty", (), (-50.0, 50.0, -50.0, 50.0)))
        self.model, self.data = world.model, mujoco.MjData(world.model)
        self.binding = robot.bind(self.model)
        self.binding.set_configuration(self.data, q0)
        mujoco.mj_forward(self.model, self.data)

    def q(self) -> NDArray[np.float64]:
        return self.binding.configuration(self.data)

    def period(self, target: NDArray[np.float64]) -> NDArray[np.float64]:
        k = self.robot.controller_substeps
        for _ in range(self.robot.n_sub_steps // k):
            self.data.ctrl[:] = self.binding.control(self.data, target)
            mujoco.mj_step(self.model, self.data, k)
        return self.q()


def _settle(ok: NDArray[np.bool_]) -> int | None:
    """Index after which ``ok`` holds to the end, or ``None``."""
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1]) + 1 if bad.size else 0


def track(robot: Robot, *, targets: int, seed: int) -> list[str]:
    """Markdown cells of the tracking table for one planar robot."""
    rng = np.random.default_rng(seed)
    periods = round(12.0 / robot.control_period)
    pos_t: list[float] = []
    pose_t: list[float] = []
    for _ in range(targets):
        target = np.array([*rng.uniform(-2.0, 2.0, 2), rng.uniform(-math.pi, math.pi)])
        sim = _Sim(robot, np.zeros(3))
        err = robot.difference(np.array([sim.period(target) for _ in range(periods)]), target)
        pos_ok = np.hypot(err[:, 0], err[:, 1]) < POS_TOL
        for times, ok in ((pos_t, pos_ok), (pose_t, pos_ok & (np.abs(err[:, 2]) < YAW_TOL))):
            k = _settle(ok)
            if k is not None:
                times.append(k * robot.control_period)

    def reached(times: list[float]) -> str:
        if not times:
            return f"0/{targets}"
        return f"{len(times)}/{targets} ({np.median(times):.1f} s, {max(times):.1f} s)"

    b = robot.step_bound
    progress = []
    for u_body in ((b[0], 0.0, 0.0), (0.0, 0.0, b[2])):
        sim = _Sim(robot, np.zeros(3))
        qs = [sim.q()]
        for _ in range(30):
            x = sim.q()
            c, s = math.cos(x[2]), math.sin(x[2])
            u = np.array([c * u_body[0], s * u_body[0], u_body[2]])
            qs.append(sim.period(robot.normalize(x + u)))
        dq = robot.difference(np.array(qs[1:]), np.array(qs[:-1]))[10:]
        progress.append(np.hypot(dq[:, 0], dq[:, 1]).mean() if u_body[0] else dq[:, 2].mean())

    th = np.arange(0.0, 6.0, 0.01)
    guide = np.stack([np.sin(th), 1 - np.cos(th), th], axis=1)
    sim = _Sim(robot, guide[0])
    nearest, qs = 0, []
    for _ in range(40):
        x = sim.q()
        nearest += int(np.argmin(np.linalg.norm(guide[nearest : nearest + 50, :2] - x[:2], axis=1)))
        goal = guide[min(nearest + 10, len(guide) - 1)]
        qs.append(sim.period(robot.normalize(x + robot.clip_action(robot.difference(goal, x)))))
    cross = np.linalg.norm(np.array(qs)[:, None, :2] - guide[None, :, :2], axis=2).min(axis=1)
    return [
        reached(pos_t),
        reached(pose_t),
        f"{progress[0]:.3f} m",
        f"{progress[1]:.3f} rad",
        f"{cross.max():.3f} m, {nearest * 0.01 / 40:.3f} m",
    ]


def main() -> None:
    names = robot_names()
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", choices=names, help="one robot (default: all registered)")
    parser.add_argument("--steps", type=int, default=2000, help="control steps to time")
    parser.add_argument("--checks", type=int, default=20000, help="collision checks to time")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampled configurations")
    parser.add_argument("--tracking", action="store_true", help="also measure target tracking")
    parser.add_argument("--targets", type=int, default=50, help="random targets for --tracking")
    args = parser.parse_args()
    if args.steps < 1 or args.checks < 1 or args.targets < 1:
        parser.error("--steps, --checks and --targets must be positive")

    print("| robot | control steps/s | physics steps/s | collision checks/s | in collision |")
    print("|---|---|---|---|---|")
    chosen = [args.robot] if args.robot else list(names)
    available = []
    for name in chosen:
        try:
            r = bench(name, steps=args.steps, checks=args.checks, seed=args.seed)
        except ImportError as exc:
            print(f"| {name} | unavailable ({exc}) | | | |")
            continue
        available.append(name)
        print(
            f"| {r.name} | {r.control_steps_per_s:,.0f} | {r.physics_steps_per_s:,.0f} "
            f"| {r.checks_per_s:,.0f} | {r.collision_fraction:.1%} |"
        )
    if not args.tracking:
        return
    print()
    print(
        "| robot | position reached (median, max time) | pose reached (median, max time) "
        "| progress per full step | yaw per full yaw step | guide arc: max error, progress |"
    )
    print("|---|---|---|---|---|---|")
    for name in available:
        robot = get_robot(name)
        if robot.kind == "planar" and robot.dim == 3:
            cells = track(robot, targets=args.targets, seed=args.seed)
            print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
