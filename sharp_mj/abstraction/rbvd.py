"""The region-based Voronoi diagram (RBVD, paper Def. 3) on a grid, in any dimension.

Free space is partitioned by **geodesic** distance through free cells to the nearest critical
region, so every Voronoi cell is connected and walls are respected (HARP's straight-line version
had to split cells afterwards). The distances come from one multi-source Dijkstra run of
:func:`scipy.sparse.csgraph.dijkstra` on the grid graph of free cells (8-connected in 2D,
26-connected in 3D). A free connected component that holds no critical region gets a synthetic
region at its most open cell, so every component has at least one abstract state.

Arrays are indexed like the occupancy grids (``[row, col]`` in 2D, row = y); nothing here knows
about world coordinates (see :mod:`sharp_mj.abstraction.planar`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy import ndimage
from scipy.sparse import csgraph


@dataclass(frozen=True, eq=False)
class RBVD:
    """A region-based Voronoi diagram.

    Attributes:
        labels: Abstract-state id of every cell; ``-1`` for cells outside the partitioned space.
        distance: Geodesic distance in [cells * spacing] from each cell to its region.
        region_labels: Critical-region id of every cell that belongs to a region, else ``-1``.
            Region ``i`` is the region of abstract state ``i``.
        synthetic: ``synthetic[i]`` is True when region ``i`` was added for a component with no
            predicted region.
        neighbours: Sorted ``(i, j)`` pairs, ``i < j``, of abstract states sharing a border.
    """

    labels: NDArray[np.int32]
    distance: NDArray[np.float64]
    region_labels: NDArray[np.int32]
    synthetic: NDArray[np.bool_]
    neighbours: tuple[tuple[int, int], ...]

    @property
    def n_states(self) -> int:
        return int(self.synthetic.size)


def _offsets(ndim: int) -> list[tuple[int, ...]]:
    """Half of the full neighbourhood: one offset of each +-pair."""
    out = []
    for off in itertools.product((-1, 0, 1), repeat=ndim):
        if any(off) and off > tuple(-o for o in off):
            out.append(off)
    return out


def _shifted(array: NDArray, offset: tuple[int, ...]) -> tuple[NDArray, NDArray]:
    """Views ``a[x]`` and ``a[x + offset]`` over every ``x`` where both are inside."""
    src, dst = [], []
    for o, n in zip(offset, array.shape, strict=True):
        src.append(slice(max(0, -o), n - max(0, o)))
        dst.append(slice(max(0, o), n - max(0, -o)))
    return array[tuple(src)], array[tuple(dst)]


def grid_graph(
    mask: NDArray[np.bool_], *, spacing: float = 1.0
) -> tuple[sp.csr_matrix, NDArray[np.int64]]:
    """Sparse graph of the ``True`` cells of ``mask`` with full-neighbourhood edges.

    Returns:
        The symmetric weighted adjacency matrix (edge weight = Euclidean step length times
        ``spacing``) and an array of the node index of every cell (``-1`` outside ``mask``).
    """
    index = np.full(mask.shape, -1, dtype=np.int64)
    index[mask] = np.arange(int(mask.sum()))
    rows, cols, weights = [], [], []
    for offset in _offsets(mask.ndim):
        a, b = _shifted(index, offset)
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
        weights.append(np.full(int(both.sum()), spacing * float(np.linalg.norm(offset))))
    n = int(mask.sum())
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    graph = sp.csr_matrix(
        (np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n, n)
    )
    return graph, index


def build_rbvd(
    space: NDArray[np.bool_],
    regions: NDArray[np.int32],
    *,
    spacing: float = 1.0,
) -> RBVD:
    """Partition ``space`` (True = partitioned cells) around ``regions``.

    Args:
        space: Cells to partition (free cells, or the cells a robot's centre can occupy).
        regions: Region id (``0..k-1``) of every region cell, ``-1`` elsewhere. Region cells
            outside ``space`` are ignored; a region left with no cell in ``space`` is dropped and
            the remaining ids are renumbered in order.
        spacing: Cell size, to express distances in world units.
    """
    space = np.asarray(space, dtype=bool)
    regions = np.where(space, np.asarray(regions), -1).astype(np.int64)
    kept = np.unique(regions[regions >= 0])
    remap = np.full(int(regions.max()) + 2 if regions.size else 1, -1, dtype=np.int64)
    remap[kept] = np.arange(kept.size)
    regions = np.where(regions >= 0, remap[np.maximum(regions, 0)], -1)
    synthetic = [False] * kept.size

    # Components of free space without a region get one at their most open cell.
    structure = ndimage.generate_binary_structure(space.ndim, space.ndim)
    components, n_components = ndimage.label(space, structure=structure)
    if n_components:
        has_region = np.zeros(n_components + 1, dtype=bool)
        has_region[components[regions >= 0]] = True
        clearance = ndimage.distance_transform_edt(space)
        for comp in np.flatnonzero(~has_region[1:]) + 1:
            cells = np.flatnonzero((components == comp).ravel())
            best = cells[int(np.argmax(clearance.ravel()[cells]))]
            regions.ravel()[best] = len(synthetic)
            synthetic.append(True)

    graph, index = grid_graph(space, spacing=spacing)
    labels = np.full(space.shape, -1, dtype=np.int32)
    distance = np.full(space.shape, np.inf)
    sources = index[regions >= 0]
    if sources.size:
        dist, _, nearest = csgraph.dijkstra(
            graph, directed=False, indices=sources, min_only=True, return_predecessors=True
        )
        node_region = np.full(index.max() + 1, -1, dtype=np.int64)
        node_region[index[regions >= 0]] = regions[regions >= 0]
        labels[space] = np.where(nearest >= 0, node_region[np.maximum(nearest, 0)], -1)
        distance[space] = dist
    return RBVD(
        labels=labels,
        distance=distance,
        region_labels=regions.astype(np.int32),
        synthetic=np.asarray(synthetic, dtype=bool),
        neighbours=neighbour_pairs(labels),
    )


def neighbour_pairs(labels: NDArray[np.int32]) -> tuple[tuple[int, int], ...]:
    """``(i, j)`` pairs of labels that touch across a face of the grid (4-/6-connectivity)."""
    pairs: set[tuple[int, int]] = set()
    for axis in range(labels.ndim):
        offset = tuple(1 if k == axis else 0 for k in range(labels.ndim))
        a, b = _shifted(labels, offset)
        touch = (a >= 0) & (b >= 0) & (a != b)
        if touch.any():
            lo = np.minimum(a[touch], b[touch])
            hi = np.maximum(a[touch], b[touch])
            pairs.update(zip(lo.tolist(), hi.tolist(), strict=True))
    return tuple(sorted(pairs))


def border_cells(labels: NDArray[np.int32], i: int, j: int) -> NDArray[np.int64]:
    """Indices ``(k, ndim)`` of the cells of state ``i`` that touch state ``j`` across a face."""
    mask = np.zeros(labels.shape, dtype=bool)
    for axis in range(labels.ndim):
        for sign in (1, -1):
            offset = tuple(sign if k == axis else 0 for k in range(labels.ndim))
            a, b = _shifted(labels, offset)
            m_a, _ = _shifted(mask, offset)
            m_a |= (a == i) & (b == j)
    return np.argwhere(mask)


def best_border_cells(
    labels: NDArray[np.int32], score: NDArray[np.floating]
) -> dict[tuple[int, int], tuple[int, ...]]:
    """For every pair of touching states, the border cell (of either state) with the best score.

    Equivalent to taking the argmax of ``score`` over ``border_cells(labels, i, j)`` and
    ``border_cells(labels, j, i)`` for each pair, in one pass over the grid (ties go to the
    cell with the smallest flat index).

    Returns:
        ``(i, j) -> cell index`` with ``i < j``, for every pair of :func:`neighbour_pairs`.
    """
    flat_index = np.arange(labels.size, dtype=np.int64).reshape(labels.shape)
    keys, cells = [], []
    n = int(labels.max()) + 1 if labels.size else 0
    for axis in range(labels.ndim):
        offset = tuple(1 if k == axis else 0 for k in range(labels.ndim))
        a, b = _shifted(labels, offset)
        ia, ib = _shifted(flat_index, offset)
        touch = (a >= 0) & (b >= 0) & (a != b)
        if touch.any():
            key = np.minimum(a[touch], b[touch]).astype(np.int64) * n + np.maximum(
                a[touch], b[touch]
            )
            keys += [key, key]
            cells += [ia[touch], ib[touch]]
    if not keys:
        return {}
    key, cell = np.concatenate(keys), np.concatenate(cells)
    values = np.asarray(score).ravel()[cell]
    order = np.lexsort((cell, -values, key))  # by pair, then best score, then smallest index
    key, cell = key[order], cell[order]
    first = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    out = {}
    for k, c in zip(key[first].tolist(), cell[first].tolist(), strict=True):
        out[(k // n, k % n)] = tuple(int(v) for v in np.unravel_index(c, labels.shape))
    return out
