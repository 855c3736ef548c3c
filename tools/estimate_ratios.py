"""How an option library's learned costs compare with A*'s estimates, and what that does to a plan.

For every learned option of a solve's library: its mean steps, the Euclidean estimate A* uses
before it is learned, their ratio and its reliability. Then the plan A* makes for the task with
the library's costs under the three estimate rules: the paper's, the scale alone, and scale plus
the mean failure cost (the default; docs/option_learning.md, "Estimates of options not learned
yet"). ``--forget`` drops options from the library's costs first, to replay a decision made
before they were learned.

    python tools/estimate_ratios.py --robot husky --env l1 --task 0 --profile prior \\
        --library runs/r17/husky-l1-centroid-prior/library --forget c84-120 c120-7
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import math
from pathlib import Path

import numpy as np

from sharp_mj import tasks
from sharp_mj.abstraction.planar import build_abstraction
from sharp_mj.core.exceptions import SharpError
from sharp_mj.learning.library import OptionLibrary
from sharp_mj.options.endpoints import synthesize_options
from sharp_mj.planning.costs import planning_cost, reliability, unlearned_estimate
from sharp_mj.planning.high_level_plan import plan_options
from sharp_mj.planning.solver import Solver, SolveSettings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="husky")
    parser.add_argument("--env", default="l1")
    parser.add_argument("--task", type=int, default=0)
    parser.add_argument("--profile", default="prior")
    parser.add_argument("--library", type=Path, required=True, help="the solve's --library")
    parser.add_argument("--forget", nargs="*", default=[], help="options to treat as unlearned")
    parser.add_argument("--failure-cost", type=float, default=1000.0)
    parser.add_argument("--min-success", type=float, default=0.5)
    args = parser.parse_args(argv)

    try:
        env = tasks.load(args.robot, args.env, task_kwargs={"task_id": args.task})
    except SharpError as e:
        parser.error(str(e))
    settings = SolveSettings(profile=args.profile, library_dir=args.library)
    solver = Solver(env, settings)
    occupancy = env.physics.world.scene.occupancy
    abstraction = build_abstraction(robot=solver.robot, env=occupancy, use_cache=True)
    options = synthesize_options(abstraction, settings.options, solver.radius)
    folder = solver.library_folder(abstraction)
    if not folder.is_dir():
        parser.error(f"no library for this robot, map and profile under {args.library}")
    library = OptionLibrary(folder, solver.library_setting(abstraction))
    step = float(solver.robot.step_bound[0])
    by_id = {o.id: o for o in options}
    # As in a solve: every learned entry, the task's own first and last legs included.
    learned = {
        k: e for k, e in library.items() if e.status == "learned" and k not in set(args.forget)
    }
    print("| option | mean steps | estimate | ratio | reliability |\n|---|---|---|---|---|")
    ratios = []
    abstract = {k: e for k, e in learned.items() if k in by_id}
    for k, e in sorted(abstract.items(), key=lambda kv: kv[1].cost / by_id[kv[0]].euclidean_cost):
        estimate = by_id[k].euclidean_cost / step
        if math.isfinite(e.cost) and estimate > 0:
            ratios.append(e.cost / estimate)
            print(
                f"| {k} | {e.cost:.1f} | {estimate:.1f} | {ratios[-1]:.2f} | {reliability(e):.0%} |"
            )
    if ratios:
        print(f"\n{len(ratios)} learned: ratio median {np.median(ratios):.2f}, "
              f"range {min(ratios):.2f}-{max(ratios):.2f}\n")  # fmt: skip

    start_q = np.asarray(env.task.start, dtype=float)
    goal_q = np.asarray(env.task.goal.configuration, dtype=float)
    excluded = {
        k
        for k, e in library.items()
        if e.status == "infeasible" or e.success_rate < args.min_success
    }
    costs = {k: planning_cost(e, args.failure_cost) for k, e in learned.items()}
    scale, offset = unlearned_estimate(
        options, learned, step, failure_cost=args.failure_cost, min_success=args.min_success
    )
    for name, (s, o) in {
        "paper's estimates": (1.0, 0.0),
        f"scale x{scale:.2f}": (scale, 0.0),
        f"scale x{scale:.2f} + {offset:.0f} steps": (scale, offset),
    }.items():
        plan = plan_options(
            options,
            start_state=abstraction.alpha(start_q),
            goal_state=abstraction.alpha(goal_q),
            start_position=abstraction.position(start_q),
            goal_position=abstraction.position(goal_q),
            costs=costs,
            excluded=excluded,
            step_length=step,
            estimate_scale=s,
            estimate_offset=o,
        )
        if plan is None:
            print(f"{name}: no plan")
            continue
        new = [o.id for o in plan.options if o.id not in learned]
        print(f"{name}: {len(plan.options)} options, {len(new)} not learned ({', '.join(new)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
