"""``sharp train-predictor``: train the critical-region predictor on generated data.

The data comes from ``tools/make_cr_dataset.py`` (``train`` and ``val`` splits); the best weights
by validation loss are written to ``--out`` with a checkpoint beside them, so running the same
command again resumes an interrupted run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path
from typing import Any

DEFAULT_DATA = Path("data/critical_regions")
DEFAULT_OUT = Path("runs/predictor")


def register(subparsers: Any) -> None:
    """Add ``train-predictor`` to the ``sharp`` command."""
    from sharp_mj.abstraction.training.training import TrainConfig

    defaults = TrainConfig()
    p = subparsers.add_parser(
        "train-predictor", help="train the critical-region predictor (UNet) on generated maps"
    )
    p.add_argument("--data", type=Path, default=DEFAULT_DATA, help="dataset folder")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder for weights/checkpoint")
    p.add_argument("--epochs", type=int, default=defaults.max_epochs, help="most epochs")
    p.add_argument(
        "--time-budget", type=float, default=defaults.time_budget_s / 60, help="[min] of training"
    )
    p.add_argument(
        "--patience", type=int, default=defaults.patience, help="epochs without a better val loss"
    )
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--base", type=int, default=defaults.base, help="UNet width of level 0")
    p.add_argument("--depth", type=int, default=defaults.depth, help="UNet levels")
    p.add_argument("--rule", default=defaults.rule, help="labelling rule: sharp, harp or doors")
    p.add_argument("--train-maps", type=int, default=0, help="use the first N maps (0: all)")
    p.add_argument("--threads", type=int, default=defaults.threads, help="torch threads")
    p.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    p.set_defaults(func=_train)
    register_workspace(subparsers)


def _check_training(args: argparse.Namespace) -> None:
    """The training flags in range, before any data is read."""
    from sharp_mj.core.validation import check_count, check_number

    for flag in ("epochs", "patience", "base", "depth", "threads"):
        check_count(f"--{flag}", getattr(args, flag), low=1)
    check_number("--time-budget", args.time_budget, low=0.0, open_low=True)


def _train(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    from rich.console import Console

    from sharp_mj.abstraction.training.dataset import RULES, load_split
    from sharp_mj.abstraction.training.training import EpochRecord, TrainConfig, train
    from sharp_mj.core.exceptions import UnknownNameError

    if args.rule not in RULES:
        raise UnknownNameError("labelling rule", args.rule, RULES)
    _check_training(args)
    config = dataclasses.replace(
        TrainConfig(),
        base=args.base,
        depth=args.depth,
        rule=args.rule,
        max_epochs=args.epochs,
        patience=args.patience,
        time_budget_s=args.time_budget * 60,
        seed=args.seed,
        threads=args.threads,
    )
    console = Console()
    train_maps = load_split(args.data, "train")
    if args.train_maps > 0:
        train_maps = train_maps[: args.train_maps]
    val_maps = load_split(args.data, "val")
    console.print(
        f"training on {len(train_maps)} maps, validating on {len(val_maps)}; "
        f"UNet base {config.base} depth {config.depth}, rule {config.rule!r}"
    )

    def show(r: EpochRecord) -> None:
        console.print(
            f"epoch {r.epoch:3d}  train {r.train_loss:.4f}  val {r.val_loss:.4f}  "
            f"IoU {r.val_iou:.3f}  lr {r.lr:.1e}  {r.elapsed_s / 60:5.1f} min"
        )

    result = train(
        train_maps,
        val_maps,
        args.out,
        config=config,
        resume=not args.fresh,
        progress=show,
        metadata={"cpu_load_1min_at_start": os.getloadavg()[0]},
    )
    console.print(
        f"stopped ({result.stopped}) after {len(result.history)} epochs, "
        f"{result.elapsed_s / 60:.1f} min; best epoch {result.best_epoch} -> {result.weights}"
    )
    return 0


DEFAULT_WORKSPACE_DATA = Path("data/workspace_regions")
DEFAULT_WORKSPACE_OUT = Path("runs/workspace_predictor")


def register_workspace(subparsers: Any) -> None:
    """Add ``train-workspace-predictor`` (the Fetch arm's 3D UNet) to the ``sharp`` command."""
    from sharp_mj.abstraction.workspace_predictor import WorkspaceTrainConfig

    defaults = WorkspaceTrainConfig()
    p = subparsers.add_parser(
        "train-workspace-predictor",
        help="train the arm's workspace critical-region predictor (3D UNet) on generated scenes",
    )
    p.add_argument("--data", type=Path, default=DEFAULT_WORKSPACE_DATA, help="dataset folder")
    p.add_argument("--out", type=Path, default=DEFAULT_WORKSPACE_OUT, help="weights folder")
    p.add_argument("--epochs", type=int, default=defaults.max_epochs, help="most epochs")
    p.add_argument(
        "--time-budget", type=float, default=defaults.time_budget_s / 60, help="[min] of training"
    )
    p.add_argument("--patience", type=int, default=defaults.patience)
    p.add_argument("--base", type=int, default=defaults.base, help="UNet width of level 0")
    p.add_argument("--depth", type=int, default=defaults.depth, help="UNet levels")
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--threads", type=int, default=defaults.threads, help="torch threads")
    p.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint")
    p.set_defaults(func=_train_workspace)


def _train_workspace(args: argparse.Namespace) -> int:
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    from rich.console import Console

    from sharp_mj.abstraction.training.workspace_dataset import load_split
    from sharp_mj.abstraction.workspace_predictor import (
        EpochRecord,
        WorkspaceTrainConfig,
        train_workspace_predictor,
    )

    _check_training(args)
    config = dataclasses.replace(
        WorkspaceTrainConfig(),
        base=args.base,
        depth=args.depth,
        max_epochs=args.epochs,
        patience=args.patience,
        time_budget_s=args.time_budget * 60,
        seed=args.seed,
        threads=args.threads,
    )
    console = Console()
    train_scenes, val_scenes = load_split(args.data, "train"), load_split(args.data, "val")
    console.print(
        f"training on {len(train_scenes)} scenes, validating on {len(val_scenes)}; "
        f"3D UNet base {config.base} depth {config.depth}"
    )

    def show(r: EpochRecord) -> None:
        console.print(
            f"epoch {r.epoch:3d}  train {r.train_loss:.4f}  val {r.val_loss:.4f}  "
            f"IoU {r.val_iou:.3f}  {r.elapsed_s / 60:5.1f} min"
        )

    weights, history = train_workspace_predictor(
        train_scenes, val_scenes, args.out, config=config, resume=not args.fresh, progress=show
    )
    best = min(history, key=lambda r: r.val_loss) if history else None
    console.print(
        f"{len(history)} epochs; best epoch {best.epoch if best else '-'} "
        f"(IoU {best.val_iou if best else 0:.3f}) -> {weights}"
    )
    return 0
