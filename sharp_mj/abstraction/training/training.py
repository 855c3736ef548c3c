"""Training of the critical-region predictor: weighted BCE, Adam, a validation split by map.

:func:`train` fits a :class:`~sharp_mj.abstraction.unet.UNet` to the labelled crops of
:class:`~sharp_mj.abstraction.training.dataset.CriticalRegionDataset`. The loss is binary cross-entropy on free
cells with critical cells weighted up (``pos_weight``). After every epoch the network is scored on
whole validation maps (maps never seen in training); the best one is written as the predictor's
weights file, and a checkpoint with the optimiser, the random generators and the history is
written next to it, so a stopped run resumes from the last epoch. Training stops when the
validation loss has not improved for ``patience`` epochs, after ``max_epochs``, or when the time
budget is spent.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

from sharp_mj.abstraction.predictor import CriticalRegionPredictor
from sharp_mj.abstraction.training.dataset import CriticalRegionDataset, MapSample
from sharp_mj.abstraction.unet import UNet
from sharp_mj.core.exceptions import WeightsError

CHECKPOINT_FORMAT = "sharp-mj-critical-region-checkpoint"
# Options a resumed run may change; every other option must match the checkpoint's.
_RUN_OPTIONS = ("max_epochs", "patience", "time_budget_s", "threads")


@dataclass(frozen=True)
class TrainConfig:
    """Hyperparameters of one training run.

    Attributes:
        base: UNet channels of the first level.
        depth: UNet down/up levels.
        rule: Labelling rule of :mod:`sharp_mj.abstraction.training.labels` (``sharp``, ``harp`` or ``doors``).
        crop: Side of the training crops [cells of 0.2 m].
        batch_size: Crops per step.
        repeats: Crops drawn from each training map per epoch.
        lr: Adam learning rate.
        pos_weight: Weight of critical cells in the cross-entropy.
        max_epochs: Upper bound on epochs (counting those of a resumed run).
        patience: Epochs without a better validation loss before stopping.
        time_budget_s: Wall-clock budget [s] of the run (resumed runs add up).
        seed: Seed of initialisation, crops and augmentation.
        threads: ``torch.set_num_threads``.
    """

    base: int = 12
    depth: int = 4
    rule: str = "sharp"
    crop: int = 128
    batch_size: int = 8
    repeats: int = 2
    lr: float = 1e-3
    pos_weight: float = 3.0
    max_epochs: int = 100
    patience: int = 15
    time_budget_s: float = 3000.0
    seed: int = 0
    threads: int = 2


@dataclass(frozen=True)
class EpochRecord:
    """Scores after one epoch: mean training loss, validation loss and pixel IoU at 0.5."""

    epoch: int
    train_loss: float
    val_loss: float
    val_iou: float
    lr: float
    elapsed_s: float


@dataclass(frozen=True)
class TrainResult:
    """The outcome of :func:`train`."""

    weights: Path
    checkpoint: Path
    history: tuple[EpochRecord, ...]
    best_epoch: int
    stopped: str
    elapsed_s: float
    extra: dict[str, Any] = field(default_factory=dict)


def weighted_bce(
    logits: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, pos_weight: float
) -> torch.Tensor:
    """Mean binary cross-entropy over the cells where ``mask`` is 1, critical cells weighted."""
    loss = F.binary_cross_entropy_with_logits(
        logits, target, pos_weight=torch.tensor(pos_weight), reduction="none"
    )
    return (loss * mask).sum() / mask.sum().clamp_min(1.0)


def evaluate(
    network: UNet, dataset: CriticalRegionDataset, pos_weight: float
) -> tuple[float, float]:
    """``(loss, pixel IoU at p >= 0.5)`` over whole maps, every map weighted by its free cells."""
    network.eval()
    total, cells, inter, union = 0.0, 0.0, 0, 0
    with torch.inference_mode():
        for x, label, free in dataset.arrays:
            logits = network(torch.from_numpy(x)[None])[0, 0]
            y = torch.from_numpy(label.astype(np.float32))
            m = torch.from_numpy(free.astype(np.float32))
            n = float(m.sum())
            total += float(weighted_bce(logits, y, m, pos_weight)) * n
            cells += n
            pred = (logits >= 0).numpy() & free
            inter += int((pred & label).sum())
            union += int((pred | label).sum())
    return total / max(cells, 1.0), inter / max(union, 1)


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write a training checkpoint atomically (temporary file, then rename)."""
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`train` (``WeightsError`` if it is not one)."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for damaged files
        raise WeightsError(f"{path}: cannot read the checkpoint ({type(exc).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise WeightsError(f"{path}: not a critical-region training checkpoint")
    return state


def train(
    train_samples: Sequence[MapSample],
    val_samples: Sequence[MapSample],
    out_dir: str | Path,
    *,
    config: TrainConfig = TrainConfig(),
    resume: bool = True,
    weights_name: str = "critical_regions_planar.pt",
    progress: Callable[[EpochRecord], None] | None = None,
    metadata: dict[str, Any] | None = None,
) -> TrainResult:
    """Train the predictor and write the best weights to ``out_dir / weights_name``.

    Args:
        train_samples: Training maps.
        val_samples: Validation maps (never trained on).
        out_dir: Folder for the weights and ``checkpoint.pt``.
        config: Hyperparameters.
        resume: Continue from ``out_dir/checkpoint.pt`` if it exists; its configuration must
            match except for the options of a run (epochs, patience, time budget, threads).
        weights_name: File name of the weights.
        progress: Called after every epoch.
        metadata: Extra entries for the weights file's metadata.

    Raises:
        WeightsError: if the checkpoint to resume from was made with another configuration.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path, weights_path = out / "checkpoint.pt", out / weights_name
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    train_set = CriticalRegionDataset(train_samples, rule=config.rule, crop=config.crop)
    val_set = CriticalRegionDataset(val_samples, rule=config.rule, augment=False)
    network = UNet(in_channels=2, base=config.base, depth=config.depth)
    optimiser = torch.optim.Adam(network.parameters(), lr=config.lr)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimiser, factor=0.5, patience=3)
    history: list[EpochRecord] = []
    best_loss, best_epoch, elapsed = math.inf, 0, 0.0
    if resume and ckpt_path.is_file():
        state = load_checkpoint(ckpt_path)
        fixed = {k: v for k, v in asdict(config).items() if k not in _RUN_OPTIONS}
        if {k: state["config"].get(k) for k in fixed} != fixed:
            raise WeightsError(
                f"{ckpt_path}: made with another configuration {state['config']}; "
                "remove it or train into another folder"
            )
        network.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["torch_rng"])
        rng.bit_generator.state = state["numpy_rng"]
        history = [EpochRecord(**r) for r in state["history"]]
        best_loss, best_epoch, elapsed = state["best_loss"], state["best_epoch"], state["elapsed_s"]
    stopped = "max_epochs"
    t_start = time.perf_counter() - elapsed
    for epoch in range(len(history) + 1, config.max_epochs + 1):
        if epoch - best_epoch > config.patience and history:
            stopped = "early_stopping"
            break
        if time.perf_counter() - t_start > config.time_budget_s:
            stopped = "time_budget"
            break
        network.train()
        losses = []
        for x, y, m in train_set.batches(config.batch_size, rng, repeats=config.repeats):
            loss = weighted_bce(
                network(torch.from_numpy(x)), torch.from_numpy(y), torch.from_numpy(m),
                config.pos_weight,
            )  # fmt: skip
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
        val_loss, val_iou = evaluate(network, val_set, config.pos_weight)
        scheduler.step(val_loss)
        record = EpochRecord(
            epoch, float(np.mean(losses)), val_loss, val_iou,
            float(optimiser.param_groups[0]["lr"]), time.perf_counter() - t_start,
        )  # fmt: skip
        history.append(record)
        if val_loss < best_loss:
            best_loss, best_epoch = val_loss, epoch
            meta = {
                **(metadata or {}),
                "config": asdict(config),
                "epoch": epoch,
                "val_loss": val_loss,
                "val_iou": val_iou,
                "train_maps": [s.map_id for s in train_samples],
                "val_maps": [s.map_id for s in val_samples],
                "training_time_s": record.elapsed_s,
            }
            CriticalRegionPredictor(network, metadata=meta).save(weights_path)
            network.train()
        save_checkpoint(
            ckpt_path,
            {
                "format": CHECKPOINT_FORMAT,
                "config": asdict(config),
                "model": network.state_dict(),
                "optimizer": optimiser.state_dict(),
                "scheduler": scheduler.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "numpy_rng": rng.bit_generator.state,
                "history": [asdict(r) for r in history],
                "best_loss": best_loss,
                "best_epoch": best_epoch,
                "elapsed_s": record.elapsed_s,
            },
        )
        if progress is not None:
            progress(record)
    return TrainResult(
        weights=weights_path,
        checkpoint=ckpt_path,
        history=tuple(history),
        best_epoch=best_epoch,
        stopped=stopped,
        elapsed_s=time.perf_counter() - t_start,
    )
