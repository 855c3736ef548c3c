"""``sharp train-option-prior``: train a robot's option prior on generated maps' options (an
arm's: generated scenes').

The generated maps, their guides and a checkpoint after every evaluation go to ``--data``;
running the same command again resumes an interrupted run. The best prior (by success on the
held-out maps' options) is written to ``--out`` with a JSON card beside it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

DEFAULT_DATA = Path("data/option_prior")


def register(subparsers: Any) -> None:
    """Add ``train-option-prior`` to the ``sharp`` command."""
    from sharp_mj.learning.prior import PRIOR_ROBOTS, PriorSettings

    defaults = PriorSettings(robot="husky")
    p = subparsers.add_parser(
        "train-option-prior", help="train a robot's option prior (SAC over many options)"
    )
    p.add_argument("--robot", choices=PRIOR_ROBOTS, required=True)
    p.add_argument("--out", type=Path, default=None, help="weights file (default: the shipped one)")
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help="maps, guides, checkpoints")
    p.add_argument(
        "--train-maps", type=int, default=defaults.train_maps, help="maps (an arm: scenes)"
    )
    p.add_argument(
        "--held-out-maps", type=int, default=defaults.held_out_maps, help="for model selection"
    )
    p.add_argument("--steps", type=int, default=defaults.steps, help="SAC steps")
    p.add_argument("--eval-every", type=int, default=defaults.eval_every)
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    from sharp_mj.core.exceptions import SharpError
    from sharp_mj.core.files import writable_file, writable_folder
    from sharp_mj.learning.prior import PriorSettings, prior_path, train_option_prior

    for name in ("train_maps", "held_out_maps", "steps", "eval_every"):
        if getattr(args, name) < 1:
            raise SharpError(f"--{name.replace('_', '-')} must be at least 1")
    settings = PriorSettings(
        robot=args.robot,
        train_maps=args.train_maps,
        held_out_maps=args.held_out_maps,
        steps=args.steps,
        eval_every=args.eval_every,
        seed=args.seed,
    )
    out = writable_file(Path(args.out or prior_path(args.robot)), "option prior")
    writable_folder(args.data / args.robot, "training data")
    card = train_option_prior(settings, out=out, data_dir=args.data / args.robot)
    print(
        f"wrote {out}: held-out success {card['best']['success_rate']:.0%} "
        f"(guide follower alone {card['follower']['success_rate']:.0%}), {card['time_s']:.0f} s"
    )
    return 0
