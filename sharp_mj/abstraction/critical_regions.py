"""Critical regions (paper Def. 2) from a predicted criticality map.

The predictor gives a probability per cell; regions are the connected components of the cells at
or above a threshold (restricted to the space the robot can occupy), with tiny components
dropped. Each region gets a centroid: the cell nearest the region's mean that leaves room for
the robot's footprint, so the centroid is a collision-free configuration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.core.exceptions import ArgumentError

DEFAULT_THRESHOLD = 0.5
DEFAULT_MIN_CELLS = 12


def extract_regions(
    probability: NDArray[np.floating],
    space: NDArray[np.bool_],
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_cells: int = DEFAULT_MIN_CELLS,
) -> NDArray[np.int32]:
    """Region id (``0..k-1``, largest region first) per cell, ``-1`` elsewhere.

    Args:
        probability: Criticality probability per cell.
        space: Cells a region may cover (free space, or where the robot's centre fits).
        threshold: Cells with probability >= threshold are critical.
        min_cells: Components with fewer cells are dropped.
    """
    if probability.shape != space.shape:
        raise ArgumentError(
            f"probability {probability.shape} and space {space.shape} differ in shape"
        )
    if not 0.0 <= threshold <= 1.0:
        raise ArgumentError(f"threshold must be in [0, 1], got {threshold}")
    critical = (np.asarray(probability) >= threshold) & np.asarray(space, dtype=bool)
    structure = ndimage.generate_binary_structure(space.ndim, space.ndim)
    components, n = ndimage.label(critical, structure=structure)
    if n == 0:
        return np.full(space.shape, -1, dtype=np.int32)
    sizes = np.bincount(components.ravel(), minlength=n + 1)[1:]
    order = [c + 1 for c in np.argsort(-sizes, kind="stable") if sizes[c] >= min_cells]
    lookup = np.full(n + 1, -1, dtype=np.int32)
    lookup[order] = np.arange(len(order), dtype=np.int32)
    return lookup[components]


def region_centroids(
    regions: NDArray[np.int32],
    placeable: NDArray[np.bool_],
    fallback: NDArray[np.int32] | None = None,
) -> NDArray[np.int64]:
    """One centroid cell per region: the ``placeable`` cell nearest the region's mean.

    Args:
        regions: Region id per cell (``-1`` elsewhere), ids ``0..k-1``.
        placeable: Cells where the robot fits (e.g. clearance >= its circumscribed radius).
        fallback: Abstract-state id per cell; a region with no placeable cell of its own takes
            the placeable cell of its abstract state nearest its mean.

    Returns:
        ``(k, ndim)`` cell indices. A region with nowhere to place the robot gets its own mean
        cell rounded (callers treat it as infeasible through the collision check).
    """
    k = int(regions.max()) + 1 if regions.size and regions.max() >= 0 else 0
    out = np.zeros((k, regions.ndim), dtype=np.int64)
    for i in range(k):
        cells = np.argwhere(regions == i)
        mean = cells.mean(axis=0)
        candidates = cells[placeable[tuple(cells.T)]]
        if candidates.size == 0 and fallback is not None:
            state_cells = np.argwhere(fallback == i)
            candidates = (
                state_cells[placeable[tuple(state_cells.T)]] if state_cells.size else state_cells
            )
        if candidates.size == 0:
            nearest = cells[int(np.argmin(np.linalg.norm(cells - mean, axis=1)))]
            out[i] = nearest
            continue
        out[i] = candidates[int(np.argmin(np.linalg.norm(candidates - mean, axis=1)))]
    return out
