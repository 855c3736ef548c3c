"""Zero-shot success of a robot's option prior on the options of the test buildings (or scenes).

For every map, the options ``sharp solve`` would use (shipped predictor, RBVD or an arm's
workspace cells, centroid options, guides with the same seeds) are evaluated in ``--episodes`` noisy episodes each, started as the
option tasks start them, once with the guide follower alone and once with the prior. Prints (and
writes with ``--out``) a markdown table: mean success, and the share of options at or above the
success threshold (the options a solve uses without a SAC step).

    python tools/eval_option_prior.py --robot husky --envs s1 s2 l1 --options 40
    python tools/eval_option_prior.py --robot fetch --envs m1 m2
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from sharp_mj import tasks
from sharp_mj.abstraction.planar import build_abstraction
from sharp_mj.abstraction.workspace_abstraction import build_workspace_abstraction
from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.policy import evaluate
from sharp_mj.learning.pool import Follower
from sharp_mj.learning.prior import load_prior, prior_path
from sharp_mj.options.arm_guide import ARM_RADIUS
from sharp_mj.options.endpoints import synthesize_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.options.termination import arm_guide_planner

THRESHOLD = 0.9


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="husky")
    parser.add_argument("--envs", nargs="+", default=["s1", "s2", "l1"])
    parser.add_argument("--options", type=int, default=40, help="options per map (sampled)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--prior", type=Path, default=None, help="default: the shipped prior")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="JSON with every option's result")
    args = parser.parse_args(argv)

    prior = load_prior(args.prior or prior_path(args.robot))
    rows, records = [], []
    for env_name in args.envs:
        t = time.monotonic()
        base = tasks.load(args.robot, env_name, task_kwargs={"task_id": 0, "seed": args.seed})
        robot = base.physics.robot
        world = base.physics.world
        abstraction: Any
        planner: Any
        if robot.kind == "arm":
            abstraction = build_workspace_abstraction(robot=robot, scene=world.scene)
            planner = arm_guide_planner(abstraction, world)  # as in a solve
            options = synthesize_options(abstraction, "centroid", ARM_RADIUS)
        else:
            abstraction = build_abstraction(robot=robot, env=world.scene.occupancy)
            planner = PlanarGuidePlanner(abstraction, robot, world=world)
            options = synthesize_options(abstraction, "centroid")
        rng = np.random.default_rng(args.seed)
        picked = [options[k] for k in sorted(rng.permutation(len(options))[: args.options])]
        results = []
        for option in picked:
            guide = planner.plan(option, seed=derive_seed(args.seed, f"guide:{option.id}"))
            if guide is None:
                continue
            reward = PseudoReward(option, guide)
            seed = derive_seed(args.seed, f"evaluate:{option.id}")
            success = {}
            for name, policy in (("follower", Follower(robot.dim)), ("prior", prior)):
                env = make_option_environment(
                    base, abstraction, reward, seed=seed, residual=True, observation="local"
                )
                success[name] = evaluate(policy, env, args.episodes).success_rate
            results.append(success)
            records.append({"env": env_name, "option": option.id, **success})
        follower = np.array([r["follower"] for r in results])
        with_prior = np.array([r["prior"] for r in results])
        rows.append(
            f"| {env_name} | {len(results)} | {follower.mean():.0%} | {with_prior.mean():.0%} | "
            f"{(follower >= THRESHOLD).mean():.0%} | {(with_prior >= THRESHOLD).mean():.0%} | "
            f"{((follower >= THRESHOLD) | (with_prior >= THRESHOLD)).mean():.0%} | "
            f"{time.monotonic() - t:.0f} |"
        )
        print(rows[-1], flush=True)
    print(
        f"\n{args.robot}, {args.episodes} noisy episodes per option\n\n"
        "| map | options | follower success | prior success | follower >= 90 % | "
        "prior >= 90 % | either >= 90 % | time [s] |\n|---|---|---|---|---|---|---|---|"
    )
    print("\n".join(rows))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
