"""Benchmark option learning: the cost of a SAC update, and the time each option takes to learn.

Part 1 times SAC gradient updates (SB3, CPU, one torch thread) for several network sizes.
Part 2 learns a fixed sample of the centroid options of a map (real guides, real noise) with the
chosen learning profiles and reports, per option, the SAC steps, the wall time and the final
evaluation success; then the median time per option and the share reaching >= 90 % success.

Usage: ``python tools/bench_option_learning.py --robot point --env s1 --options 8
--profiles fast`` (add ``--profiles fast paper`` to compare; ``paper`` takes about an hour per
option on this CPU).
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import time

import numpy as np
import torch
from stable_baselines3 import SAC

from sharp_mj import tasks
from sharp_mj.abstraction.planar import build_abstraction
from sharp_mj.learning.policy import learn_option
from sharp_mj.learning.profile import profile
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.tasks.gym import make_gym_env


def update_cost(net: tuple[int, ...], batch: int, updates: int = 200) -> float:
    """Milliseconds per SAC gradient update."""
    env = make_gym_env("point", "s1", task_kwargs={"task_id": 0})
    model = SAC(
        "MlpPolicy",
        env,
        policy_kwargs={"net_arch": list(net)},
        batch_size=batch,
        learning_starts=0,
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(batch + 10)  # fill the buffer
    start = time.perf_counter()
    model.train(gradient_steps=updates, batch_size=batch)
    return 1e3 * (time.perf_counter() - start) / updates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="point")
    parser.add_argument("--env", default="s1")
    parser.add_argument("--options", type=int, default=8, help="options to learn (evenly spread)")
    parser.add_argument("--profiles", nargs="+", default=["fast"])
    parser.add_argument("--reward", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-updates", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)

    if not args.skip_updates:
        print("| network | batch | ms per SAC update |")
        print("|---|---|---|")
        for net, batch in (((64, 64), 128), ((128, 128), 128), ((256, 256), 256)):
            print(f"| {list(net)} | {batch} | {update_cost(net, batch):.1f} |", flush=True)
        print()

    base = tasks.load(args.robot, args.env, task_kwargs={"task_id": 0, "seed": args.seed})
    abstraction = build_abstraction(robot=args.robot, env=args.env)
    options = centroid_options(abstraction)
    picks = np.linspace(0, len(options) - 1, min(args.options, len(options))).round().astype(int)
    planner = PlanarGuidePlanner(abstraction, base.physics.robot, world=base.physics.world)
    print("| profile | option | guide [m] | SAC steps | time [s] | success | stopped |")
    print("|---|---|---|---|---|---|---|")
    summary = {}
    for name in args.profiles:
        prof = profile(name)
        times, successes = [], []
        for k in picks:
            option = options[int(k)]
            guide = planner.plan(option, seed=args.seed)
            if guide is None:
                print(f"| {name} | {option.id} | no guide | | | | |")
                continue
            reward = PseudoReward(option, guide, variant=args.reward)
            residual = prof.action == "residual"
            train = make_option_environment(
                base, abstraction, reward, seed=args.seed + 1, residual=residual
            )
            ev = make_option_environment(
                base, abstraction, reward, seed=args.seed + 2, residual=residual
            )
            result = learn_option(train, ev, prof, seed=args.seed)
            times.append(result.wall_time_s)
            successes.append(result.evaluation.success_rate)
            print(
                f"| {name} | {option.id} | {guide.length:.1f} | {result.steps} | "
                f"{result.wall_time_s:.0f} | {result.evaluation.success_rate:.0%} | {result.stopped} |",
                flush=True,
            )
        summary[name] = (float(np.median(times)), float(np.mean(np.asarray(successes) >= 0.9)))
    print()
    for name, (median, share) in summary.items():
        print(
            f"profile {name}: median {median:.0f} s per option, {share:.0%} of options reach >= 90 % success"
        )


if __name__ == "__main__":
    main()
