"""The UNet, the shipped critical-region weights, bad weights files and the abstraction cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from sharp_mj.abstraction.planar import Abstraction, build_abstraction
from sharp_mj.abstraction.predictor import CriticalRegionPredictor, default_weights_path
from sharp_mj.abstraction.unet import UNet
from sharp_mj.core.exceptions import WeightsError
from sharp_mj.core.maps import OccupancyMap

torch.set_num_threads(1)


@pytest.mark.parametrize("shape", [(37, 51), (1, 17), (75, 64)])
def test_unet_output_matches_odd_input_sizes(shape: tuple[int, int]) -> None:
    net = UNet(base=4, depth=3).eval()
    with torch.inference_mode():
        out = net(torch.zeros(2, 2, *shape))
    assert out.shape == (2, 1, *shape)


def test_unet_3d_output_matches_odd_input_sizes() -> None:
    net = UNet(in_channels=3, base=2, depth=2, dims=3).eval()
    with torch.inference_mode():
        assert net(torch.zeros(1, 3, 9, 5, 7)).shape == (1, 1, 9, 5, 7)


@pytest.fixture(scope="module")
def shipped() -> CriticalRegionPredictor:
    return CriticalRegionPredictor.load(default_weights_path())


def test_shipped_weights_are_small_and_describe_their_training(
    shipped: CriticalRegionPredictor,
) -> None:
    assert default_weights_path().stat().st_size <= 20 * 2**20
    meta = shipped.metadata
    assert len(meta["train_maps"]) >= 30
    assert set(meta["train_maps"]).isdisjoint(meta["val_maps"])
    assert meta["training_time_s"] <= 3600


@pytest.fixture
def two_room_abstraction(
    shipped: CriticalRegionPredictor, two_room_map: OccupancyMap, tmp_path: Path
) -> Abstraction:
    return build_abstraction(robot="husky", env=two_room_map, use_cache=False, cache_dir=tmp_path)


def test_door_of_a_two_room_map_becomes_a_region(two_room_abstraction: Abstraction) -> None:
    abstraction = two_room_abstraction
    regions = abstraction.region_labels
    door = regions[44:57, 74:76]  # the opening of the conftest map
    assert (door >= 0).any(), "no critical region at the door"
    door_state = int(np.bincount(door[door >= 0]).argmax())
    assert not abstraction.synthetic[door_state]
    west = {int(s) for s in np.unique(abstraction.labels[:, 1:74]) if s >= 0}
    east = {int(s) for s in np.unique(abstraction.labels[:, 76:149]) if s >= 0}
    assert abstraction.n_states >= 2
    # The door's state reaches both rooms or neighbours a state in each; every pair is joined.
    near = {door_state, *abstraction.neighbours_of(door_state)}
    assert near & west and near & east
    import networkx as nx

    assert nx.is_connected(abstraction.graph)
    for i, j in abstraction.neighbours:
        assert abstraction.are_neighbours(j, i)
        assert abstraction.alpha(abstraction.interface(i, j)) in (i, j)


def test_alpha_is_the_partition_lookup(two_room_abstraction: Abstraction) -> None:
    abstraction = two_room_abstraction
    occ = abstraction.occupancy
    rng = np.random.default_rng(0)
    xmin, xmax, ymin, ymax = occ.bounds
    points = rng.uniform([xmin, ymin], [xmax, ymax], size=(500, 2))
    seen = set()
    for x in points:
        row, col = occ.cell_of(x)
        state = abstraction.alpha(np.array([x[0], x[1], 0.3]))  # a yaw does not matter
        assert state == int(abstraction.labels[row, col])
        seen.add(state)
    assert -1 in seen and len(seen - {-1}) == abstraction.n_states  # walls and every state


# -- bad weights ----------------------------------------------------------------------------------
def _tiny(path: Path, base: int = 4) -> Path:
    return CriticalRegionPredictor(UNet(base=base, depth=2)).save(path)


def test_missing_weights_file(tmp_path: Path) -> None:
    with pytest.raises(WeightsError, match="not found"):
        CriticalRegionPredictor.load(tmp_path / "none.pt")


def test_truncated_weights_file(tmp_path: Path) -> None:
    path = _tiny(tmp_path / "w.pt")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(WeightsError, match="cannot read"):
        CriticalRegionPredictor.load(path)


def test_file_of_another_format(tmp_path: Path) -> None:
    text = tmp_path / "notes.pt"
    text.write_text("these are not weights\n")
    with pytest.raises(WeightsError, match="cannot read"):
        CriticalRegionPredictor.load(text)
    plain = tmp_path / "plain.pt"
    torch.save(UNet(base=4, depth=2).state_dict(), plain)  # a bare state dict, no header
    with pytest.raises(WeightsError, match="not a critical-region predictor file"):
        CriticalRegionPredictor.load(plain)


def test_state_dict_of_another_network_size(tmp_path: Path) -> None:
    path = _tiny(tmp_path / "w.pt", base=4)
    payload = torch.load(path, weights_only=True)
    payload["state_dict"] = UNet(base=8, depth=2).state_dict()
    torch.save(payload, path)
    with pytest.raises(WeightsError, match="do not match the network"):
        CriticalRegionPredictor.load(path)


# -- the abstraction cache -------------------------------------------------------------------
def test_cache_key_follows_map_footprint_and_weights(
    two_room_map: OccupancyMap, tmp_path: Path
) -> None:
    w1 = _tiny(tmp_path / "w1.pt")
    w2 = _tiny(tmp_path / "w2.pt", base=6)
    cache = tmp_path / "cache"

    def key(robot: str = "husky", env: OccupancyMap = two_room_map, weights: Path = w1) -> str:
        return build_abstraction(robot=robot, env=env, weights=weights, cache_dir=cache).key

    base = key()
    assert key() == base and (cache / f"{base}.npz").is_file()
    grid = two_room_map.occupied.copy()
    grid[20:25, 20:25] = True
    assert key(env=OccupancyMap(grid, 0.1)) != base
    assert key(env=two_room_map.with_name("renamed")) == base  # the name is not the map
    assert key(robot="point") != base and key(robot="limo") != base
    assert key(weights=w2) != base


def test_damaged_cache_file_is_rebuilt(two_room_map: OccupancyMap, tmp_path: Path) -> None:
    weights, cache = _tiny(tmp_path / "w.pt"), tmp_path / "cache"
    first = build_abstraction(robot="husky", env=two_room_map, weights=weights, cache_dir=cache)
    path = cache / f"{first.key}.npz"
    for damage in (b"garbage", path.read_bytes()[:200]):
        path.write_bytes(damage)
        again = build_abstraction(robot="husky", env=two_room_map, weights=weights, cache_dir=cache)
        np.testing.assert_array_equal(again.labels, first.labels)
        assert again.neighbours == first.neighbours
        reloaded = build_abstraction(
            robot="husky", env=two_room_map, weights=weights, cache_dir=cache
        )
        np.testing.assert_array_equal(reloaded.labels, first.labels)
