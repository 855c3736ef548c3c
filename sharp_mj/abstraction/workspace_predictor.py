"""The arm's workspace critical-region predictor: a 3D UNet over voxel grids, and its training.

The network (:class:`~sharp_mj.abstraction.unet.UNet` with ``dims=3``) takes two channels on the voxel grid
of :mod:`sharp_mj.abstraction.workspace` (obstacle voxels, the end effector's reachable voxels) and gives a
criticality logit per voxel. It is trained on generated scenes (:mod:`sharp_mj.environments.scenegen`) with
the labels of :mod:`sharp_mj.abstraction.training.workspace_dataset`, with binary cross-entropy over reachable voxels
(critical voxels weighted up) and Adam. Scenes are mirrored in ``y`` at random (the arm and its
limits are close to mirror-symmetric about the ``xz`` plane, and the generator draws both sides).

After every epoch the network is scored on whole validation scenes; the best one is written as
the weights file and a checkpoint (optimiser, random generators, history) next to it, so a stopped
run resumes where it stopped. Training ends after ``max_epochs``, on early stopping, or when the
time budget is spent.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch.nn import functional as F

from sharp_mj.abstraction.predictor import read_weights
from sharp_mj.abstraction.training.training import save_checkpoint
from sharp_mj.abstraction.training.workspace_dataset import WorkspaceSample, input_channels
from sharp_mj.abstraction.unet import UNet, infer
from sharp_mj.abstraction.workspace import DEFAULT_GRID, VoxelGrid
from sharp_mj.core.exceptions import WeightsError

FORMAT = "sharp-mj-workspace-critical-region-predictor"
CHECKPOINT_FORMAT = "sharp-mj-workspace-critical-region-checkpoint"
VERSION = 1
_RUN_OPTIONS = ("max_epochs", "patience", "time_budget_s", "threads")


class WorkspacePredictor:
    """A trained 3D UNet and the voxel grid it was trained on.

    Args:
        network: The UNet (``in_channels=2``, ``dims=3``).
        grid: The voxel grid of its inputs.
        metadata: Free-form description (data, training time, metrics), saved with the weights.
    """

    def __init__(
        self,
        network: UNet,
        *,
        grid: VoxelGrid = DEFAULT_GRID,
        metadata: dict[str, Any] | None = None,
    ) -> None:
        self.network = network.eval()
        self.grid = grid
        self.metadata = dict(metadata or {})

    def predict(
        self, occupied: NDArray[np.bool_], reachable: NDArray[np.bool_]
    ) -> NDArray[np.float32]:
        """Criticality probability per voxel (0 outside the reachable voxels)."""
        if occupied.shape != self.grid.shape or reachable.shape != self.grid.shape:
            raise WeightsError(
                f"voxel grids {occupied.shape} / {reachable.shape} differ from the predictor's "
                f"{self.grid.shape}"
            )
        x = torch.from_numpy(input_channels(occupied, reachable))[None]
        prob = infer(self.network, x)[0, 0].numpy()
        return np.where(reachable, prob, 0.0).astype(np.float32)

    def save(self, path: str | Path) -> Path:
        """Write the weights atomically (temporary file, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": FORMAT,
            "version": VERSION,
            "config": dict(self.network.config),
            "grid": {
                "origin": list(self.grid.origin),
                "resolution": self.grid.resolution,
                "shape": list(self.grid.shape),
            },
            "state_dict": {k: v.detach().clone() for k, v in self.network.state_dict().items()},
            "metadata": self.metadata,
        }
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save(payload, tmp)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> WorkspacePredictor:
        """Read weights written by :meth:`save` (``WeightsError`` naming the file otherwise)."""
        path = Path(path)
        payload = read_weights(path, FORMAT, VERSION, "workspace critical-region predictor")
        try:
            g = payload["grid"]
            grid = VoxelGrid(tuple(g["origin"]), float(g["resolution"]), tuple(g["shape"]))
            network = UNet(**payload["config"])
            network.load_state_dict(payload["state_dict"], strict=True)
        except (KeyError, TypeError, RuntimeError, ValueError) as exc:
            raise WeightsError(f"{path}: weights do not match the network ({exc})") from None
        return cls(network, grid=grid, metadata=payload.get("metadata") or {})


def default_weights_path() -> Path:
    """The shipped weights of the Fetch arm's workspace predictor."""
    return Path(str(resources.files("sharp_mj").joinpath("weights", "critical_regions_fetch.pt")))


# -- training -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WorkspaceTrainConfig:
    """Hyperparameters of one training run (see the module docs)."""

    base: int = 8
    depth: int = 3
    lr: float = 2e-3
    pos_weight: float = 3.0
    batch_size: int = 2
    max_epochs: int = 60
    patience: int = 10
    time_budget_s: float = 3600.0
    threads: int = 2
    seed: int = 0


@dataclass(frozen=True)
class EpochRecord:
    epoch: int
    train_loss: float
    val_loss: float
    val_iou: float
    elapsed_s: float


def _arrays(samples: Sequence[WorkspaceSample]) -> list[tuple[NDArray, NDArray, NDArray]]:
    out = []
    for s in samples:
        x, label, mask = s.network_arrays()
        out.append((x, label.astype(np.float32), mask.astype(np.float32)))
    return out


def _loss(
    logits: torch.Tensor, y: torch.Tensor, m: torch.Tensor, pos_weight: float
) -> torch.Tensor:
    loss = F.binary_cross_entropy_with_logits(
        logits, y, pos_weight=torch.tensor(pos_weight), reduction="none"
    )
    return (loss * m).sum() / m.sum().clamp_min(1.0)


def evaluate(
    network: UNet, arrays: Sequence[tuple[NDArray, NDArray, NDArray]], pos_weight: float
) -> tuple[float, float]:
    """``(loss, voxel IoU at p >= 0.5)`` over whole scenes, on reachable voxels."""
    network.eval()
    total = voxels = 0.0
    inter = union = 0
    with torch.inference_mode():
        for x, y, m in arrays:
            logits = network(torch.from_numpy(x)[None])[0, 0]
            n = float(m.sum())
            total += float(_loss(logits, torch.from_numpy(y), torch.from_numpy(m), pos_weight)) * n
            voxels += n
            pred = (logits >= 0).numpy() & (m > 0)
            label = y > 0.5
            inter += int((pred & label).sum())
            union += int((pred | label).sum())
    return total / max(voxels, 1.0), inter / max(union, 1)


def train_workspace_predictor(
    train_samples: Sequence[WorkspaceSample],
    val_samples: Sequence[WorkspaceSample],
    out_dir: str | Path,
    *,
    config: WorkspaceTrainConfig = WorkspaceTrainConfig(),
    resume: bool = True,
    weights_name: str = "critical_regions_fetch.pt",
    progress: Callable[[EpochRecord], None] | None = None,
    metadata: dict[str, Any] | None = None,
) -> tuple[Path, list[EpochRecord]]:
    """Train the predictor; the best validation epoch's weights go to ``out_dir/weights_name``.

    Raises:
        WeightsError: the checkpoint to resume from was made with another configuration.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path, weights_path = out / "checkpoint.pt", out / weights_name
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    train_arrays, val_arrays = _arrays(train_samples), _arrays(val_samples)
    network = UNet(in_channels=2, base=config.base, depth=config.depth, dims=3)
    optimiser = torch.optim.Adam(network.parameters(), lr=config.lr)
    history: list[EpochRecord] = []
    best_loss, best_epoch, elapsed = math.inf, 0, 0.0
    if resume and ckpt_path.is_file():
        try:
            state = torch.load(ckpt_path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises several types for damaged files
            raise WeightsError(f"{ckpt_path}: cannot read the checkpoint ({exc})") from None
        fixed = {k: v for k, v in asdict(config).items() if k not in _RUN_OPTIONS}
        if (
            state.get("format") != CHECKPOINT_FORMAT
            or {k: state["config"].get(k) for k in fixed} != fixed
        ):
            raise WeightsError(
                f"{ckpt_path}: not a checkpoint of this configuration; remove it or train into "
                "another folder"
            )
        network.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimizer"])
        torch.set_rng_state(state["torch_rng"])
        rng.bit_generator.state = state["numpy_rng"]
        history = [EpochRecord(**r) for r in state["history"]]
        best_loss, best_epoch, elapsed = state["best_loss"], state["best_epoch"], state["elapsed_s"]
    t_start = time.perf_counter() - elapsed
    for epoch in range(len(history) + 1, config.max_epochs + 1):
        if (history and epoch - best_epoch > config.patience) or (
            time.perf_counter() - t_start > config.time_budget_s
        ):
            break
        network.train()
        losses = []
        order = rng.permutation(len(train_arrays))
        for start in range(0, len(order), config.batch_size):
            batch = [train_arrays[i] for i in order[start : start + config.batch_size]]
            flips = rng.random(len(batch)) < 0.5
            x, y, m = (
                torch.from_numpy(
                    np.stack(
                        [
                            np.flip(b[k], axis=-2) if f else b[k]
                            for b, f in zip(batch, flips, strict=True)
                        ]
                    )
                ).contiguous()
                for k in range(3)
            )
            logits = network(x)[:, 0]
            loss = _loss(logits, y, m, config.pos_weight)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            losses.append(loss.item())
        val_loss, val_iou = evaluate(network, val_arrays, config.pos_weight)
        record = EpochRecord(
            epoch, float(np.mean(losses)), val_loss, val_iou, time.perf_counter() - t_start
        )
        history.append(record)
        if val_loss < best_loss:
            best_loss, best_epoch = val_loss, epoch
            meta = {
                **(metadata or {}),
                "config": asdict(config),
                "epoch": epoch,
                "val_loss": val_loss,
                "val_iou": val_iou,
                "train_scenes": [s.meta["scene"] for s in train_samples],
                "val_scenes": [s.meta["scene"] for s in val_samples],
                "training_time_s": record.elapsed_s,
            }
            WorkspacePredictor(network, metadata=meta).save(weights_path)
            network.train()
        save_checkpoint(
            ckpt_path,
            {
                "format": CHECKPOINT_FORMAT,
                "config": asdict(config),
                "model": network.state_dict(),
                "optimizer": optimiser.state_dict(),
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
    return weights_path, history
