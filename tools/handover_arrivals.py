"""The successors of a solved plan from three kinds of arrivals: is a handover check's figure
what an execution meets?

    python tools/handover_arrivals.py --robot limo --env l1 --task 2 --library LIB [--all] [--profile P]

Solves the task again on the library of an earlier solve (everything is reused, no execution),
then, for every pair of the plan whose successor has a fine-tuned copy (``--all``: every pair),
evaluates the copy and the successor's own policy from the predecessor's arrivals

* ``rest``: the predecessor started at rest in its own initiation set (two fresh seeds);
* ``chained``: the predecessor handed over by its own predecessor in the plan, as in an
  execution (one level of the chain).

The check's own figure (``check``) is the library's record of the pair.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sharp_mj import tasks
from sharp_mj.learning.evaluation import evaluate
from sharp_mj.learning.handover import arrival_states
from sharp_mj.learning.policy import load_model
from sharp_mj.learning.policy_action import Policy
from sharp_mj.learning.profile import PROFILES
from sharp_mj.planning.composed_policy import Stage
from sharp_mj.planning.handover_checks import OptionEnvironments
from sharp_mj.planning.solver import Solver, SolveSettings

REUSE_BUDGET_S = 120.0


def _success(
    environments: OptionEnvironments, stage: Stage, policy: Policy, episodes: int,
    arrivals: list[NDArray[np.float64]], seed: int,
) -> float:  # fmt: skip
    """Success of ``policy`` in ``stage``'s option task, every episode from one of ``arrivals``."""
    successor = environments.make(stage.reward, seed=seed, arrivals=arrivals, arrival_share=1.0)
    return evaluate(policy, successor, episodes).success_rate


def _percent(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:g} %"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True)
    parser.add_argument("--env", required=True)
    parser.add_argument("--task", type=int, required=True)
    parser.add_argument("--library", type=Path, required=True)
    parser.add_argument("--noise", type=float, default=None)
    parser.add_argument("--plan-success", type=float, default=None)
    parser.add_argument(
        "--profile", choices=sorted(PROFILES), default=None, help="the earlier solve's"
    )
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--all", action="store_true", help="every pair, not only fine-tuned ones")
    parser.add_argument(
        "--successors", nargs="+", default=None, help="only the pairs into these options"
    )
    args = parser.parse_args(argv)
    if not args.library.is_dir():
        print(f"{args.library}: no such library folder", file=sys.stderr)
        return 2
    kwargs = {"seed": 0, "task_id": args.task}
    if args.noise is not None:
        kwargs["noise"] = args.noise
    env = tasks.load(args.robot, args.env, task_kwargs=kwargs)
    settings = SolveSettings(  # a reused plan takes seconds; the budget stops any learning
        budget_s=REUSE_BUDGET_S, executions=0, library_dir=args.library,
        plan_success=args.plan_success, profile=args.profile,
    )  # fmt: skip
    solver = Solver(env, settings)
    result = solver.solve()
    if solver.policy is None:
        print(
            f"{args.library}: no solve of this task on it ({result.status}: {result.reason})",
            file=sys.stderr,
        )
        return 2
    environments = OptionEnvironments(env, solver.abstraction, solver.profile)
    plan = solver.policy.plan
    print("plan: " + " ".join(stage.option.id for stage in plan))
    missing = set(args.successors or ()) - {stage.option.id for stage in plan[1:]}
    if missing:
        print(
            f"{args.library}: the plan solved on it takes over into none of "
            f"{', '.join(sorted(missing))}",
            file=sys.stderr,
        )
        return 2
    print(
        "| pair | check | copy, rest | copy, rest (2) | copy, chained | own, rest | own, chained |"
    )
    print("|---|---|---|---|---|---|---|")
    for i in range(1, len(plan)):
        previous, stage = plan[i - 1], plan[i]
        if args.successors is not None and stage.option.id not in args.successors:
            continue
        entry = solver.library[stage.option.id]
        record = entry.handovers.get(previous.option.id) or {}
        copied = bool(record.get("policy_file"))
        if not args.all and not copied:
            continue

        rest = [
            (arrival_states(environments.make(previous.reward, seed=s), previous.policy), s + 10)
            for s in (9001, 9002)
        ]
        copy_rest = [_success(environments, stage, stage.policy, args.episodes, *r) for r in rest]
        # without a copy the stage acts with the option's own policy: its columns are the same
        own = load_model(solver.library.root / entry.policy_file) if copied else None
        own_rest = (
            copy_rest[0]
            if own is None
            else _success(environments, stage, own, args.episodes, *rest[0])
        )
        copy_chained = own_chained = None
        if i >= 2:
            upstream = plan[i - 2]
            handed = arrival_states(environments.make(upstream.reward, seed=9100), upstream.policy)
            delivering = environments.make(
                previous.reward, seed=9101, arrivals=handed, arrival_share=1.0
            )
            chained = (arrival_states(delivering, previous.policy), 9102)
            copy_chained = _success(environments, stage, stage.policy, args.episodes, *chained)
            own_chained = (
                copy_chained
                if own is None
                else _success(environments, stage, own, args.episodes, *chained)
            )
        cells = [
            _percent(record.get("success_rate")),
            *(_percent(share) for share in copy_rest),
            _percent(copy_chained),
            _percent(own_rest),
            _percent(own_chained),
        ]
        print(
            f"| {previous.option.id} > {stage.option.id} | " + " | ".join(cells) + " |", flush=True
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
