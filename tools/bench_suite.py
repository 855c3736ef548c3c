"""Benchmark the task suite: control steps per second through ``env.step`` per robot (noise,
controller ticks and dm_control bookkeeping included) and the time to load a 75 x 75 m
environment (map file, rectangle merging, world compile, physics).

Usage: ``python tools/bench_suite.py [--steps 3000] [--repeats 3]``; prints a markdown table.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sharp_mj import tasks
from sharp_mj.maps import load_map
from sharp_mj.robots_xml import get_robot
from sharp_mj.tasks.builtin import maps_dir
from sharp_mj.world import build_world, scene_from_map

PAIRS = (("point", "s1"), ("husky", "s1"), ("limo", "s1"), ("fetch", "m1"))


def control_rate(robot: str, env_name: str, steps: int, seed: int = 0) -> float:
    env = tasks.load(robot, env_name, task_kwargs={"task_id": 0, "seed": seed})
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    actions = rng.uniform(spec.minimum, spec.maximum, size=(steps, spec.shape[0])) * 0.3
    env.reset()
    start = time.perf_counter()
    for a in actions:
        if env.step(a).last():
            env.reset()
    return steps / (time.perf_counter() - start)


def load_time(env_name: str) -> dict[str, float]:
    t0 = time.perf_counter()
    occ = load_map(maps_dir() / f"{env_name}.yaml")
    t1 = time.perf_counter()
    scene = scene_from_map(occ)
    t2 = time.perf_counter()
    build_world(get_robot("husky"), scene)
    t3 = time.perf_counter()
    tasks.load("husky", env_name, task_kwargs={"task_id": 0})
    t4 = time.perf_counter()
    return {"map file": t1 - t0, "merge": t2 - t1, "compile": t3 - t2, "tasks.load": t4 - t3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print("| robot | env | control steps/s (env.step, median) | physics steps per control step |")
    print("|---|---|---|---|")
    for robot, env_name in PAIRS:
        rates = [control_rate(robot, env_name, args.steps, seed=s) for s in range(args.repeats)]
        n_sub = get_robot(robot).n_sub_steps
        print(f"| {robot} | {env_name} | {np.median(rates):,.0f} | {n_sub} |")
    print()
    print("| 75 x 75 m map | map file [ms] | merge [ms] | compile [ms] | tasks.load [ms] |")
    print("|---|---|---|---|---|")
    for env_name in ("l1", "l2", "l3"):
        times = [load_time(env_name) for _ in range(args.repeats)]
        med = {k: 1e3 * float(np.median([t[k] for t in times])) for k in times[0]}
        print(
            f"| {env_name} | {med['map file']:.0f} | {med['merge']:.0f} | {med['compile']:.0f} | {med['tasks.load']:.0f} |"
        )


if __name__ == "__main__":
    main()
