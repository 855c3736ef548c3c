"""``sharp bench``: run a benchmark grid (resumable), and ``sharp bench report`` on its results."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from sharp_mj.core.exceptions import TaskError


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "bench",
        help="compare SHARP, flat SAC and RRT-replan on a grid of tasks (resumable)",
        description="Run method x robot x environment x noise x trial x task; each finished run "
        "is appended to the results file, and runs already there are skipped. "
        "'sharp bench report RESULTS.jsonl -o DIR' draws the figures.",
    )
    p.add_argument("--methods", nargs="+", default=["sharp", "sac", "rrt-replan"])
    p.add_argument("--robots", nargs="+", default=["husky"])
    p.add_argument("--envs", nargs="+", default=["s1"])
    p.add_argument("--tasks", nargs="+", type=int, default=None, help="default: the profile's")
    p.add_argument("--trials", type=int, default=None, help="default: the profile's")
    p.add_argument(
        "--noise",
        nargs="+",
        default=["default"],
        help="noise levels: 'default', multiples like '0x' '2x', or deltas like '0.5'",
    )
    p.add_argument("--profile", default="standard", help="quick, standard or paper")
    p.add_argument("--out", type=Path, default=Path("runs/bench"), help="libraries, recordings")
    p.add_argument("--results", type=Path, default=None, help="default: OUT/results.jsonl")
    p.add_argument("--workers", type=int, default=1, help="runs at a time (one core each)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--no-record", action="store_true", help="write no recordings")
    p.set_defaults(func=run)
    sub = p.add_subparsers(dest="bench_command")
    r = sub.add_parser("report", help="plots and a markdown table from a results file")
    r.add_argument("results_file", type=Path)
    r.add_argument("-o", "--output", type=Path, required=True)
    r.set_defaults(func=report)


def run(args: argparse.Namespace) -> int:
    from sharp_mj.bench.harness import bench_profile, grid, run_bench

    if args.workers < 1:
        raise TaskError(f"--workers must be >= 1, got {args.workers}")
    profile = bench_profile(args.profile)
    cells = grid(
        methods=args.methods,
        robots=args.robots,
        envs=args.envs,
        profile=profile,
        noises=args.noise,
        tasks=args.tasks,
        trials=args.trials,
    )
    results = args.results or args.out / "results.jsonl"
    print(f"{len(cells)} runs, profile {profile.name}; results in {results}", flush=True)
    view = _LiveView()
    try:
        state = run_bench(
            cells,
            results,
            out_dir=args.out,
            workers=args.workers,
            backend=args.backend,
            address=args.address,
            record=not args.no_record,
            on_update=view.update,
        )
    finally:
        view.stop()
    print(
        f"finished {state.finished}, skipped {state.skipped} already in {results}; "
        f"report: sharp bench report {results} -o DIR"
    )
    return 0


class _LiveView:
    """A live table of finished / running / queued runs (rich)."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.live import Live

        self.console = Console()
        self.live = Live(console=self.console, refresh_per_second=1, transient=True)
        self.live.start()

    def update(self, state: Any, line: dict[str, Any] | None) -> None:
        from rich.table import Table

        if line is not None:
            rate = f"{line['success_rate']:.0%}" if line["status"] == "solved" else "-"
            self.console.print(
                f"{line['key']}: {line['status']}, time to policy "
                f"{line['time_to_policy_s']:.1f} s, success {rate}, wall {line['wall_s']:.0f} s"
            )
        table = Table(
            title=f"finished {state.finished + state.skipped} / running {len(state.running)}"
            f" / queued {state.queued} (of {state.total})"
        )
        table.add_column("running")
        table.add_column("for [s]", justify="right")
        now = time.monotonic()
        for key, since in state.running.items():
            table.add_row(key, f"{now - since:.0f}")
        self.live.update(table)

    def stop(self) -> None:
        self.live.stop()


def report(args: argparse.Namespace) -> int:
    from sharp_mj.bench.harness import read_results
    from sharp_mj.bench.report import write_report

    if not args.results_file.exists():
        raise TaskError(f"no results file {args.results_file}")
    for path in write_report(read_results(args.results_file), args.output):
        print(f"wrote {path}")
    return 0
