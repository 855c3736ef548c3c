"""Shared fixtures: small hand-made maps written as ROS map files.

Nothing a test reads comes from outside the checkout and the test's own folders: the abstraction
cache goes to a folder of this session. ``sharp_mj`` is imported before numpy, so that the suite
runs with the portable floating-point profile (:mod:`sharp_mj.core.numerics`) on any machine.
"""

from __future__ import annotations

import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SHARP_MJ_CACHE", tempfile.mkdtemp(prefix="sharp-mj-cache-"))

import sharp_mj  # noqa: E402, F401  (before numpy: its kernels are chosen when it loads)

# isort: split
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from sharp_mj.core.maps import OccupancyMap, save_map  # noqa: E402


def two_room_grid() -> np.ndarray:
    """15 x 10 m at 0.1 m: two rooms split by a wall at x = 7.5 m with a 1.3 m door."""
    grid = np.zeros((100, 150), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[:, 74:76] = True
    grid[44:57, 74:76] = False  # the door: y in [4.4, 5.7)
    return grid


@pytest.fixture(scope="session")
def two_room_map() -> OccupancyMap:
    return OccupancyMap(two_room_grid(), 0.1, (0.0, 0.0), "two_room")


@pytest.fixture(scope="session")
def two_room_yaml(tmp_path_factory: pytest.TempPathFactory, two_room_map: OccupancyMap) -> Path:
    return save_map(two_room_map, tmp_path_factory.mktemp("maps") / "two_room.yaml")
