"""``sharp``: the command-line interface of sharp-mj.

Every subcommand turns the library's errors into one clear line on stderr and exit code 2; no
traceback reaches the user for bad input.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

from sharp_mj.core.exceptions import SharpError

Command = Callable[[argparse.Namespace], int]

# Modules that add subcommands: each has ``register(subparsers)``, which adds its parsers and sets
# ``func`` on them.
_SUBCOMMAND_MODULES: tuple[str, ...] = (
    "sharp_mj.replay.cli",
    "sharp_mj.cli.predictor",
    "sharp_mj.cli.option_prior",
    "sharp_mj.cli.solve",
    "sharp_mj.cli.bench",
)


DEMO = ("--robot", "husky", "--env", "s1", "--task", "0")


def _demo(args: argparse.Namespace) -> int:
    """``sharp demo``: what ``make demo`` runs, SHARP on S1 task 0 with the Husky, recorded."""
    from sharp_mj.cli import solve

    out = Path(args.out)
    argv = [*DEMO, "--library", str(out / "library"), "--record-dir", str(out / "recordings")]
    argv += ["--json", str(out / "demo" / "solve.json")]
    return int(solve.run(build_parser().parse_args(["solve", *argv])))


def _abstraction(args: argparse.Namespace) -> int:
    from sharp_mj.abstraction.planar import build_abstraction
    from sharp_mj.abstraction.plots import save_abstraction_figure, save_workspace_figure
    from sharp_mj.abstraction.workspace_abstraction import build_workspace_abstraction
    from sharp_mj.robots_xml import get_robot

    cached = not args.no_cache
    if get_robot(args.robot).kind == "arm":
        workspace = build_workspace_abstraction(
            robot=args.robot, scene=args.env, use_cache=cached, weights=args.weights
        )
        states, pairs = workspace.n_states, len(workspace.neighbours)
        title = f"{args.robot} in {args.env}: {states} abstract states (end-effector cells)"
        draw = functools.partial(save_workspace_figure, workspace)
    else:
        abstraction = build_abstraction(
            robot=args.robot, env=args.env, use_cache=cached, weights=args.weights
        )
        states, pairs = abstraction.n_states, len(abstraction.neighbours)
        title = f"{args.robot} on {args.env}: {states} abstract states"
        draw = functools.partial(save_abstraction_figure, abstraction)
    title += f", {pairs} neighbour pairs"
    out = draw(args.out, title=title)
    print(title)
    print(f"wrote {out}")
    return 0


def _envs(args: argparse.Namespace) -> int:
    from sharp_mj import tasks

    for robot, env in tasks.all_tasks():
        print(f"{robot:8s} {env}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sharp", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser(
        "demo",
        help="SHARP on map S1, task 0, with the Husky: learns (or reuses) the plan's options, "
        "executes the composed policy 20 times, writes recordings (what make demo runs)",
    )
    demo.add_argument("--out", default="runs", help="library, recordings and demo/solve.json")
    demo.set_defaults(func=_demo)

    abstraction = sub.add_parser(
        "abstraction",
        help="draw the abstract states, region centroids and interfaces of a map (for an arm: "
        "slices of its workspace cells)",
    )
    abstraction.add_argument("--robot", default="husky")
    abstraction.add_argument("--env", required=True, help="environment name or map YAML file")
    abstraction.add_argument("--out", required=True, help="PNG file to write")
    abstraction.add_argument("--weights", default=None, help="predictor weights (default: shipped)")
    abstraction.add_argument("--no-cache", action="store_true", help="rebuild, ignore the cache")
    abstraction.set_defaults(func=_abstraction)

    envs = sub.add_parser("envs", help="list the (robot, environment) pairs")
    envs.set_defaults(func=_envs)

    for module in _SUBCOMMAND_MODULES:
        importlib.import_module(module).register(sub)
    return parser


def one_line(message: str, *, limit: int = 400) -> str:
    """``message`` on one line (a library's multi-line text folded), at most ``limit`` long."""
    text = " ".join(message.split())
    return text if len(text) <= limit else text[: limit - 1] + "\u2026"


def _one_line(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    line: str | None = None,
) -> str:
    """Warnings as the CLI's errors are: one line, no source."""
    return f"sharp: warning: {one_line(str(message))}\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.formatwarning = _one_line
    func: Command = args.func
    try:
        return func(args)
    except SharpError as exc:
        print(f"sharp {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sharp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
