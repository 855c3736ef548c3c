"""Run ``sharp solve`` on tasks 0-4 of a map in sequence, sharing one option library.

Each task runs in its own process (exactly the ``sharp solve`` a user would type), so the
figures include everything from reading the map to a finished policy. The library persists
between tasks: later tasks reuse the options earlier ones learned (the paper's Fig. 5). Each
task's JSON result lands in ``<out>/<robot>-<env>-<options>/task<k>.json``; a finished task is
not run again, so an interrupted sequence resumes. The folder keeps the settings its tasks ran
with (``suite.json``); a later call with other settings is refused rather than mixed into the
same table. The table (markdown) is printed at the end and written next to the results.

    python tools/solve_suite.py --robot husky --env s1 --tasks 0 1 2 3 4
    python tools/solve_suite.py --robot point --env s1 --options interface
    python tools/solve_suite.py --robot husky --env s1 --tag paper-costs --failure-cost 0

``--report`` prints the table of what is there and runs nothing. Options this script does not
know are passed on to ``sharp solve``; ``--tag`` names the result
folder for such a variant.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from sharp_mj.core.files import atomic_write_text
from sharp_mj.learning.profile import PROFILES

SETTINGS_FILE = "suite.json"


def _row(task: int, result: dict[str, Any], wall_s: float) -> str:
    steps = result.get("mean_steps", math.nan)
    steps_text = "-" if steps is None or not math.isfinite(steps) else f"{steps:.0f}"
    learned = len(result.get("options_learned", []))
    reused = len(result.get("options_reused", []))
    records = result.get("learning", {}).values()
    # An option whose SAC waited for a new plan that went around it was evaluated, not used.
    deferred = sum(r.get("stopped") == "deferred" for r in records)
    origins = [
        r.get("origin") or ("follower" if r.get("steps") == 0 else "learned")
        for r in records
        if r.get("stopped") != "deferred"
    ]
    how = "/".join(
        str(origins.count(k)) for k in ("zero_shot", "fine_tuned", "follower", "learned")
    ) + (f" (+{deferred} deferred)" if deferred else "")
    times = result.get("stage_times_s", {})
    floor = sum(times.get(k, 0.0) for k in FLOOR_STAGES)
    ttp = result.get("time_to_policy_s", math.nan)
    ratio = ttp / floor if floor > 0 and ttp is not None and math.isfinite(ttp) else math.nan
    return (
        f"| {task} | {result['status']} | {result.get('success_rate', 0.0):.0%} | "
        f"{steps_text} | {ttp if ttp is not None else math.nan:.0f} | "
        f"{len(result.get('options_in_plan', []))} | {learned} | {how} | {reused} | "
        f"{floor:.0f} | {ratio:.1f} | {wall_s:.0f} |"
    )


# The stages whose time is the floor of SHARP's time to policy (no option learning at all).
FLOOR_STAGES = ("abstraction", "options", "guides", "planning")
HEADER = (
    "| task | status | success (20 noisy runs) | mean steps | time to policy [s] | "
    "options in plan | learned | zero-shot/fine-tuned/follower/scratch (+ deferred) | reused | "
    "prediction+abstraction+guides+A* [s] | ratio | wall [s] |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|"
)


class SuiteError(Exception):
    """A suite folder that cannot be resumed as asked (the message names the file)."""


def _settings(args: argparse.Namespace, extra: list[str]) -> dict[str, Any]:
    """What decides a suite's results: a resumed suite must run its tasks the same way."""
    return {
        "robot": args.robot, "env": args.env, "options": args.options, "profile": args.profile,
        "seed": args.seed, "budget": args.budget, "min_success": args.min_success,
        "solve_arguments": extra,
    }  # fmt: skip


def check_settings(folder: Path, settings: dict[str, Any]) -> None:
    """Record ``settings`` in ``folder`` on its first use; refuse settings other than those
    recorded, since the tasks there ran with them (a noise level or a budget passed on to
    ``sharp solve`` does not change the folder's name)."""
    path = folder / SETTINGS_FILE
    if not path.is_file():
        atomic_write_text(path, json.dumps(settings, indent=1) + "\n")
        return
    try:
        held = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise SuiteError(f"{path}: not readable as a suite's settings ({error})") from None
    if not isinstance(held, dict):
        raise SuiteError(f"{path}: not a suite's settings (a JSON object)")
    changed = [k for k in settings if held.get(k) != settings[k]]
    if changed:
        what = "; ".join(f"{k} {held.get(k)!r} there, {settings[k]!r} asked" for k in changed)
        raise SuiteError(
            f"{path}: the folder's tasks ran with other settings ({what}); "
            "give another --tag or --out"
        )


def _result(path: Path) -> dict[str, Any]:
    try:
        result = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise SuiteError(f"{path}: not readable as a solve's result ({error})") from None
    if not isinstance(result, dict) or "status" not in result:
        raise SuiteError(f"{path}: not a solve's result (no 'status')")
    return result


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except SuiteError as error:
        print(f"solve_suite.py: error: {error}", file=sys.stderr)
        return 2


def _main(argv: list[str] | None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="husky")
    parser.add_argument("--env", default="s1")
    parser.add_argument("--tasks", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--options", choices=("centroid", "interface"), default="centroid")
    parser.add_argument(
        "--profile", choices=sorted(PROFILES), default=None, help="default: the robot's"
    )
    parser.add_argument("--budget", type=float, default=None, help="[s] per task")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--min-success", type=float, default=None, help="passed to sharp solve")
    parser.add_argument("--out", type=Path, default=Path("runs/solve_suite"))
    parser.add_argument("--no-record", action="store_true")
    parser.add_argument("--tag", default="", help="suffix of the result folder")
    parser.add_argument(
        "--report", action="store_true", help="print the table of the results there; run nothing"
    )
    args, extra = parser.parse_known_args(argv)

    folder = args.out / f"{args.robot}-{args.env}-{args.options}"
    if args.profile is not None:
        folder = folder.with_name(f"{folder.name}-{args.profile}")
    if args.min_success is not None:
        folder = folder.with_name(f"{folder.name}-min{args.min_success:g}")
    if args.tag:
        folder = folder.with_name(f"{folder.name}-{args.tag}")
    folder.mkdir(parents=True, exist_ok=True)
    if not args.report:
        check_settings(folder, _settings(args, extra))
    rows = []
    results: list[dict[str, Any]] = []
    for task in args.tasks:
        target = folder / f"task{task}.json"
        wall_file = folder / f"task{task}.wall"
        if not target.is_file() and not args.report:
            command = [
                sys.executable,
                "-m",
                "sharp_mj.cli",
                "solve",
                f"--robot={args.robot}",
                f"--env={args.env}",
                f"--task={task}",
                f"--options={args.options}",
                f"--seed={args.seed}",
                f"--library={folder / 'library'}",
                f"--json={target}",
                f"--record-dir={folder / 'recordings'}",
            ]
            if args.profile is not None:
                command.append(f"--profile={args.profile}")
            if args.budget is not None:
                command.append(f"--budget={args.budget}")
            if args.min_success is not None:
                command.append(f"--min-success={args.min_success}")
            if args.no_record:
                command.append("--no-record")
            command.extend(extra)
            print("$", " ".join(command[2:]), flush=True)
            t0 = time.perf_counter()
            subprocess.run(command, check=False)
            wall_file.write_text(f"{time.perf_counter() - t0:.1f}")
        if not target.is_file():
            print(f"task {task}: no result written", file=sys.stderr)
            continue
        wall = float(wall_file.read_text()) if wall_file.is_file() else math.nan
        results.append(_result(target))
        rows.append(_row(task, results[-1], wall))
    named = args.profile or "the robot's default"
    table = f"{args.robot} on {args.env}, {args.options} options, profile {named}\n\n"
    table += HEADER + "\n" + "\n".join(rows) + "\n"
    if results:
        total = sum(r.get("time_to_policy_s") or 0.0 for r in results)
        floor = sum(r.get("stage_times_s", {}).get(k, 0.0) for r in results for k in FLOOR_STAGES)
        table += (
            f"\nAll {len(results)} tasks: time to policy {total:.0f} s, floor {floor:.0f} s, "
            f"ratio {total / floor if floor > 0 else math.nan:.1f}\n"
        )
    (folder / "table.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
