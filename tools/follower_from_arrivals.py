"""An option's guide follower from its own start distribution against from where its
predecessors hand over: does evaluating an option from any clear yaw misstate what it does in a
composed policy?

    python tools/follower_from_arrivals.py --setting limo/s1 --option c12-0 --after c0-12 c4-12

Each predecessor's follower runs ``--episodes`` noisy episodes; the option's follower then starts
from the physics states in which they succeeded (the handover checks' arrivals, drawn uniformly),
beside ``--episodes`` episodes from its own initiation set with any clear yaw. Guides, seeds and
environments are those of the hard-option benchmark (``tools/bench_hard_options.py``), so the
figures are reproducible wherever that benchmark is.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import sys

from bench_hard_options import Setting, follower_policy  # tools/ is the script's own folder

from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.evaluation import Evaluation, evaluate
from sharp_mj.options.task import make_option_environment


def _line(label: str, ev: Evaluation) -> str:
    statuses = ", ".join(f"{k} {v}" for k, v in sorted(ev.statuses.items()))
    return f"{label}: {ev.success_rate:.0%} of {ev.episodes} ({statuses})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--setting", default="limo/s1", help="robot/map[@noise]")
    parser.add_argument("--option", required=True, help="the option, e.g. c12-0")
    parser.add_argument("--after", nargs="+", required=True, help="options that hand over to it")
    parser.add_argument("--episodes", type=int, default=60)
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes}: expected >= 1")
    setting = Setting(args.setting)
    for option_id in (args.option, *args.after):
        if option_id not in setting.options:
            parser.error(f"--option/--after {option_id}: no such centroid option in {args.setting}")
    made = setting.environments(args.option, observation="paper", reward="paper", scale=None)
    if made is None:
        parser.error(f"{args.option}: no guide")
    _, (train, _, final) = made
    follower = follower_policy(train)
    print(_line(f"{args.option} from any clear yaw", evaluate(follower, final, args.episodes)))
    for previous in args.after:
        before = setting.environments(previous, observation="paper", reward="paper", scale=None)
        if before is None:
            print(f"{previous}: no guide")
            continue
        _, (previous_train, _, previous_final) = before
        handing = evaluate(follower_policy(previous_train), previous_final, args.episodes)
        if not handing.arrivals:
            print(_line(f"{previous} (no arrivals)", handing))
            continue
        env = make_option_environment(
            setting.base, setting.abstraction, final.task.pseudo_reward,
            seed=derive_seed(0, f"arrivals:{previous}>{args.option}"), residual=True,
            arrivals=handing.arrivals, arrival_share=1.0,
        )  # fmt: skip
        label = f"{args.option} from {previous}'s {len(handing.arrivals)} arrivals"
        print(
            _line(label, evaluate(follower, env, args.episodes))
            + f"; {previous} {handing.success_rate:.0%}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
