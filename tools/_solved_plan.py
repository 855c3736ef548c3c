"""What the tools that look into a solved plan share: the task solved again on an earlier solve's
library, its stages evaluated from given states, and a predecessor's arrivals along the plan."""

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
from sharp_mj.learning.policy_action import Policy
from sharp_mj.learning.profile import PROFILES
from sharp_mj.planning.composed_policy import ComposedPolicy, Stage
from sharp_mj.planning.handover_checks import OptionEnvironments
from sharp_mj.planning.solver import Solver, SolveSettings
from sharp_mj.tasks.environment import SharpEnvironment

REUSE_BUDGET_S = 120.0  # a reused plan takes seconds; the budget stops any learning

State = NDArray[np.float64]


def add_solve_arguments(parser: argparse.ArgumentParser) -> None:
    """The task and the earlier solve's library and settings."""
    parser.add_argument("--robot", required=True)
    parser.add_argument("--env", required=True)
    parser.add_argument("--task", type=int, required=True)
    parser.add_argument("--library", type=Path, required=True)
    parser.add_argument("--noise", type=float, default=None)
    parser.add_argument("--plan-success", type=float, default=None)
    parser.add_argument(
        "--profile", choices=sorted(PROFILES), default=None, help="the earlier solve's"
    )


def solve_on_library(
    args: argparse.Namespace, *, budget_s: float = REUSE_BUDGET_S
) -> tuple[SharpEnvironment, Solver, ComposedPolicy] | None:
    """The task of ``args`` solved on ``args.library`` without executions, with its composed
    policy; ``None`` (the problem said in one line on stderr) where the folder is missing or
    nothing was solved."""
    if not args.library.is_dir():
        print(f"{args.library}: no such library folder", file=sys.stderr)
        return None
    kwargs = {"seed": 0, "task_id": args.task}
    if args.noise is not None:
        kwargs["noise"] = args.noise
    env = tasks.load(args.robot, args.env, task_kwargs=kwargs)
    settings = SolveSettings(
        budget_s=budget_s, executions=0, library_dir=args.library,
        plan_success=args.plan_success, profile=args.profile,
    )  # fmt: skip
    solver = Solver(env, settings)
    result = solver.solve()
    if solver.policy is None:
        print(
            f"{args.library}: no solve of this task on it ({result.status}: {result.reason})",
            file=sys.stderr,
        )
        return None
    return env, solver, solver.policy


def success_from(
    environments: OptionEnvironments, stage: Stage, policy: Policy, states: list[State], *,
    episodes: int, seed: int,
) -> float | None:  # fmt: skip
    """Success of ``policy`` in ``stage``'s option task, every episode from one of ``states``
    (``None`` without any)."""
    if not states:
        return None
    env = environments.make(stage.reward, seed=seed, arrivals=states, arrival_share=1.0)
    return evaluate(policy, env, episodes).success_rate


def chained_arrivals(
    environments: OptionEnvironments, upstream: Stage, previous: Stage
) -> list[State]:
    """Where ``previous`` hands over as it runs after ``upstream`` started at rest: one level
    of the chain, as a handover check takes the arrivals of a pair reused from the library."""
    handed = arrival_states(environments.make(upstream.reward, seed=9100), upstream.policy)
    delivering = environments.make(previous.reward, seed=9101, arrivals=handed, arrival_share=1.0)
    return arrival_states(delivering, previous.policy)
