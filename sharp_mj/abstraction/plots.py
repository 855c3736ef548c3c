"""Matplotlib figures: maps, driven paths (abstraction pictures are added by later stages)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sharp_mj.core.maps import OccupancyMap  # noqa: E402

if TYPE_CHECKING:
    from sharp_mj.abstraction.planar import Abstraction
    from sharp_mj.abstraction.workspace_abstraction import WorkspaceAbstraction


def map_axes(
    occ: OccupancyMap, *, title: str = "", size: float = 6.0
) -> tuple[plt.Figure, plt.Axes]:
    """A figure showing ``occ`` top-down in world coordinates (walls dark)."""
    fig, ax = plt.subplots(figsize=(size, size * occ.size[1] / occ.size[0]))
    xmin, xmax, ymin, ymax = occ.bounds
    ax.imshow(
        np.where(occ.occupied, 0.2, 0.95),
        cmap="gray",
        vmin=0,
        vmax=1,
        origin="lower",
        extent=(xmin, xmax, ymin, ymax),
        interpolation="nearest",
    )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title)
    return fig, ax


def save_abstraction_figure(abstraction: Abstraction, out: str | Path, *, title: str = "") -> Path:
    """Write a PNG like the paper's Fig. 6/7: abstract states coloured, critical-region
    centroids as white circles, interface points as white rings."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    occ = abstraction.occupancy
    rng = np.random.default_rng(0)  # fixed colours, so pictures are reproducible
    palette = rng.uniform(0.25, 0.95, size=(max(abstraction.n_states, 1), 3))
    image = np.full((*occ.shape, 3), 0.12)
    free = abstraction.labels >= 0
    image[free] = palette[abstraction.labels[free]]
    regions = abstraction.region_labels >= 0
    image[regions] = 0.5 * image[regions] + 0.5  # critical regions drawn lighter
    size = 6.0 if max(occ.size) <= 30 else 10.0
    fig, ax = plt.subplots(figsize=(size, size * occ.size[1] / occ.size[0]))
    xmin, xmax, ymin, ymax = occ.bounds
    ax.imshow(image, origin="lower", extent=(xmin, xmax, ymin, ymax), interpolation="nearest")
    marker = 7 if size < 8 else 5
    c = abstraction.centroids
    ax.plot(
        c[:, 0],
        c[:, 1],
        "o",
        ms=marker,
        mfc="white",
        mec="black",
        mew=0.8,
        label="region centroids",
    )
    if abstraction.interfaces:
        p = np.array(list(abstraction.interfaces.values()))
        ax.plot(
            p[:, 0], p[:, 1], "o", ms=marker, mfc="none", mec="white", mew=1.5, label="interfaces"
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        title
        or f"{abstraction.n_states} abstract states, {len(abstraction.neighbours)} neighbour pairs"
    )
    ax.legend(loc="upper right", fontsize=7, framealpha=0.7)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return out


def save_workspace_figure(
    abstraction: WorkspaceAbstraction,
    out: str | Path,
    *,
    heights: tuple[float, ...] = (0.6, 0.9, 1.2),
    depths: tuple[float, ...] = (0.5, 0.8),
    title: str = "",
) -> Path:
    """Write a PNG of an arm's workspace abstraction as slices: horizontal (``z`` = each of
    ``heights``) and vertical (``x`` = each of ``depths``) cuts through the voxel grid, states
    coloured, critical regions lighter, obstacles dark grey, region centroids within half a voxel
    of the cut as white circles."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    grid = abstraction.grid
    rng = np.random.default_rng(0)
    palette = rng.uniform(0.25, 0.95, size=(max(abstraction.n_states, 1), 3))
    image = np.full((*grid.shape, 3), 1.0)
    labelled = abstraction.labels >= 0
    image[labelled] = palette[abstraction.labels[labelled]]
    regions = abstraction.region_labels >= 0
    image[regions] = 0.5 * image[regions] + 0.5
    image[abstraction.occupied] = 0.25
    cuts = [(2, z) for z in heights] + [(0, x) for x in depths]
    fig, axes = plt.subplots(1, len(cuts), figsize=(4.4 * len(cuts), 4.6))
    fig.subplots_adjust(wspace=0.35)
    low, high = np.asarray(grid.origin), np.asarray(grid.high)
    for ax, (axis, value) in zip(np.atleast_1d(axes), cuts, strict=True):
        k = int(np.clip((value - low[axis]) // grid.resolution, 0, grid.shape[axis] - 1))
        cut = np.take(image, k, axis=axis)  # the two other axes, in order
        a, b = [i for i in range(3) if i != axis]
        ax.imshow(
            np.transpose(cut, (1, 0, 2)),
            origin="lower",
            extent=(low[a], high[a], low[b], high[b]),
            interpolation="nearest",
        )
        near = np.abs(abstraction.centroids[:, axis] - grid.center_of([k] * 3)[axis])
        c = abstraction.centroids[near <= grid.resolution]
        ax.plot(c[:, a], c[:, b], "o", ms=6, mfc="white", mec="black", mew=0.8)
        ax.set_title(f"{'xyz'[axis]} = {value:.2f} m", fontsize=9)
        ax.set_xlabel(f"{'xyz'[a]} [m]")
        ax.set_ylabel(f"{'xyz'[b]} [m]")
    fig.suptitle(
        title
        or f"{abstraction.n_states} abstract states, {len(abstraction.neighbours)} neighbour pairs"
    )
    fig.savefig(out, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return out
