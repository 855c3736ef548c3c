"""Region-based Voronoi diagram and critical-region extraction on hand-made grids."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from sharp_mj.abstraction.critical_regions import extract_regions, region_centroids
from sharp_mj.abstraction.rbvd import border_cells, build_rbvd, grid_graph
from tests.conftest import two_room_grid


def _regions_two_rooms() -> np.ndarray:
    regions = np.full((100, 150), -1, dtype=np.int32)
    regions[20:30, 20:30] = 0  # inside the left room
    regions[60:70, 110:120] = 1  # inside the right room
    return regions


def test_geodesic_partition_respects_walls() -> None:
    free = ~two_room_grid()
    rbvd = build_rbvd(free, _regions_two_rooms(), spacing=0.1)
    assert rbvd.n_states == 2 and rbvd.neighbours == ((0, 1),)
    # Cell (98, 60) lies in the left room's upper corner: straight-line nearer region 1 (64
    # cells against 81), geodesically nearer region 0 (81 against ~89 through the door).
    centre0, centre1, cell = np.array([25, 25]), np.array([65, 115]), np.array([98, 60])
    assert np.linalg.norm(cell - centre1) < np.linalg.norm(cell - centre0)
    assert rbvd.labels[98, 60] == 0
    assert (rbvd.labels[1:99, 1:50] == 0).all() and (rbvd.labels[1:99, 76:149] == 1).all()
    assert (rbvd.labels[~free] == -1).all() and (rbvd.labels[free] >= 0).all()


def test_cells_are_connected() -> None:
    rng = np.random.default_rng(0)
    grid = two_room_grid()
    grid[rng.random(grid.shape) < 0.05] = True  # clutter
    free = ~grid
    regions = np.full(grid.shape, -1, dtype=np.int32)
    for i, (r, c) in enumerate([(20, 20), (80, 30), (50, 110), (20, 130), (85, 140)]):
        regions[r - 2 : r + 3, c - 2 : c + 3] = i
    rbvd = build_rbvd(free, regions, spacing=0.1)
    structure = ndimage.generate_binary_structure(2, 2)
    for state in range(rbvd.n_states):
        _, n = ndimage.label(rbvd.labels == state, structure=structure)
        assert n == 1, f"state {state} has {n} pieces"


def test_component_without_a_region_gets_a_synthetic_state() -> None:
    grid = two_room_grid()
    grid[44:57, 74:76] = True  # close the door: two free components
    regions = np.full(grid.shape, -1, dtype=np.int32)
    regions[20:30, 20:30] = 0
    rbvd = build_rbvd(~grid, regions, spacing=0.1)
    assert rbvd.n_states == 2 and rbvd.synthetic.tolist() == [False, True]
    assert rbvd.neighbours == ()
    assert (rbvd.labels[1:99, 76:149] == 1).all()


def test_border_cells_lie_between_the_two_states() -> None:
    free = ~two_room_grid()
    rbvd = build_rbvd(free, _regions_two_rooms(), spacing=0.1)
    cells = border_cells(rbvd.labels, 0, 1)
    assert len(cells) > 0
    assert (rbvd.labels[tuple(cells.T)] == 0).all()
    near = [rbvd.labels[r - 1 : r + 2, c - 1 : c + 2] for r, c in cells]
    assert all((n == 1).any() for n in near)


def test_grid_graph_weights() -> None:
    mask = np.ones((2, 2), dtype=bool)
    graph, index = grid_graph(mask, spacing=0.5)
    assert graph.nnz == 12  # 6 undirected edges
    assert graph[index[0, 0], index[1, 1]] == np.float64(0.5 * np.sqrt(2))


def test_extract_regions_drops_tiny_components_and_orders_by_size() -> None:
    prob = np.zeros((30, 30))
    prob[2:5, 2:5] = 0.9  # 9 cells
    prob[10:20, 10:20] = 0.8  # 100 cells
    prob[25, 25] = 1.0  # 1 cell: dropped
    regions = extract_regions(prob, np.ones((30, 30), dtype=bool), threshold=0.5, min_cells=5)
    assert set(np.unique(regions)) == {-1, 0, 1}
    assert (regions == 0).sum() == 100 and (regions == 1).sum() == 9


def test_region_centroid_is_placeable() -> None:
    regions = np.full((20, 20), -1, dtype=np.int32)
    regions[5:15, 5:15] = 0
    placeable = np.zeros((20, 20), dtype=bool)
    placeable[5:8, 5:8] = True  # only a corner of the region fits the robot
    (centroid,) = region_centroids(regions, placeable)
    assert placeable[tuple(centroid)] and tuple(centroid) == (7, 7)
