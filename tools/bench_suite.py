"""Benchmark the task suite: control steps per second through ``env.step`` per robot (noise,
controller ticks and dm_control bookkeeping included), the same in option episodes (the guide
follower driving the first centroid options of S1 under the default noise, with the option
task's reward, termination and handover test: what an option's evaluation costs per step) and
the time to load a 75 x 75 m environment (map file, rectangle merging, world compile, physics).

It also times 20-episode evaluations of the Husky prior and the follower on S1 options in one
process and with an evaluation pool (``--eval-workers``), and checks that both give the same
evaluation.

Usage: ``python tools/bench_suite.py [--steps 3000] [--repeats 3] [--options 4]
[--eval-workers 1]``; prints markdown tables.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import time

import numpy as np
import torch

from sharp_mj import tasks
from sharp_mj.bench.options import first_options
from sharp_mj.core.maps import load_map
from sharp_mj.core.world import build_world, scene_from_map
from sharp_mj.learning.evaluation import EvaluationPool, evaluate
from sharp_mj.learning.policy import zero_correction
from sharp_mj.learning.prior import load_prior, prior_path
from sharp_mj.options.task import make_option_environment
from sharp_mj.robots_xml import get_robot
from sharp_mj.tasks.builtin import maps_dir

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


def option_rate(robot: str, env_name: str, options: int, episodes: int = 5) -> float:
    """Control steps per second of guide-follower episodes of the first ``options`` centroid
    options of the map that have a guide."""
    env, abstraction, rewards = first_options(robot, env_name, options)
    option_envs = [
        make_option_environment(env, abstraction, reward, seed=1, residual=True)
        for reward in rewards
    ]
    zero = np.zeros(env.physics.robot.dim)
    steps = 0
    start = time.perf_counter()
    for option_env in option_envs:
        for _ in range(episodes):
            ts = option_env.reset()
            while not ts.last():
                ts = option_env.step(zero)
                steps += 1
    return steps / (time.perf_counter() - start)


def evaluation_times(
    robot: str, env_name: str, options: int, workers: int
) -> list[tuple[str, str, float, float, bool]]:
    """Seconds of a 20-episode evaluation of the prior and of the follower (the first two
    candidates of every new option with ``--profile prior``) on the first ``options`` options, in
    this process and with an :class:`EvaluationPool` of ``workers``, and whether the two
    evaluations are equal (arrival states included)."""
    env, abstraction, rewards = first_options(robot, env_name, options, variant="potential")
    models = {
        "prior": load_prior(prior_path(robot)),
        "follower": zero_correction(load_prior(prior_path(robot))),
    }
    rows = []
    with EvaluationPool(env, abstraction, workers=workers) as pool:
        while pool.ready_workers() < workers:
            time.sleep(0.1)
        for reward in rewards:
            for name, model in models.items():
                evaluations, seconds = [], []
                for evaluator in (evaluate, pool):
                    option_env = make_option_environment(
                        env, abstraction, reward, seed=1, residual=True, observation="local"
                    )
                    start = time.perf_counter()
                    evaluations.append(evaluator(model, option_env, 20))
                    seconds.append(time.perf_counter() - start)
                a, b = evaluations
                same = a.identical(b)
                rows.append((reward.option.id, name, seconds[0], seconds[1], same))
    return rows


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
    parser.add_argument("--options", type=int, default=4, help="options per robot (episodes)")
    parser.add_argument(
        "--eval-workers", type=int, default=1, help="workers of the evaluation-pool table"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)  # as while learning
    print("| robot | env | control steps/s (env.step, median) | physics steps per control step |")
    print("|---|---|---|---|")
    for robot, env_name in PAIRS:
        rates = [control_rate(robot, env_name, args.steps, seed=s) for s in range(args.repeats)]
        n_sub = get_robot(robot).n_sub_steps
        print(f"| {robot} | {env_name} | {np.median(rates):,.0f} | {n_sub} |")
    print()
    print("| robot | env | control steps/s in option episodes (guide follower, median) |")
    print("|---|---|---|")
    for robot in ("point", "husky", "limo"):
        rates = [option_rate(robot, "s1", args.options) for _ in range(args.repeats)]
        print(f"| {robot} | s1 | {np.median(rates):,.0f} |")
    print()
    print(
        f"| Husky S1 option | policy | 20-episode evaluation, one process [s] | with "
        f"{args.eval_workers} evaluation worker(s) [s] | speed-up | same evaluation |"
    )
    print("|---|---|---|---|---|---|")
    for option_id, name, alone, pooled, same in evaluation_times(
        "husky", "s1", args.options, args.eval_workers
    ):
        print(
            f"| {option_id} | {name} | {alone:.1f} | {pooled:.1f} | {alone / pooled:.2f} | "
            f"{'yes' if same else 'NO'} |"
        )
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
