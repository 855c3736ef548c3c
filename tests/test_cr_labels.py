"""Critical-region labels, the dataset files and a few training steps, on small real plans."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sharp_mj.abstraction.training.dataset import (
    CriticalRegionDataset,
    MapSpec,
    dihedral,
    load_sample,
    load_split,
    make_sample,
    map_specs,
    plan_pairs,
    save_sample,
    write_manifest,
)
from sharp_mj.abstraction.training.labels import (
    harp_label,
    interpolate_path,
    pass_through_counts,
    robust_normaliser,
    room_hubs,
    sharp_label,
)
from sharp_mj.core.exceptions import MapError, UnknownNameError, WeightsError

RES = 0.1


def _corridor_map() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """6 x 3 m: two rooms whose valid cells meet only through a corridor one cell wide.

    Returns ``(free, valid, rooms)``; the corridor (row 15, cols 28-31) belongs to no room.
    """
    free = np.zeros((30, 60), dtype=bool)
    free[2:28, 2:28] = True  # west room
    free[2:28, 32:58] = True  # east room
    free[14:17, 28:32] = True  # a passage three cells wide ...
    valid = free.copy()
    valid[14, 28:32] = valid[16, 28:32] = False  # ... where the robot's centre fits one cell wide
    rooms = np.full(free.shape, -1, dtype=np.int16)
    rooms[2:28, 2:28] = 0
    rooms[2:28, 32:58] = 1
    return free, valid, rooms


def test_every_path_crosses_the_corridor_cell_and_it_is_labelled_critical() -> None:
    free, valid, rooms = _corridor_map()
    rng = np.random.default_rng(3)
    west = np.argwhere(valid & (rooms == 0))
    east = np.argwhere(valid & (rooms == 1))
    pairs = np.stack(
        [
            (west[rng.integers(len(west), size=12)][:, ::-1] + 0.5) * RES,
            (east[rng.integers(len(east), size=12)][:, ::-1] + 0.5) * RES,
        ],
        axis=1,
    )
    paths, stats = plan_pairs(valid, RES, pairs, seed=0, time_limit_s=2.0)
    assert stats["n_solved"] == 12 and len(paths) == 12
    counts = pass_through_counts(paths, free.shape, resolution=RES)
    assert (counts[15, 28:32] == 12).all()  # every path crosses every corridor cell, once
    assert counts.max() == 12
    label = sharp_label(counts, 12, free=free, valid=valid, rooms=rooms, resolution=RES)
    assert label[15, 28:32].all()
    assert not label[5, 5] and not label[25, 55]  # room corners far from the door and hubs
    assert harp_label(counts, 12, free=free)[15, 29:31].all()
    # An unused opening is not a bottleneck: with no paths, only hubs remain.
    quiet = sharp_label(
        np.zeros_like(counts), 12, free=free, valid=valid, rooms=rooms, resolution=RES
    )
    assert not quiet[15, 28:32].any() and quiet.any()


def test_a_path_counts_each_cell_once_and_is_interpolated() -> None:
    back_and_forth = np.array([[0.05, 0.05], [0.95, 0.05], [0.05, 0.05], [0.95, 0.05]])
    counts = pass_through_counts([back_and_forth], (2, 10), resolution=RES)
    assert counts[0].tolist() == [1] * 10 and counts[1].sum() == 0
    dense = interpolate_path([[0.0, 0.0], [1.0, 0.0]], 0.3)
    assert np.all(np.linalg.norm(np.diff(dense, axis=0), axis=1) <= 0.3 + 1e-12)
    assert dense[0].tolist() == [0.0, 0.0] and dense[-1].tolist() == [1.0, 0.0]
    with pytest.raises(ValueError, match="max_step"):
        interpolate_path(back_and_forth, 0.0)


def test_robust_normaliser_ignores_an_outlier() -> None:
    values = np.full(1000, 0.2)
    values[:500] = 0.1
    values[0] = 50.0
    assert robust_normaliser(values) == pytest.approx(0.2)
    assert robust_normaliser(np.zeros(4)) == 1.0


def test_hub_of_a_quiet_room_is_its_centre_and_traffic_pulls_it() -> None:
    rooms = np.zeros((21, 21), dtype=np.int16)
    valid = np.ones((21, 21), dtype=bool)
    assert room_hubs(np.zeros((21, 21)), rooms, valid) == {0: (10, 10)}
    counts = np.zeros((21, 21))
    counts[:, 2] = 100.0  # a busy lane along the west wall
    (r, c) = room_hubs(counts, rooms, valid, prior=0.2)[0]
    assert r == 10 and c < 6


def _small_spec(n_pairs: int = 12) -> MapSpec:
    return MapSpec("gen_27", "train", 27, "", n_pairs)  # a 10 x 10 m plan with 5 rooms


def test_dataset_sample_is_deterministic_and_round_trips(tmp_path: Path) -> None:
    arrays, meta = make_sample(_small_spec())
    again, meta2 = make_sample(_small_spec())
    for key in arrays:
        np.testing.assert_array_equal(arrays[key], again[key])
    assert {k: v for k, v in meta.items() if k != "plan_time_s"} == {
        k: v for k, v in meta2.items() if k != "plan_time_s"
    }
    assert meta["n_paths"] == 12 and meta["planner"] == "rrt_connect"
    assert meta["counts_sum"] == int(arrays["counts"].sum()) > 0
    path = save_sample(tmp_path / "train" / "gen_27.npz", arrays, meta)
    sample = load_sample(path)
    np.testing.assert_array_equal(sample.counts, arrays["counts"])
    manifest = write_manifest(tmp_path)
    (entry,) = manifest["samples"]
    assert (
        entry["map_id"] == "gen_27" and entry["seed"] == 27 and entry["file"] == "train/gen_27.npz"
    )
    assert json.loads((tmp_path / "manifest.json").read_text()) == manifest
    assert [s.map_id for s in load_split(tmp_path, "train")] == ["gen_27"]
    x, label, free = sample.network_arrays("sharp")
    assert x.shape == (2, 50, 50) and label.shape == free.shape == (50, 50)
    assert label.any() and not (label & ~free).any()
    assert sample.fine_label("doors").sum() < sample.fine_label("sharp").sum()


def test_bad_dataset_input_is_reported(tmp_path: Path) -> None:
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip file")
    with pytest.raises(MapError, match="junk.npz"):
        load_sample(junk)
    with pytest.raises(MapError, match="no 'val' samples"):
        load_split(tmp_path, "val")
    with pytest.raises(UnknownNameError, match="'buildings'"):
        map_specs("holdout", 3)


def test_split_seeds_match_the_training_generator() -> None:
    from sharp_mj.environments.floorgen import training_floorplans

    specs = map_specs("train", 2, seed=5)
    plans = training_floorplans(2, seed=5)
    assert [s.plan().walls for s in specs] == [p.walls for p in plans]
    assert set(s.seed for s in map_specs("train", 20)).isdisjoint(
        s.seed for s in map_specs("test", 20)
    )


def test_dihedral_augmentation_is_the_group_of_the_square() -> None:
    a = np.arange(12.0).reshape(1, 3, 4)
    images = [dihedral(a, k) for k in range(8)]
    assert len({im.tobytes() + bytes(im.shape) for im in images}) == 8
    for k, im in enumerate(images):  # every element has an inverse among the 8
        assert any(np.array_equal(dihedral(im, j), a) for j in range(8)), k
    with pytest.raises(ValueError):
        dihedral(a, 8)


def test_crops_keep_input_label_and_mask_aligned(tmp_path: Path) -> None:
    arrays, meta = make_sample(_small_spec(6))
    sample = load_sample(save_sample(tmp_path / "s.npz", arrays, meta))
    data = CriticalRegionDataset([sample], crop=64)
    rng = np.random.default_rng(0)
    for _ in range(8):
        x, y, m = data.crop_of(0, rng)
        assert x.shape == (2, 64, 64) and y.shape == m.shape == (1, 64, 64)
        occupied = x[0] > 0.5
        assert not (y[0].astype(bool) & occupied).any()  # labels only on free cells
        np.testing.assert_array_equal(m[0].astype(bool), ~occupied)


def test_a_few_training_steps_write_loadable_weights_and_resume(tmp_path: Path) -> None:
    from sharp_mj.abstraction.predictor import CriticalRegionPredictor
    from sharp_mj.abstraction.training.training import TrainConfig, train

    arrays, meta = make_sample(_small_spec(6))
    sample = load_sample(save_sample(tmp_path / "s.npz", arrays, meta))
    config = TrainConfig(base=4, depth=2, crop=32, batch_size=2, repeats=1, max_epochs=2, threads=1)
    first = train([sample], [sample], tmp_path / "run", config=config)
    assert [r.epoch for r in first.history] == [1, 2] and first.weights.is_file()
    predictor = CriticalRegionPredictor.load(first.weights)
    assert predictor.network.config["base"] == 4 and predictor.metadata["train_maps"] == ["gen_27"]
    longer = TrainConfig(**{**config.__dict__, "max_epochs": 3})
    resumed = train([sample], [sample], tmp_path / "run", config=longer)
    assert [r.epoch for r in resumed.history] == [1, 2, 3]
    assert resumed.history[:2] == first.history
    other = TrainConfig(**{**config.__dict__, "base": 8})
    with pytest.raises(WeightsError, match="another configuration"):
        train([sample], [sample], tmp_path / "run", config=other)


def test_long_rooms_get_one_hub_piece_per_ten_metres() -> None:
    from sharp_mj.abstraction.training.labels import hub_pieces

    rooms = np.full((40, 320), -1, dtype=np.int16)
    rooms[2:38, 2:298] = 0  # a 29.6 x 3.6 m corridor: three pieces along it
    rooms[2:38, 300:318] = 1  # a small room: one piece
    pieces = hub_pieces(rooms, RES)
    assert sorted(np.unique(pieces[rooms == 0]).tolist()) == [0, 1, 2]
    assert np.unique(pieces[rooms == 1]).tolist() == [3]
    assert (pieces[rooms < 0] == -1).all()
    sizes = np.bincount(pieces[rooms == 0])
    assert sizes.max() - sizes.min() <= 36  # equal pieces up to one column of cells
