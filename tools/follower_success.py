"""How well the guide follower alone drives the options of a map (a diagnostic, not a policy).

For every centroid option of the map (or the first ``--options N``), plans its guide as
``sharp solve`` does and runs ``--episodes`` noisy episodes of the residual option task with a
zero correction, i.e. the guide follower that the ``fast`` profile's policies start from.
Prints the share of episodes that reach the termination set per option, the outcomes, how many
failures came before a tenth of the guide (the start phase: a car turning onto its guide), and
the mean over options.

    python tools/follower_success.py --robot limo --env s1 --episodes 10 [--noise 1.0]
    python tools/follower_success.py --compare before.md after.md  # printed tables side by side
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

from sharp_mj import tasks
from sharp_mj.abstraction.planar import build_abstraction
from sharp_mj.core.seeding import derive_seed
from sharp_mj.options import follower
from sharp_mj.options import guide as guide_module
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.tasks.reach import Status

EARLY = 0.1  # a failure "at the start": before this share of the guide's points


def follower_success(
    env, abstraction, reward, *, episodes: int, seed: int
) -> tuple[dict[str, int], int]:
    """Outcome counts of ``episodes`` follower episodes, and how many failed before ``EARLY`` of
    the guide (the nearest guide point where the episode ended)."""
    option_env = make_option_environment(env, abstraction, reward, seed=seed, residual=True)
    outcomes: dict[str, int] = {}
    early = 0
    zero = np.zeros(env.physics.robot.dim)
    last = max(1, len(reward.guide.points) - 1)
    for _ in range(episodes):
        ts = option_env.reset()
        while not ts.last():
            ts = option_env.step(zero)
        status = option_env.status.value
        outcomes[status] = outcomes.get(status, 0) + 1
        if status != Status.REACHED_GOAL.value:
            p = abstraction.position(option_env.physics.configuration())
            early += reward.nearest(p) / last < EARLY
    return outcomes, early


ROW = re.compile(r"^\| (\S+) \| (?:lifted|position) \| (\d+)% \|")


def compare(files: list[Path]) -> str:
    """The per-option shares of tables this tool printed, side by side (options of the first)."""
    shares = []
    for path in files:
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as error:
            raise ValueError(f"{path}: cannot be read ({error})") from None
        rows = (ROW.match(line) for line in text.splitlines())
        found = {m.group(1): int(m.group(2)) for m in rows if m}
        if not found:
            raise ValueError(f"{path}: no option rows of follower_success.py")
        shares.append(found)
    names = " | ".join(p.stem for p in files)
    lines = [f"| option | {names} |", "|---|" + "---|" * len(files)]
    for option in shares[0]:
        cells = " | ".join(f"{s[option]}%" if option in s else "" for s in shares)
        lines.append(f"| {option} | {cells} |")
    means = " | ".join(f"{np.mean(list(s.values())) / 100:.2f}" for s in shares)
    below = " | ".join(str(sum(v < 80 for v in s.values())) for s in shares)
    lines += [f"| mean | {means} |", f"| below 80 % | {below} |"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="husky")
    parser.add_argument("--env", default="s1")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--options", type=int, default=None, help="only the first N options")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--noise", type=float, default=None, help="control noise delta (default: the robot's)"
    )
    parser.add_argument(
        "--compare", type=Path, nargs="+", default=None,
        help="print tables this tool printed side by side; run nothing",
    )  # fmt: skip
    parser.add_argument(
        "--car-follower", choices=("step", "pursuit"), default=follower.CAR_FOLLOWER,
        help="a car's follower: step toward the look-ahead point, or regulated pure pursuit",
    )  # fmt: skip
    parser.add_argument(
        "--car-maneuver", choices=("clear", "controller"), default=follower.CAR_MANEUVER,
        help="a car's manoeuvre: turned round when it drives into a wall, or the controller's",
    )  # fmt: skip
    parser.add_argument("--lookahead", type=float, default=None, help="look-ahead [m]")
    parser.add_argument(
        "--lift-fallbacks", type=float, nargs="+", default=None,
        help="fractions of epsilon and of the state margin a guide's lift tries in turn",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.compare is not None:
        try:
            print(compare(args.compare))
        except ValueError as error:
            print(f"follower_success: {error}", file=sys.stderr)
            return 2
        return 0
    if args.lift_fallbacks is not None:
        guide_module.LIFT_FALLBACKS = tuple(args.lift_fallbacks)
    follower.CAR_FOLLOWER = args.car_follower
    follower.CAR_MANEUVER = args.car_maneuver
    if args.lookahead is not None:
        follower.FOLLOW_LOOKAHEAD = args.lookahead

    task_kwargs: dict[str, object] = {"task_id": 0}
    if args.noise is not None:
        task_kwargs["noise"] = args.noise
    env = tasks.load(args.robot, args.env, task_kwargs=task_kwargs)
    occupancy = env.physics.world.scene.occupancy
    abstraction = build_abstraction(robot=env.physics.robot, env=occupancy)
    planner = PlanarGuidePlanner(abstraction, env.physics.robot, world=env.physics.world)
    options = centroid_options(abstraction, 0.5)[: args.options]
    shares = []
    t0 = time.perf_counter()
    print("| option | guide | reached | outcomes | failed at the start |\n|---|---|---|---|---|")
    for option in options:
        guide = planner.plan(option, seed=derive_seed(args.seed, f"guide:{option.id}"))
        if guide is None:
            print(f"| {option.id} | no guide | | | |")
            continue
        outcomes, early = follower_success(
            env,
            abstraction,
            PseudoReward(option, guide),
            episodes=args.episodes,
            seed=derive_seed(args.seed, f"follow:{option.id}"),
        )
        share = outcomes.get(Status.REACHED_GOAL.value, 0) / args.episodes
        shares.append(share)
        text = ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items()))
        lifted = "lifted" if guide.configurations is not None else "position"
        print(f"| {option.id} | {lifted} | {share:.0%} | {text} | {early} |", flush=True)
    below = sum(s < 0.8 for s in shares)
    print(
        f"\n{len(shares)} options with a guide: mean {np.mean(shares):.2f}, {below} below 0.8 "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
