"""Matplotlib figures: maps, driven paths (abstraction pictures are added by later stages)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from sharp_mj.maps import OccupancyMap  # noqa: E402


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


def save_path_figure(
    occ: OccupancyMap,
    path: NDArray[np.float64],
    out: str | Path,
    *,
    route: NDArray[np.float64] | None = None,
    goal: Sequence[float] | None = None,
    title: str = "",
) -> Path:
    """Write a PNG of the map with a driven path (and the route it followed)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = map_axes(occ, title=title)
    if route is not None:
        ax.plot(route[:, 0], route[:, 1], "--", color="tab:blue", lw=1, label="route")
    ax.plot(path[:, 0], path[:, 1], "-", color="tab:orange", lw=1.5, label="driven")
    ax.plot(*path[0, :2], "o", color="tab:green", label="start")
    if goal is not None:
        ax.plot(goal[0], goal[1], "*", color="tab:red", ms=12, label="goal")
    ax.legend(loc="upper right", fontsize=8)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return out
