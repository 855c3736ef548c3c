"""How the Fetch arm's guide follower fares under control noise, per option of M1 and M2.

For every centroid option of the scene's workspace abstraction (the shipped predictor's, or with
``--oracle`` the abstraction of the scene's own opening label), the option guide is planned and
the configuration-space guide follower runs ``--episodes`` noisy episodes of the option task at
each noise level; the table gives the share of episodes that reach the termination set.

    python tools/arm_noise_calibration.py --envs m1 m2 --noise 0 0.25 0.5 --options 8
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import time

import numpy as np

from sharp_mj import tasks
from sharp_mj.abstraction.training.workspace_dataset import opening_label
from sharp_mj.abstraction.workspace import reachable_voxels, voxelize
from sharp_mj.abstraction.workspace_abstraction import (
    WorkspaceAbstraction,
    abstract_workspace,
    build_workspace_abstraction,
)
from sharp_mj.core.world import World
from sharp_mj.environments import scenes
from sharp_mj.options.arm_guide import ARM_RADIUS
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.follower import guide_follower_action
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.options.termination import arm_guide_planner
from sharp_mj.robots_xml.fetch import Fetch


def oracle_abstraction(world: World, name: str) -> WorkspaceAbstraction:
    """The abstraction of the scene's own opening label (every opening counted as used)."""
    occupied = voxelize(world.scene)
    reachable = reachable_voxels(world, occupied=occupied)
    used = np.ones(occupied.shape, dtype=np.int32)
    label = opening_label(scenes.openings(name), used, 1, reachable, occupied)
    return abstract_workspace(Fetch(), name, occupied, reachable, label.astype(np.float32))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["m1", "m2"])
    parser.add_argument("--noise", nargs="+", type=float, default=[0.0, 0.25, 0.5])
    parser.add_argument("--options", type=int, default=8, help="options per scene")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--oracle", action="store_true", help="use the scene's opening label")
    args = parser.parse_args(argv)
    print(
        "| env | option | guide [m] | clearance [m] | "
        + " | ".join(f"noise {d}" for d in args.noise)
        + " |"
    )
    print("|---|---|---|---|" + "---|" * len(args.noise))
    totals = {d: [] for d in args.noise}
    for name in args.envs:
        base = tasks.load("fetch", name, task_kwargs={"task_id": 0, "seed": 0})
        world = base.physics.world
        abstraction = (
            oracle_abstraction(world, name)
            if args.oracle
            else build_workspace_abstraction(scene=name)
        )
        planner = arm_guide_planner(abstraction, world)  # as in a solve
        robot = world.robot
        for option in centroid_options(abstraction, ARM_RADIUS)[: args.options]:
            guide = planner.plan(option, seed=0)
            if guide is None:
                print(f"| {name} | {option.id} | no guide | | " + " | " * len(args.noise))
                continue
            reward = PseudoReward(option, guide)
            rates = []
            for delta in args.noise:
                env = tasks.load(
                    "fetch", name, task_kwargs={"task_id": 0, "seed": 0, "noise": delta}
                )
                option_env = make_option_environment(env, abstraction, reward, seed=1)
                reached = 0
                for _ in range(args.episodes):
                    ts = option_env.reset()
                    while not ts.last():
                        q = option_env.physics.configuration()
                        ts = option_env.step(guide_follower_action(robot, abstraction, reward, q))
                    reached += option_env.status.value == "reached_goal"
                rates.append(reached / args.episodes)
                totals[delta].append(reached / args.episodes)
            cells = " | ".join(f"{r:.0%}" for r in rates)
            print(
                f"| {name} | {option.id} | {guide.length:.2f} | {guide.epsilon:.3f} | {cells} |",
                flush=True,
            )
    mean = " | ".join(f"{np.mean(v):.0%}" for v in totals.values())
    print(f"| all | mean | | | {mean} |")
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    code = main()
    print(f"({time.perf_counter() - t0:.0f} s)")
    raise SystemExit(code)
