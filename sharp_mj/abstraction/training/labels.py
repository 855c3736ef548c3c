"""Critical-region labels from motion plans: pass-through counts and the rules that binarise them.

Paper Def. 2 calls a region critical when many solution paths of a class of problems pass through
it while a uniform sampler rarely hits it. The data generator (:mod:`sharp_mj.abstraction.training.dataset`) plans
many start/goal pairs per training map; this module turns the plans into labels and knows nothing
about planning or files. Everything here is a pure function of numpy arrays on one grid
(``[row, col]``, row = y, cells of ``resolution`` metres with the grid's corner at ``origin``).

Two rules are provided and compared in ``docs/model_card_critical_regions.md``:

* :func:`harp_label`, HARP's rule: the pass-through frequency divided by a robust maximum
  (the largest value within ``sigma`` standard deviations of the mean), thresholded at 0.7,
  blurred with a 5 x 5 Gaussian and re-binarised.
* :func:`sharp_label`, the rule the shipped predictor is trained on: **bottlenecks** (cells of the
  openings between rooms that solution paths pass through, grown by ``door_radius`` through
  free space) plus one **hub** per room, or per piece of about :data:`HUB_SPACING` of a long
  room or corridor (the point where the piece's paths meet, grown by ``hub_radius``), lightly
  smoothed and re-binarised.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.spatial.distance import cdist

from sharp_mj.core.exceptions import ArgumentError

HARP_THRESHOLD = 0.7
HARP_SIGMA = 6.0
HARP_BLUR = 1.0  # [cells], standard deviation of the 5 x 5 Gaussian blur
HARP_REBINARISE = 0.25  # keeps one-cell-wide lines, drops isolated cells, fills one-cell gaps
DOOR_RADIUS = 0.6  # [m], growth of a used opening into the rooms it joins
HUB_RADIUS = 0.7  # [m], radius of a room's hub region
MIN_DOOR_FRACTION = 0.005  # least fraction of the paths through an opening for it to count
HUB_PRIOR = 4.0  # weight of the room's own cells, in units of their mean pass-through count
HUB_SPACING = 10.0  # [m], a room side of length L is cut into max(1, round(L / HUB_SPACING)) pieces


def interpolate_path(path: ArrayLike, max_step: float) -> NDArray[np.float64]:
    """Points along the polyline ``path`` ``(n, 2)`` with consecutive points <= ``max_step`` apart.

    Args:
        path: ``(n, d)`` waypoints; only the first two coordinates ``(x, y)`` [m] are used.
        max_step: Largest distance between consecutive output points [m].
    """
    if not max_step > 0:
        raise ArgumentError(f"max_step must be positive, got {max_step}")
    points = np.asarray(path, dtype=float)
    if points.ndim != 2 or points.shape[1] < 2:
        raise ArgumentError(f"a path must be an (n, >=2) array, got shape {points.shape}")
    points = points[:, :2]
    if len(points) < 2:
        return points.copy()
    pieces = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / max_step)))
        t = np.arange(1, n + 1)[:, None] / n
        pieces.append(a + t * (b - a))
    return np.concatenate(pieces)


def path_cells(
    path: ArrayLike,
    shape: tuple[int, int],
    *,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> NDArray[np.int64]:
    """Flat indices of the distinct grid cells a densely interpolated path visits."""
    points = interpolate_path(path, resolution / 4)
    col = np.floor((points[:, 0] - origin[0]) / resolution).astype(np.int64)
    row = np.floor((points[:, 1] - origin[1]) / resolution).astype(np.int64)
    inside = (row >= 0) & (row < shape[0]) & (col >= 0) & (col < shape[1])
    return np.unique(row[inside] * shape[1] + col[inside])


def pass_through_counts(
    paths: Sequence[ArrayLike],
    shape: tuple[int, int],
    *,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
) -> NDArray[np.int32]:
    """Number of paths that pass through each cell; each path counts a cell at most once.

    Paths are interpolated to a quarter of a cell before binning, so no cell a segment crosses
    is skipped (a segment that only grazes a cell corner may be).
    """
    counts = np.zeros(shape[0] * shape[1], dtype=np.int32)
    for path in paths:
        counts[path_cells(path, shape, resolution=resolution, origin=origin)] += 1
    return counts.reshape(shape)


def robust_normaliser(frequency: NDArray[np.floating], *, sigma: float = HARP_SIGMA) -> float:
    """HARP's normaliser: the largest value within ``sigma`` standard deviations of the mean."""
    values = np.asarray(frequency, dtype=float).ravel()
    if values.size == 0 or not values.any():
        return 1.0
    keep = np.abs(values - values.mean()) <= sigma * values.std()
    peak = float(values[keep].max()) if keep.any() else float(values.max())
    return peak if peak > 0 else float(values.max())


def harp_label(
    counts: NDArray[np.integer],
    n_paths: int,
    *,
    free: NDArray[np.bool_] | None = None,
    threshold: float = HARP_THRESHOLD,
    sigma: float = HARP_SIGMA,
    blur: float = HARP_BLUR,
) -> NDArray[np.bool_]:
    """HARP's label: cells crossed by the most paths relative to a robust maximum.

    Args:
        counts: Pass-through counts per cell.
        n_paths: Number of paths counted (the frequency is ``counts / n_paths``).
        free: Cells the label may cover (default: all).
        threshold: Fraction of the normaliser at or above which a cell is critical.
        sigma: Outlier cut of the normaliser, in standard deviations.
        blur: Standard deviation [cells] of the Gaussian blur (truncated to a 5 x 5 kernel);
            the blurred mark is re-binarised at :data:`HARP_REBINARISE`. 0 skips the blur.
    """
    if n_paths < 1:
        raise ArgumentError(f"n_paths must be >= 1, got {n_paths}")
    frequency = np.asarray(counts, dtype=float) / n_paths
    marked = frequency / robust_normaliser(frequency, sigma=sigma) >= threshold
    if blur > 0:
        smooth = ndimage.gaussian_filter(marked.astype(float), blur, mode="constant", radius=2)
        marked = smooth >= HARP_REBINARISE
    return marked if free is None else marked & free


def opening_cells(free: NDArray[np.bool_], rooms: NDArray[np.integer]) -> NDArray[np.bool_]:
    """Free cells outside every room: the door openings cut through walls."""
    return np.asarray(free, dtype=bool) & (np.asarray(rooms) < 0)


def grow(
    seed: NDArray[np.bool_], free: NDArray[np.bool_], radius: float, resolution: float
) -> NDArray[np.bool_]:
    """Cells of ``free`` within ``radius`` [m] of ``seed`` by paths through ``free`` (8-connected)."""
    steps = round(radius / resolution)
    if steps < 1 or not seed.any():
        return seed & free
    structure = np.ones((3, 3), dtype=bool)
    grown = ndimage.binary_dilation(seed & free, structure, iterations=steps, mask=free)
    # 8-connected growth reaches a square; keep the disc of the given Euclidean radius.
    near = ndimage.distance_transform_edt(~seed) * resolution <= radius + 1e-9
    return grown & near


def hub_pieces(
    rooms: NDArray[np.integer], resolution: float, *, spacing: float = HUB_SPACING
) -> NDArray[np.int32]:
    """Cut every room into pieces of about ``spacing`` [m] per side; piece id per cell, ``-1``.

    A room (its cells' bounding box) with sides ``w`` and ``h`` becomes a grid of
    ``max(1, round(w / spacing)) x max(1, round(h / spacing))`` equal pieces, so a hub is never
    further than about ``spacing`` from the cells it serves however long the room is. The hub of
    a long corridor is then a property of its neighbourhood, which a convolutional network can
    see, not of the corridor's far ends.
    """
    rooms = np.asarray(rooms)
    pieces = np.full(rooms.shape, -1, dtype=np.int32)
    found = ndimage.find_objects(np.where(rooms >= 0, rooms + 1, 0).astype(np.int32))
    next_id = 0
    for room, box in enumerate(found):
        if box is None:
            continue
        inside = rooms[box] == room
        local = np.zeros(inside.shape, dtype=np.int32)
        splits = [max(1, round(n * resolution / spacing)) for n in inside.shape]
        for axis, k in enumerate(splits):
            edges = np.linspace(0, inside.shape[axis], k + 1)
            index = np.searchsorted(edges, np.arange(inside.shape[axis]), side="right") - 1
            shape = [1, 1]
            shape[axis] = -1
            local = local * k + index.reshape(shape)
        pieces[box][inside] = next_id + local[inside]
        next_id += splits[0] * splits[1]
    return pieces


def room_hubs(
    counts: NDArray[np.integer],
    rooms: NDArray[np.integer],
    valid: NDArray[np.bool_],
    *,
    prior: float = HUB_PRIOR,
    max_candidates: int = 2000,
) -> dict[int, tuple[int, int]]:
    """The hub cell of every room: where the room's paths meet.

    A room's hub is its weighted geometric median over the room's ``valid`` cells: the valid cell
    (on a sub-grid with at most about ``max_candidates`` cells) that minimises the sum of straight-line distances to the room's
    valid cells, each weighted by its pass-through count plus ``prior`` times the room's mean
    count. With ``prior = 0`` the hub is the centre of the room's traffic; a large prior moves it
    to the centre of the room's free space, which is where a room with no traffic gets its hub.

    Returns:
        Room id -> ``(row, col)`` of its hub, for every room with at least one valid cell.
    """
    rooms = np.asarray(rooms)
    traffic = np.asarray(counts, dtype=float)
    hubs: dict[int, tuple[int, int]] = {}
    for room in np.unique(rooms[rooms >= 0]).tolist():
        cells = np.argwhere((rooms == room) & valid)
        if cells.size == 0:
            continue
        weight = traffic[tuple(cells.T)]
        weight = weight + prior * max(float(weight.mean()), 1.0)
        stride = max(1, math.ceil(math.sqrt(len(cells) / max_candidates)))
        candidates = cells[(cells[:, 0] % stride == 0) & (cells[:, 1] % stride == 0)]
        if candidates.size == 0:
            candidates = cells
        best, best_cost = candidates[0], np.inf
        for start in range(0, len(candidates), 512):
            chunk = candidates[start : start + 512]
            cost = cdist(chunk, cells) @ weight
            k = int(np.argmin(cost))
            if cost[k] < best_cost:
                best, best_cost = chunk[k], float(cost[k])
        hubs[int(room)] = (int(best[0]), int(best[1]))
    return hubs


def sharp_label(
    counts: NDArray[np.integer],
    n_paths: int,
    *,
    free: NDArray[np.bool_],
    valid: NDArray[np.bool_],
    rooms: NDArray[np.integer],
    resolution: float,
    door_radius: float = DOOR_RADIUS,
    hub_radius: float = HUB_RADIUS,
    min_door_fraction: float = MIN_DOOR_FRACTION,
    hubs: bool = True,
    hub_spacing: float = HUB_SPACING,
) -> NDArray[np.bool_]:
    """The label the shipped predictor learns: used bottlenecks plus hubs.

    1. Bottlenecks: the connected pieces of :func:`opening_cells` (one per door) through which at
       least ``min_door_fraction`` of the paths pass (the largest count in the piece), grown by
       ``door_radius`` [m] through free space.
    2. Hubs (if ``hubs``): the :func:`room_hubs` cell of every piece of :func:`hub_pieces`
       (one per room up to about 1.5 ``hub_spacing`` per side), grown by ``hub_radius`` [m].
    3. The union is smoothed with a 3 x 3 box filter and re-binarised at 0.5, then kept to ``free``.

    Args:
        counts: Pass-through counts per cell.
        n_paths: Number of paths counted.
        free: Free cells.
        valid: Cells where the robot's centre may be (free with enough clearance).
        rooms: Room id per cell, ``-1`` outside rooms (walls, openings, solid fill).
        resolution: Cell size [m].
        door_radius: Growth of a used opening [m].
        hub_radius: Radius of a hub region [m].
        min_door_fraction: Least fraction of the paths through an opening.
        hubs: Whether to add hubs (False gives the bottleneck-only rule).
        hub_spacing: Side of the pieces of long rooms that get a hub each [m].
    """
    if n_paths < 1:
        raise ArgumentError(f"n_paths must be >= 1, got {n_paths}")
    free = np.asarray(free, dtype=bool)
    counts = np.asarray(counts)
    pieces, n = ndimage.label(opening_cells(free, rooms), structure=np.ones((3, 3), dtype=bool))
    seed = np.zeros(free.shape, dtype=bool)
    if n:
        peak = ndimage.maximum(counts, labels=pieces, index=np.arange(1, n + 1))
        used = np.flatnonzero(np.asarray(peak) >= max(1.0, min_door_fraction * n_paths)) + 1
        seed = np.isin(pieces, used)
    label = grow(seed, free, door_radius, resolution)
    if hubs:
        centre = np.zeros(free.shape, dtype=bool)
        pieces = hub_pieces(rooms, resolution, spacing=hub_spacing)
        for r, c in room_hubs(counts, pieces, valid).values():
            centre[r, c] = True
        label |= grow(centre, free, hub_radius, resolution)
    smooth = ndimage.uniform_filter(label.astype(float), size=3, mode="constant") >= 0.5
    return smooth & free


def pool_label(label: NDArray[np.bool_], factor: int) -> NDArray[np.bool_]:
    """Coarsen a label by an integer factor: a coarse cell is critical if any fine cell is."""
    if factor == 1:
        return np.asarray(label, dtype=bool).copy()
    rows, cols = label.shape
    padded = np.zeros((-(-rows // factor) * factor, -(-cols // factor) * factor), dtype=bool)
    padded[:rows, :cols] = label
    return np.asarray(
        padded.reshape(padded.shape[0] // factor, factor, -1, factor).any(axis=(1, 3))
    )


def pool_counts(counts: NDArray[np.integer], factor: int) -> NDArray[np.int32]:
    """Coarsen counts by an integer factor (a coarse cell keeps its busiest fine cell's count)."""
    if factor == 1:
        return np.asarray(counts, dtype=np.int32).copy()
    rows, cols = counts.shape
    padded = np.zeros((-(-rows // factor) * factor, -(-cols // factor) * factor), dtype=np.int32)
    padded[:rows, :cols] = counts
    return padded.reshape(padded.shape[0] // factor, factor, -1, factor).max(axis=(1, 3))
