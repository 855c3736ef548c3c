"""``sharp solve``: run SHARP (Algorithm 1) or a baseline on one task and execute its policy."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from sharp_mj.core.exceptions import TaskError
from sharp_mj.core.files import atomic_write_text, writable_file, writable_folder
from sharp_mj.learning.profile import PROFILES


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None
    if len(values) not in (2, 3):
        raise argparse.ArgumentTypeError(f"expected X,Y or X,Y,YAW, got {text!r}")
    return values


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "solve",
        help="learn a composed policy for one task with SHARP (or a baseline) and execute it",
    )
    p.add_argument(
        "--method",
        choices=("sharp", "sharp-prior", "sac", "rrt-replan", "rrt-replan-paper"),
        default="sharp",
        help="SHARP, flat SAC or RRT-replan (with the path follower, or the plan's "
        "configurations in sequence as in the paper; docs/baselines.md)",
    )
    p.add_argument("--robot", default="husky")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--env", help="environment name (s1, s2, l1, l2, l3)")
    where.add_argument("--map", type=Path, help="a ROS map YAML file (with --start and --goal)")
    p.add_argument("--task", type=int, default=None, help="task id of the environment (0-4)")
    p.add_argument("--start", type=_floats, help="X,Y[,YAW] with --map")
    p.add_argument("--goal", type=_floats, help="X,Y[,YAW] with --map")
    p.add_argument("--options", choices=("centroid", "interface"), default="centroid")
    p.add_argument(
        "--profile",
        choices=tuple(PROFILES),
        default=None,
        help="option learning profile (default: the robot's: fast-nstep-confirmed for the Limo, "
        "fast-nstep for the other bases, fast for an arm; docs/option_learning.md)",
    )
    p.add_argument(
        "--reward",
        choices=("paper", "arc_length", "potential"),
        default=None,
        help="pseudo-reward variant (default: paper; potential with --profile prior)",
    )
    p.add_argument(
        "--radius",
        type=float,
        default=None,
        help="threshold distance t of the option sets [m] (default: 0.5, an arm's 0.1)",
    )
    p.add_argument("--noise", type=float, default=None, help="noise delta (default: the robot's)")
    p.add_argument("--budget", type=float, default=None, help="wall-clock budget [s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--executions", type=int, default=20)
    p.add_argument(
        "--min-success",
        type=float,
        default=0.5,
        help="options whose learned policy evaluates below this are planned around",
    )
    p.add_argument(
        "--no-handover",
        action="store_true",
        help="skip checking options from the states their predecessor hands over",
    )
    p.add_argument(
        "--paper-estimates",
        action="store_true",
        help="A* estimates options not learned yet by distance alone, as the paper does "
        "(default: calibrated by the map's learned options: their median cost / estimate "
        "and mean failure cost)",
    )
    p.add_argument(
        "--learn-at-once",
        action="store_true",
        help="run SAC on a new option as soon as its starting policy falls short of the "
        "criterion (default: plan again with its measured success first, and learn it where "
        "the new plan keeps it)",
    )
    p.add_argument(
        "--failure-cost",
        type=float,
        default=1000.0,
        help="A* charges a learned option this times -ln(its success) steps (0: mean steps only)",
    )
    p.add_argument(
        "--recoveries",
        type=int,
        default=3,
        help="times one execution may plan again from where the robot is, over the library's "
        "options, after a drift or an option without progress (0: never, the paper's "
        "composed policy)",
    )
    p.add_argument(
        "--plan-success",
        type=float,
        default=None,
        metavar="P",
        help="hold each leg of a plan of L legs to P ** (1/L) instead of 90 %% (its learning, "
        "handover checks and evaluations; docs/planning.md), P in (0, 1)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes that learn the options of a plan concurrently",
    )
    p.add_argument(
        "--eval-workers",
        default="auto",
        help="worker processes that run part of each evaluation's episodes "
        "(auto: one fewer than the available cores, at most 3; 0: none)",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="where --workers learn: local processes or Ray (the ray extra)",
    )
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument(
        "--prior",
        type=Path,
        default=None,
        help="option prior for --profile prior (default: shipped)",
    )
    p.add_argument("--library", type=Path, default=Path("runs/library"))
    p.add_argument("--weights", type=Path, default=None, help="critical-region predictor weights")
    p.add_argument("--json", type=Path, default=None, help="write the result here")
    p.add_argument("--record-dir", type=Path, default=Path("runs/recordings"))
    p.add_argument("--record-all", action="store_true", help="record every training episode")
    p.add_argument("--no-record", action="store_true", help="write no recording files")
    p.set_defaults(func=run)


def _task_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    kwargs: dict[str, Any] = {"seed": args.seed}
    if args.noise is not None:
        kwargs["noise"] = args.noise
    if args.map is not None:
        if args.start is None or args.goal is None or args.task is not None:
            raise TaskError("--map needs --start X,Y[,YAW] and --goal X,Y[,YAW] (and no --task)")
        kwargs["start"], kwargs["goal"] = args.start, args.goal
    else:
        if args.start is not None or args.goal is not None:
            raise TaskError("--start/--goal go with --map; with --env give --task")
        kwargs["task_id"] = 0 if args.task is None else args.task
    return kwargs


def evaluation_workers(value: str) -> int:
    """``--eval-workers``: a count, or ``auto`` (one fewer than this process's cores, at most 3:
    this process runs a share of every evaluation too)."""
    if value == "auto":
        return max(0, min(3, len(os.sched_getaffinity(0)) - 1))
    try:
        n = int(value)
    except ValueError:
        n = -1
    if n < 0:
        raise TaskError(f"--eval-workers must be 'auto' or a count >= 0, got {value!r}")
    return n


def run(args: argparse.Namespace) -> int:
    from sharp_mj import tasks
    from sharp_mj.baselines.methods import solve
    from sharp_mj.planning.solver import SolveSettings
    from sharp_mj.replay import metadata_for, new_run_id, open_run_recorder

    env = tasks.load(
        args.robot, args.map if args.map is not None else args.env, task_kwargs=_task_kwargs(args)
    )
    # Output paths are checked before the solve, whose result must not be lost at its end.
    writable_folder(args.library, "option library")
    if args.json is not None:
        writable_file(args.json, "result")
    if not args.no_record:
        writable_folder(args.record_dir, "recordings")
    if not 0.0 <= args.min_success <= 1.0:
        raise TaskError(f"--min-success must lie in [0, 1], got {args.min_success}")
    if args.failure_cost < 0:
        raise TaskError(f"--failure-cost must not be negative, got {args.failure_cost}")
    if args.workers < 1:
        raise TaskError(f"--workers must be at least 1, got {args.workers}")
    if args.recoveries < 0:
        raise TaskError(f"--recoveries must not be negative, got {args.recoveries}")
    if args.plan_success is not None and not 0.0 < args.plan_success < 1.0:
        raise TaskError(f"--plan-success must lie in (0, 1), got {args.plan_success}")
    eval_workers = evaluation_workers(args.eval_workers)
    settings = SolveSettings(
        options=args.options,
        radius=args.radius,
        profile=args.profile,
        reward=args.reward,
        budget_s=args.budget,
        executions=args.executions,
        min_success=args.min_success,
        handover=not args.no_handover,
        calibrate_estimates=not args.paper_estimates,
        defer_learning=not args.learn_at_once,
        workers=args.workers,
        evaluation_workers=eval_workers,
        backend=args.backend,
        ray_address=args.address,
        recoveries=args.recoveries,
        plan_success=args.plan_success,
        failure_cost=args.failure_cost,
        seed=args.seed,
        library_dir=args.library,
        weights=args.weights,
        prior=args.prior,
    )
    name = args.env or Path(args.map).stem
    run_id = new_run_id(f"{args.method}-{args.robot}-{name}")
    metadata = metadata_for(
        env,
        solver=_settings_json(settings) | {"method": args.method},
        command=" ".join(sys.argv[1:]),
    )
    start = time.monotonic()

    def progress(message: str) -> None:
        print(f"[{time.monotonic() - start:7.1f} s] {message}", flush=True)

    with open_run_recorder(
        args.record_dir,
        run_id,
        metadata,
        world=env.physics.world,
        record_all=args.record_all,
        enabled=not args.no_record,
    ) as recorder:
        result = solve(args.method, env, settings, recorder=recorder, progress=progress)
        recorder.finish(result.to_json())
    _summary(result)
    if not args.no_record:
        base = args.record_dir / run_id
        print(f"recordings: {base}.rrd and {base}.mcap")
        print(f"  open with: rerun {base}.rrd   (or the .mcap in Foxglove; sharp replay --help)")
    if args.json is not None:
        atomic_write_text(args.json, json.dumps(result.to_json(), indent=1))
        print(f"wrote {args.json}")
    return 0 if result.status == "solved" else 1


def _settings_json(settings: Any) -> dict[str, Any]:
    from dataclasses import asdict

    return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(settings).items()}


def _summary(result: Any) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"{result.method}: {result.status}" + (f" ({result.reason})" if result.reason else "")
    )
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_row("success rate", f"{result.success_rate:.0%} of {len(result.executions)}")
    table.add_row("mean steps (successful)", f"{result.mean_steps:.1f}")
    table.add_row("time to policy [s]", f"{result.time_to_policy_s:.1f}")
    table.add_row("options in plan", str(len(result.options_in_plan)))
    table.add_row(
        "options learned / reused", f"{len(result.options_learned)} / {len(result.options_reused)}"
    )
    for stage, seconds in result.stage_times_s.items():
        table.add_row(f"  {stage} [s]", f"{seconds:.1f}")
    Console().print(table)
