"""How uncertain is execution under the default noise? Track OMPL plans through the default
controller and count collisions.

For each robot and each S1 task, OMPL (RRT-Connect, simplified) plans a collision-free path with
the robot's real MuJoCo collision function (R^2 for the point robot, SE(2) for the bases); the path
is then executed waypoint by waypoint (``u = clip(next waypoint - x)``, the next waypoint taken
once the robot is within one step of the current one) under control noise of 0, the robot's
default delta and twice the default, for several seeds. Prints a markdown table of outcomes.

Usage: ``python tools/noise_calibration.py [--robots point husky] [--seeds 5]``.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
from collections import Counter

import numpy as np

from sharp_mj import tasks
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.motion.ompl_adapter import PlanningSpace, plan_path
from sharp_mj.robots_xml import get_robot


def plan(env: tasks.SharpEnvironment, seed: int) -> np.ndarray:
    robot = env.physics.robot
    checker = CollisionChecker(env.physics.world)
    xmin, xmax, ymin, ymax = env.physics.world.scene.bounds
    space = (
        PlanningSpace.real_vector([xmin, ymin], [xmax, ymax])
        if robot.dim == 2
        else PlanningSpace.se2(xmin, xmax, ymin, ymax)
    )
    result = plan_path(
        space,
        checker.is_free,
        env.task.start,
        np.asarray(env.task.goal.configuration),
        seed=seed,
        time_limit_s=5.0,
        max_step=0.1,
        validity_resolution=0.02,
    )
    if not result.solved:
        raise RuntimeError(f"no plan: {result.status}")
    return np.asarray(result.path)


def execute(env: tasks.SharpEnvironment, path: np.ndarray) -> str:
    robot = env.physics.robot
    ts = env.reset()
    k = 1
    while not ts.last():
        q = env.physics.configuration()
        while k < len(path) - 1 and np.linalg.norm(path[k, :2] - q[:2]) < robot.step_bound[0]:
            k += 1
        ts = env.step(robot.clip_action(robot.difference(path[k], q)))
    return env.status.value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["point", "husky", "limo"])
    parser.add_argument("--env", default="s1")
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    print("| robot | noise delta | executions | reached goal | collision | timeout |")
    print("|---|---|---|---|---|---|")
    for name in args.robots:
        default = get_robot(name).default_noise
        paths = {}
        for task_id in range(5):
            env = tasks.load(name, args.env, task_kwargs={"task_id": task_id, "start_jitter": 0.0})
            paths[task_id] = plan(env, seed=task_id)
        for delta in (0.0, default, 2 * default):
            outcomes: Counter[str] = Counter()
            for task_id, path in paths.items():
                for seed in range(args.seeds):
                    env = tasks.load(
                        name,
                        args.env,
                        task_kwargs={
                            "task_id": task_id,
                            "seed": seed,
                            "noise": delta,
                            "start_jitter": 0.0,
                        },
                    )
                    outcomes[execute(env, path)] += 1
            n = sum(outcomes.values())
            print(
                f"| {name} | {delta:g} | {n} | {outcomes['reached_goal'] / n:.0%} | "
                f"{outcomes['collision'] / n:.0%} | {outcomes['timeout'] / n:.0%} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
