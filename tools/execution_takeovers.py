"""Where the executions of a solved plan fail, and whether each stage's option task sees the
states in which an execution hands it over.

    python tools/execution_takeovers.py --robot limo --env l1 --task 0 --library LIB \
        [--profile P] [--executions 60] [--episodes 40] [--stages ID ...] [--plan ID ...]

Solves the task on the library (an earlier solve's: everything is reused; an empty folder: the
task is solved from nothing within ``--budget``, as a solve with the same settings; ``--plan``:
these abstract options are the plan, where a search on the solved library finds another), runs
the composed policy, with the solve's recoveries, ``--executions`` times on the real task (its
episodes 0, 1, ...: the solve's own executions first; the first ``--repeat`` again, to show
that an execution depends on its episode's seeds alone), keeps the physics state at every
take-over, and prints

* per stage: the executions that reached it and those that ended in it, by status;
* for each stage that ended executions (or each of ``--stages``), from the states the
  executions handed it over in: the real task continued from each (``--continuations`` fresh
  noise streams, no recovery), the share reaching the goal and the share ending in the stage;
  its option task (``--episodes`` episodes) from them all and from the failed executions' alone;
  then its option task from its predecessor's arrivals chained from the predecessor's own
  predecessor as a handover check takes them (``chained``), from its own start distribution
  (``own start``), and the library's record of the pair (``check``).

Where the option task from the executions' take-overs agrees with the real task continued from
them, the option task is what an execution runs and a difference lies in the start states or
in the number of episodes; where it does not, the option task differs from the execution.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import collections
import sys
from collections.abc import Callable, Sequence
from typing import Any

from _solved_plan import (
    REUSE_BUDGET_S,
    State,
    add_solve_arguments,
    chained_arrivals,
    solve_on_library,
    success_from,
)

from sharp_mj.learning.evaluation import evaluate
from sharp_mj.planning.composed_policy import ComposedPolicy, Stage, execute
from sharp_mj.planning.handover_checks import OptionEnvironments
from sharp_mj.planning.high_level_plan import HighLevelPlan
from sharp_mj.planning.replanning import Replanning
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.reach import Status


def _percent(share: float | None) -> str:
    return "-" if share is None else f"{100 * share:.1f} %"


def _continued(
    policy: ComposedPolicy,
    env: SharpEnvironment,
    stages: Sequence[Stage],
    states: list[State],
    *,
    per_state: int,
    first_episode: int,
) -> tuple[float, float] | None:
    """The real task continued with ``stages`` from each of ``states`` (``per_state`` fresh
    noise streams each, no recovery): the share that reaches the goal, and the share that ends
    in the first of ``stages``."""
    if not states:
        return None
    reached = ended_first = 0
    first = stages[0].option.id
    episode = first_episode
    for state in states:
        for _ in range(per_state):
            env.task.set_next_episode(episode)
            episode += 1
            env.reset()
            env.physics.set_state(state)
            policy.follow(stages)
            active = first
            while True:
                ts = env.step(policy.action(env.physics.configuration()))
                if ts.last():
                    break
                q = env.physics.configuration()
                policy.update(q)
                active = policy.active.option.id
                if policy.drifted(q):
                    env.abort(Status.DRIFT)
                    break
            reached += env.status is Status.REACHED_GOAL
            ended_first += env.status is not Status.REACHED_GOAL and active == first
    runs = len(states) * per_state
    return reached / runs, ended_first / runs


def _given_plan(ids: list[str]) -> Callable[[Replanning, Any], HighLevelPlan | None]:
    """A replacement of :meth:`Replanning.next_plan` that plans ``ids`` (then nothing)."""
    used = [False]

    def next_plan(rules: Replanning, astar: Any) -> HighLevelPlan | None:
        if used[0]:
            return None
        used[0] = True
        by_id = {option.id: option for option in astar.args[0]}
        unknown = [i for i in ids if i not in by_id]
        if unknown:
            print(f"--plan: no options {', '.join(unknown)} on this map", file=sys.stderr)
            raise SystemExit(2)
        return HighLevelPlan(tuple(by_id[i] for i in ids), 0.0)

    return next_plan


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_solve_arguments(parser)
    parser.add_argument("--budget", type=float, default=REUSE_BUDGET_S)
    parser.add_argument("--executions", type=int, default=60)
    parser.add_argument("--episodes", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=20, help="executions run a second time")
    parser.add_argument(
        "--continuations", type=int, default=2, help="the real task from each take-over, times"
    )
    parser.add_argument("--stages", nargs="+", default=None, help="options to evaluate")
    parser.add_argument("--plan", nargs="+", default=None, help="the plan's abstract options")
    args = parser.parse_args(argv)
    if args.plan is not None:
        Replanning.next_plan = _given_plan(args.plan)  # type: ignore[method-assign]
    solved = solve_on_library(args, budget_s=args.budget)
    if solved is None:
        return 2
    env, solver, policy = solved
    plan = policy.plan
    ids = [stage.option.id for stage in plan]
    print("plan: " + " ".join(ids))
    missing = set(args.stages or ()) - set(ids)
    if missing:
        print(
            f"{args.library}: the plan holds none of {', '.join(sorted(missing))}", file=sys.stderr
        )
        return 2

    # every take-over of every execution: option id -> [(execution, state)]
    takeovers: dict[str, list[tuple[int, State]]] = collections.defaultdict(list)
    current = [0]
    label = env.set_option

    def spy(option_id: str | None) -> None:
        if option_id is not None and option_id != plan[0].option.id:
            takeovers[option_id].append((current[0], env.physics.state()))
        label(option_id)

    env.set_option = spy  # type: ignore[method-assign]
    recovery = solver.recovery() if solver.settings.recoveries > 0 else None
    env.task.set_next_episode(0)
    ended: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    failed: set[int] = set()
    skipped = 0  # executions whose stages are not a prefix of the plan
    for n in range(args.executions):
        current[0] = n
        run = execute(policy, env, recovery=recovery)
        if not run.success:
            failed.add(n)
        visited = list(run.option_sequence)
        if visited != ids[: len(visited)]:
            skipped += 1
        ended[run.option_sequence[-1]][run.status] += 1
    # the same episodes again: an execution is a function of its episode's seeds alone
    env.task.set_next_episode(0)
    again = []
    for n in range(min(args.executions, args.repeat)):
        current[0] = -1 - n  # not a take-over of the first pass
        run = execute(policy, env, recovery=recovery)
        again.append(run.success)
    env.set_option = label  # type: ignore[method-assign]
    print("failed executions: " + (" ".join(str(n) for n in sorted(failed)) or "none"))
    changed = [n for n, ok in enumerate(again) if ok == (n in failed)]
    print(
        f"episodes 0-{len(again) - 1} run again: {len(changed)} changed outcome"
        + (f" ({' '.join(map(str, changed))})" if changed else "")
    )
    successes = args.executions - len(failed)
    print(
        f"\nexecutions: {successes} of {args.executions} reached the goal; {skipped} left out a stage\n"
    )
    print("| stage | reached | ended in it |")
    print("|---|---|---|")
    for i, stage in enumerate(plan):
        reached = (
            args.executions if i == 0 else len({n for n, _ in takeovers[stage.option.id] if n >= 0})
        )
        statuses = ", ".join(f"{s} {c}" for s, c in sorted(ended[stage.option.id].items()))
        print(f"| {stage.option.id} | {reached} | {statuses or '-'} |")

    environments = OptionEnvironments(env, solver.abstraction, solver.profile)
    chosen = args.stages or [sid for sid in ids if any(s != "reached_goal" for s in ended[sid])]
    print(
        "\n| stage | take-overs | task, continued | ended in it | option task | "
        "option task, failed executions' | chained | own start | check |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    for i, stage in enumerate(plan):
        if stage.option.id not in chosen:
            continue
        states = [s for n, s in takeovers[stage.option.id] if n >= 0]
        failing = [s for n, s in takeovers[stage.option.id] if n in failed]
        continued = _continued(
            policy, env, plan[i:], states, per_state=args.continuations, first_episode=10_000
        )
        cells = [
            f"{len(states)} ({len(failing)} failed)",
            _percent(None if continued is None else continued[0]),
            _percent(None if continued is None else continued[1]),
            _percent(
                success_from(
                    environments, stage, stage.policy, states, episodes=args.episodes, seed=9201
                )
            ),
            _percent(
                success_from(
                    environments, stage, stage.policy, failing, episodes=args.episodes, seed=9202
                )
            ),
        ]
        chained = None
        record = None
        if i >= 2:
            handed = chained_arrivals(environments, plan[i - 2], plan[i - 1])
            chained = success_from(
                environments, stage, stage.policy, handed, episodes=args.episodes, seed=9203
            )
        if i >= 1:
            record = solver.library[stage.option.id].handovers.get(plan[i - 1].option.id)
        own = evaluate(stage.policy, environments.make(stage.reward, seed=9204), args.episodes)
        cells += [
            _percent(chained),
            _percent(own.success_rate),
            _percent(None if record is None else record.get("success_rate")),
        ]
        print(f"| {stage.option.id} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
