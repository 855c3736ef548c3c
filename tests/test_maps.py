"""Occupancy maps: ROS map_server round trip, geometry helpers, and clear errors on bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sharp_mj.core.exceptions import MapError
from sharp_mj.core.maps import OccupancyMap, load_map, save_map


@pytest.mark.parametrize("fmt", ["png", "pgm"])
def test_round_trip(tmp_path: Path, two_room_map: OccupancyMap, fmt: str) -> None:
    path = save_map(two_room_map, tmp_path / "m.yaml", image_format=fmt)
    loaded = load_map(path)
    np.testing.assert_array_equal(loaded.occupied, two_room_map.occupied)
    assert loaded.resolution == two_room_map.resolution
    assert loaded.origin == two_room_map.origin
    assert loaded.sha256() == two_room_map.sha256()
    assert not list(tmp_path.glob(".*.tmp")), "temporary files must be renamed away"


def test_row_zero_is_the_bottom(tmp_path: Path) -> None:
    grid = np.zeros((4, 5), dtype=bool)
    grid[0, 0] = True  # lower-left cell
    path = save_map(OccupancyMap(grid, 0.5, (1.0, 2.0)), tmp_path / "m.yaml", image_format="pgm")
    from PIL import Image

    pixels = np.asarray(Image.open(path.with_suffix(".pgm")))
    assert pixels[-1, 0] == 0 and pixels[0, 0] == 254  # image row 0 is the top
    occ = load_map(path)
    assert occ.is_occupied_at([1.1, 2.1]) and not occ.is_occupied_at([1.1, 3.9])


def test_geometry_helpers(two_room_map: OccupancyMap) -> None:
    assert two_room_map.size == pytest.approx((15.0, 10.0))
    assert two_room_map.bounds == pytest.approx((0.0, 15.0, 0.0, 10.0))
    cell = two_room_map.cell_of([7.55, 5.05])
    assert tuple(cell) == (50, 75)
    np.testing.assert_allclose(two_room_map.center_of(cell), [7.55, 5.05])
    assert two_room_map.is_occupied_at([7.5, 2.0])  # the wall
    assert not two_room_map.is_occupied_at([7.5, 5.0])  # the door
    assert two_room_map.is_occupied_at([-1.0, 5.0])  # outside counts as occupied


def test_unknown_cells_are_occupied(tmp_path: Path) -> None:
    from PIL import Image

    pixels = np.full((10, 10), 254, dtype=np.uint8)
    pixels[5, 5] = 205  # map_saver's "unknown"
    Image.fromarray(pixels).save(tmp_path / "u.png")
    (tmp_path / "u.yaml").write_text("image: u.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    occ = load_map(tmp_path / "u.yaml")
    assert occ.occupied.sum() == 1 and occ.occupied[4, 5]


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("image: [unclosed", "not valid YAML"),
        ("- a\n- b\n", "expected a YAML mapping"),
        ("image: m.png\nresolution: 0.1\n", "missing key(s): origin"),
        ("image: m.png\nresolution: -1\norigin: [0, 0, 0]\n", "resolution must be positive"),
        (
            "image: m.png\nresolution: abc\norigin: [0, 0, 0]\n",
            "resolution must be a finite number",
        ),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0.5]\n", "rotated maps"),
        ("image: m.png\nresolution: 0.1\norigin: 3\n", "origin must be [x, y, yaw]"),
        (
            "image: nope.png\nresolution: 0.1\norigin: [0, 0, 0]\n",
            "image file 'nope.png' not found",
        ),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fancy\n", "mode must be one of"),
        (
            "image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.9\noccupied_thresh: 0.5\n",
            "free_thresh <= occupied_thresh",
        ),
    ],
)
def test_malformed_yaml_names_file_and_problem(tmp_path: Path, text: str, problem: str) -> None:
    from PIL import Image

    Image.fromarray(np.full((4, 4), 254, dtype=np.uint8)).save(tmp_path / "m.png")
    path = _write(tmp_path, text)
    with pytest.raises(MapError) as info:
        load_map(path)
    assert str(path) in str(info.value)
    assert problem in str(info.value)


def test_missing_yaml(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="map YAML file not found"):
        load_map(tmp_path / "absent.yaml")


def test_corrupt_image(tmp_path: Path) -> None:
    (tmp_path / "m.png").write_bytes(b"\x89PNG not really")
    path = _write(tmp_path, "image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError, match="cannot read the map image"):
        load_map(path)


def test_map_without_free_space(tmp_path: Path) -> None:
    from PIL import Image

    Image.fromarray(np.zeros((5, 5), dtype=np.uint8)).save(tmp_path / "m.png")
    path = _write(tmp_path, "image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError, match="no free space"):
        load_map(path)


def test_invalid_in_memory_maps() -> None:
    with pytest.raises(MapError, match="2D"):
        OccupancyMap(np.zeros(5, dtype=bool), 0.1)
    with pytest.raises(MapError, match="resolution must be positive"):
        OccupancyMap(np.zeros((3, 3), dtype=bool), 0.0)
    with pytest.raises(MapError, match="origin"):
        OccupancyMap(np.zeros((3, 3), dtype=bool), 0.1, (float("nan"), 0.0))
