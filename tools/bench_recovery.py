"""Recovery during execution, measured side by side: the same composed policy executed with and
without recovery on the same episodes, beside RRT-replan with the same follower.

    python tools/bench_recovery.py run --robot limo --env s1 --tasks 0-4 [--budget 600]
    python tools/bench_recovery.py run --robot husky --env l1 --tasks 0-4 --budget 1800
    python tools/bench_recovery.py run --robot limo --env s1 --plan-success 0.9 \
        --library runs/recovery-library-derived
    python tools/bench_recovery.py report

``run`` solves each task once with SHARP (the default profile, one option library per robot and
map, so later tasks reuse the options of earlier ones), then executes the composed policy on the
task's episodes 0..19 twice, without recovery (the paper's composed policy) and with it (at most
``--recoveries`` per execution), and runs RRT-replan on the same task with the same budget. Every
task is one line of ``results.jsonl`` (with the commit), so a killed run resumes where it
stopped. ``--plan-success`` solves with leg targets derived from the plan's length instead of
the fixed 90 % (its own line, beside the fixed one; give it its own ``--library``). ``report``
writes ``README.md`` with the table from those lines, in ``--dir`` (default
``docs/results/recovery``).
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import torch

from sharp_mj import tasks
from sharp_mj.baselines.methods import solve as solve_method
from sharp_mj.bench.harness import BenchError, append_result, read_results
from sharp_mj.core.exceptions import SharpError
from sharp_mj.learning.profile import PROFILES
from sharp_mj.options.endpoints import ENDPOINT_KINDS
from sharp_mj.planning.composed_policy import execute
from sharp_mj.planning.result import SolveResult, record_executions
from sharp_mj.planning.solver import Solver, SolveSettings
from sharp_mj.replay.metadata import git_describe

ROOT = Path(__file__).resolve().parents[1]
EXECUTIONS = 20


def _tasks(value: str) -> list[int]:
    if "-" in value:
        low, high = value.split("-", 1)
        return list(range(int(low), int(high) + 1))
    return [int(v) for v in value.split(",")]


def _executions(result: SolveResult) -> dict[str, Any]:
    runs = result.executions
    recoveries = [r for e in runs for r in e.get("recoveries", ())]
    return {
        "success_rate": result.success_rate,
        "mean_steps": result.mean_steps,
        "statuses": dict(Counter(e["status"] for e in runs)),
        "recoveries": len(recoveries),
        "recovered_executions": sum(bool(e.get("recoveries")) for e in runs),
        "recoveries_by_reason": dict(Counter(r["reason"] for r in recoveries)),
        "successes": [bool(e["success"]) for e in runs],
        # where the failed executions ended: their last option, by status
        "failed_in": dict(
            Counter(
                f"{e['status']} in {e['option_sequence'][-1]}" for e in runs if not e["success"]
            )
        ),
        "time_s": result.stage_times_s.get("execution"),
    }


def run_task(args: argparse.Namespace, task: int, commit: str | None) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"task_id": task, "seed": args.seed}
    if args.noise is not None:
        kwargs["noise"] = args.noise
    settings = SolveSettings(
        budget_s=args.budget,
        executions=0,
        seed=args.seed,
        library_dir=Path(args.library),
        recoveries=0,
        plan_success=args.plan_success,
        options=args.options,
        profile=args.profile,
    )
    env = tasks.load(args.robot, args.env, task_kwargs=kwargs)
    solver = Solver(env, settings, progress=lambda m: print(f"  {m}", flush=True))
    solved = solver.solve()
    line: dict[str, Any] = {
        "key": _key(args, task),
        "commit": commit,
        "plan_success": args.plan_success,
        "options": args.options,
        "profile": solver.profile.name,
        "robot": args.robot,
        "env": args.env,
        "task": task,
        "noise": env.task.noise.delta,
        "budget_s": args.budget,
        "recoveries_allowed": args.recoveries,
        "sharp": {
            "status": solved.status,
            "reason": solved.reason,
            "time_to_policy_s": solved.time_to_policy_s,
            "options_in_plan": solved.options_in_plan,
            "options_learned": len(solved.options_learned),
            "options_reused": len(solved.options_reused),
        },
    }
    policy = solver.policy
    if policy is not None:
        recovery = solver.recovery()
        recovery.limit = args.recoveries
        for name, how in (("without", None), ("with", recovery)):
            outcome = SolveResult(status="solved")
            record_executions(
                outcome,
                env,
                lambda e, how=how: execute(policy, e, recovery=how),
                executions=EXECUTIONS,
            )
            line[name] = _executions(outcome)
        pairs = list(zip(line["without"]["successes"], line["with"]["successes"], strict=True))
        line["success_to_failure"] = sum(a and not b for a, b in pairs)
        line["failure_to_success"] = sum(b and not a for a, b in pairs)
    rrt_env = tasks.load(args.robot, args.env, task_kwargs=kwargs)
    rrt = solve_method(
        "rrt-replan", rrt_env, SolveSettings(budget_s=args.budget, executions=EXECUTIONS)
    )
    line["rrt_replan"] = {
        "status": rrt.status,
        "success_rate": rrt.success_rate,
        "time_to_policy_s": rrt.time_to_policy_s,
        "mean_steps": rrt.mean_steps,
    }
    return line


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(1)
    out = Path(args.dir) / "results.jsonl"
    done = {r["key"] for r in read_results(out, repair=True)}
    commit = git_describe()  # the code this process runs, whatever is committed while it does
    for task in _tasks(args.tasks):
        key = _key(args, task)
        if key in done:
            print(f"{key}: in {out}, skipped")
            continue
        t = time.monotonic()
        print(f"{key}: solving", flush=True)
        line = run_task(args, task, commit)
        line["wall_s"] = time.monotonic() - t
        append_result(out, line)
        print(f"{key}: {_row(line)}", flush=True)
    return 0


def _key(args: argparse.Namespace, task: int) -> str:
    key = f"{args.robot}/{args.env}/{task}/noise={args.noise}"
    if args.options != "centroid":
        key = f"{key}/options={args.options}"
    if args.plan_success is not None:
        key = f"{key}/plan_success={args.plan_success}"
    return key if args.profile is None else f"{key}/profile={args.profile}"


def _rate(part: dict[str, Any] | None) -> str:
    return "-" if part is None else f"{part['success_rate']:.0%}"


def _target(line: dict[str, Any]) -> str:
    success = line.get("plan_success")
    return "90 %" if success is None else f"derived, P = {success:g}"


def _row(line: dict[str, Any]) -> str:
    sharp = line["sharp"]
    ttp = sharp["time_to_policy_s"]
    ttp_text = "-" if ttp is None or ttp != ttp else f"{ttp:.0f}"  # NaN: no policy
    plan = len(sharp["options_in_plan"]) or "-"
    with_ = line.get("with")
    recov = "-" if with_ is None else f"{with_['recoveries']} ({with_['recovered_executions']})"
    flips = "-" if with_ is None else f"{line['success_to_failure']} / {line['failure_to_success']}"
    rrt = line["rrt_replan"]
    return (
        f"| {line['robot']} | {line['env']} | {line['task']} | {line['noise']:g} | "
        f"{_target(line)} | {line.get('options', 'centroid')} | {line.get('profile', '-')} | "
        f"{sharp['status']} | {plan} | {ttp_text} | {_rate(line.get('without'))} | "
        f"{_rate(with_)} | {recov} | {flips} | {_rate(rrt)} | {rrt['time_to_policy_s']:.1f} | "
        f"{_failed_in(line.get('without'))} |"
    )


def _failed_in(part: dict[str, Any] | None) -> str:
    """Where the executions without recovery failed, most often first (``-``: not recorded)."""
    if part is None or "failed_in" not in part:
        return "-"
    where = sorted(part["failed_in"].items(), key=lambda kv: (-kv[1], kv[0]))
    return ", ".join(f"{k} x{n}" for k, n in where) or "none"


def report(args: argparse.Namespace) -> int:
    folder = Path(args.dir)
    if not (folder / "results.jsonl").is_file():
        raise BenchError(f"{folder / 'results.jsonl'}: no results to report")
    runs = read_results(folder / "results.jsonl")
    commits = sorted({str(r.get("commit")) for r in runs})
    lines = [
        "# Composed policies with and without recovery, beside RRT-replan",
        "",
        "Generated by `python tools/bench_recovery.py report` from `results.jsonl` "
        f"({len(runs)} tasks; commits {', '.join(commits)}). Each task: one SHARP solve "
        "(default profile, one library per robot, map, noise and option set, filled by the tasks in the "
        "order of `results.jsonl`), its composed policy "
        f"executed on the task's episodes 0..{EXECUTIONS - 1} without recovery and with it "
        "(the same episodes: the same start perturbations and noise), and RRT-replan with the "
        "same follower and budget. *Recoveries*: in all (executions with one). *Flips*: "
        "executions that succeed without recovery and fail with it / fail without and "
        "succeed with it. *Failed in*: the status and the active option at the end of each "
        "failed execution without recovery (recorded from 2026-12-24 on). *Leg target*: 90 % for every option (the fixed rule) or derived "
        "from the plan's length for a composed success P (`--plan-success P`, docs/planning.md). "
        "*Option set*: centroid or interface options (`--options`, the paper's Def. 5 and 7). "
        "*Profile*: the learning profile of the solve (`--profile`; `-`: the robot's default, not "
        "recorded before 2026-12-24).",
        "",
        "| robot | map | task | noise | leg target | option set | profile | SHARP | options | time to policy [s] | without "
        "recovery | with recovery | recoveries | flips | RRT-replan | RRT time [s] | failed in |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = sorted(
        runs,
        key=lambda r: (
            r["robot"],
            r["env"],
            r["task"],
            _target(r),
            r.get("options", "centroid"),
            r.get("profile", ""),
        ),
    )
    lines += [_row(r) for r in order]
    (folder / "README.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {folder / 'README.md'}")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="solve, execute with and without recovery, RRT-replan")
    r.add_argument("--robot", required=True)
    r.add_argument("--env", required=True)
    r.add_argument("--tasks", default="0-4", help="e.g. 0-4 or 0,2")
    r.add_argument("--budget", type=float, default=600.0, help="per task and method [s]")
    r.add_argument("--noise", type=float, default=None, help="noise delta (default: the robot's)")
    r.add_argument("--recoveries", type=int, default=3, help="per execution")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument(
        "--plan-success",
        type=float,
        default=None,
        help="derive each leg's target from this composed success (default: 90 %% per option)",
    )
    r.add_argument(
        "--options",
        choices=ENDPOINT_KINDS,
        default="centroid",
        help="the option set SHARP solves with (give interface options their own --library)",
    )
    r.add_argument(
        "--profile",
        choices=sorted(PROFILES),
        default=None,
        help="the learning profile SHARP solves with (default: the robot's; its own --library)",
    )
    r.add_argument("--library", default="runs/recovery-library")
    r.set_defaults(func=run)
    p = sub.add_parser("report", help="write README.md from results.jsonl")
    p.set_defaults(func=report)
    for command in (r, p):
        command.add_argument("--dir", default=str(ROOT / "docs/results/recovery"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return int(args.func(args))
    except SharpError as error:
        print(f"bench_recovery: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
