"""Hand-made maps and abstractions for the planner's tests."""

from __future__ import annotations

import numpy as np

from sharp_mj.abstraction.planar import Abstraction, abstract_from_probability
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.robots_xml import get_robot


def three_room_map() -> OccupancyMap:
    """12 x 4 m at 0.1 m: rooms [0, 4), [4, 8), [8, 12) along x, 1.2 m doors at y in [1.4, 2.6)."""
    grid = np.zeros((40, 120), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    for col in (40, 80):
        grid[:, col - 1 : col + 1] = True
        grid[14:26, col - 1 : col + 1] = False
    return OccupancyMap(grid, 0.1, (0.0, 0.0), "three_rooms")


def three_room_abstraction(robot: str = "point") -> Abstraction:
    """Critical regions in the middle of each room: three states in a row, 0 - 1 - 2."""
    occ = three_room_map()
    prob = np.zeros(occ.shape, dtype=np.float32)
    for cx in (20, 60, 100):
        prob[15:25, cx - 5 : cx + 5] = 1.0
    return abstract_from_probability(occ, prob, get_robot(robot), min_cells=4)


def state_of_room(abstraction: Abstraction, x: float) -> int:
    """The abstract state at ``x`` on the doors' line (``y = 2``) of :func:`three_room_map`."""
    return abstraction.alpha([x, 2.0])
