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

from _solved_plan import add_solve_arguments, chained_arrivals, solve_on_library, success_from

from sharp_mj.learning.handover import arrival_states
from sharp_mj.learning.policy import load_model
from sharp_mj.planning.handover_checks import OptionEnvironments


def _percent(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:g} %"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_solve_arguments(parser)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--all", action="store_true", help="every pair, not only fine-tuned ones")
    parser.add_argument(
        "--successors", nargs="+", default=None, help="only the pairs into these options"
    )
    args = parser.parse_args(argv)
    solved = solve_on_library(args)
    if solved is None:
        return 2
    env, solver, policy = solved
    environments = OptionEnvironments(env, solver.abstraction, solver.profile)
    plan = policy.plan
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
        copy_rest = [
            success_from(environments, stage, stage.policy, states, episodes=args.episodes, seed=s)
            for states, s in rest
        ]
        # without a copy the stage acts with the option's own policy: its columns are the same
        own = load_model(solver.library.root / entry.policy_file) if copied else None
        own_rest = (
            copy_rest[0]
            if own is None
            else success_from(
                environments, stage, own, rest[0][0], episodes=args.episodes, seed=rest[0][1]
            )
        )
        copy_chained = own_chained = None
        if i >= 2:
            chained = chained_arrivals(environments, plan[i - 2], previous)
            copy_chained = success_from(
                environments, stage, stage.policy, chained, episodes=args.episodes, seed=9102
            )
            own_chained = (
                copy_chained
                if own is None
                else success_from(
                    environments, stage, own, chained, episodes=args.episodes, seed=9102
                )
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
