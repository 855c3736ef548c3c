"""The critical-region predictor: a UNet from an occupancy map to a criticality probability per cell.

The predictor works at its own fixed resolution (:data:`PREDICTOR_RESOLUTION`): a map is
resampled to it (a coarse cell is occupied if any fine cell in it is), the network predicts, and
the probabilities are mapped back onto the map's cells. Input channels: occupancy (1 = occupied)
and clearance (distance to the nearest obstacle, divided by :data:`CLEARANCE_SCALE` and clipped to
1), both functions of the occupancy map alone, so the predictor is task-independent.

Weights files are plain ``torch.save`` dictionaries read with ``torch.load(weights_only=True)``:
``{"format", "version", "config", "resolution", "state_dict", "metadata"}``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.abstraction.unet import UNet, infer
from sharp_mj.core.exceptions import WeightsError
from sharp_mj.core.maps import OccupancyMap

PREDICTOR_RESOLUTION = 0.2  # [m] per cell
CLEARANCE_SCALE = 2.0  # [m]
FORMAT = "sharp-mj-critical-region-predictor"
VERSION = 1


def resample(occupied: NDArray[np.bool_], factor: int) -> NDArray[np.bool_]:
    """Coarsen a boolean grid by an integer factor: a coarse cell is True if any fine one is."""
    if factor == 1:
        return occupied.copy()
    rows, cols = occupied.shape
    padded = np.ones(
        (math.ceil(rows / factor) * factor, math.ceil(cols / factor) * factor), dtype=bool
    )
    padded[:rows, :cols] = occupied
    blocks = padded.reshape(padded.shape[0] // factor, factor, -1, factor)
    return np.asarray(blocks.any(axis=(1, 3)), dtype=bool)


def input_features(occupied: NDArray[np.bool_], resolution: float) -> NDArray[np.float32]:
    """``(2, rows, cols)`` network input for a grid at ``resolution`` [m]."""
    clearance = ndimage.distance_transform_edt(~occupied) * resolution
    return np.stack(
        [
            occupied.astype(np.float32),
            np.minimum(clearance / CLEARANCE_SCALE, 1.0).astype(np.float32),
        ]
    )


def scale_factor(resolution: float) -> int:
    """Integer factor from a map's resolution to the predictor's."""
    factor = PREDICTOR_RESOLUTION / resolution
    if factor < 1 - 1e-9 or abs(factor - round(factor)) > 1e-6:
        raise WeightsError(
            f"map resolution {resolution} m must divide the predictor resolution "
            f"{PREDICTOR_RESOLUTION} m by an integer factor"
        )
    return round(factor)


def read_weights(path: Path, fmt: str, version: int, what: str) -> dict[str, Any]:
    """The payload of a weights file written with ``torch.save``, checked for its format tag and
    version (``WeightsError`` naming the file: missing, unreadable, another kind or version)."""
    if not path.is_file():
        raise WeightsError(f"{path}: weights file not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for truncated or foreign files
        first = str(exc).strip().split(". ")[0]  # torch's messages run to a page
        raise WeightsError(
            f"{path}: cannot read the weights ({type(exc).__name__}: {first})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != fmt:
        raise WeightsError(f"{path}: not a {what} file")
    if payload.get("version") != version:
        raise WeightsError(f"{path}: format version {payload.get('version')!r}, expected {version}")
    return payload


class CriticalRegionPredictor:
    """A trained UNet plus the preprocessing that feeds it.

    Args:
        network: The UNet (``in_channels=2``, 2D).
        metadata: Free-form description (data, training time, metrics), saved with the weights.
    """

    def __init__(self, network: UNet, *, metadata: dict[str, Any] | None = None) -> None:
        self.network = network.eval()
        self.metadata = dict(metadata or {})

    def predict_grid(self, occupied: NDArray[np.bool_]) -> NDArray[np.float32]:
        """Probability per cell of a grid already at :data:`PREDICTOR_RESOLUTION`."""
        x = torch.from_numpy(input_features(occupied, PREDICTOR_RESOLUTION))[None]
        prob = infer(self.network, x)[0, 0].numpy()
        return np.where(occupied, 0.0, prob).astype(np.float32)

    def predict(self, occ_map: OccupancyMap) -> NDArray[np.float32]:
        """Criticality probability for every cell of ``occ_map`` (0 on occupied cells)."""
        factor = scale_factor(occ_map.resolution)
        coarse = self.predict_grid(resample(occ_map.occupied, factor))
        fine = np.repeat(np.repeat(coarse, factor, axis=0), factor, axis=1)
        fine = fine[: occ_map.shape[0], : occ_map.shape[1]]
        return np.where(occ_map.occupied, 0.0, fine).astype(np.float32)

    # -- persistence ------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the weights atomically (temporary file, then rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": FORMAT,
            "version": VERSION,
            "config": dict(self.network.config),
            "resolution": PREDICTOR_RESOLUTION,
            "state_dict": {k: v.detach().clone() for k, v in self.network.state_dict().items()},
            "metadata": self.metadata,
        }
        tmp = path.with_name(f".{path.name}.tmp")
        torch.save(payload, tmp)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> CriticalRegionPredictor:
        """Read weights written by :meth:`save`.

        Raises:
            WeightsError: if the file is missing, truncated, not a predictor file, or does not
                match the network it describes.
        """
        path = Path(path)
        payload = read_weights(path, FORMAT, VERSION, "critical-region predictor")
        if payload.get("resolution") != PREDICTOR_RESOLUTION:
            raise WeightsError(
                f"{path}: trained at {payload.get('resolution')} m per cell, this code uses "
                f"{PREDICTOR_RESOLUTION} m"
            )
        try:
            network = UNet(**payload["config"])
            network.load_state_dict(payload["state_dict"], strict=True)
        except (KeyError, TypeError, RuntimeError, ValueError) as exc:
            raise WeightsError(f"{path}: weights do not match the network ({exc})") from None
        return cls(network, metadata=payload.get("metadata") or {})


def default_weights_path() -> Path:
    """The shipped weights of the planar robots' predictor."""
    from importlib import resources

    return Path(str(resources.files("sharp_mj").joinpath("weights", "critical_regions_planar.pt")))
