"""Training data of the critical-region predictor: plans per map, stored counts, labelled batches.

For every map (a generated floor plan, or one of the test buildings) :func:`make_sample` samples
start/goal pairs in different rooms, plans each with OMPL in ``R^2`` on a grid validity check
(clearance >= :data:`CLEARANCE`, so paths fit a Husky-sized base), and counts how many paths pass
through each 0.1 m cell (:mod:`sharp_mj.abstraction.training.labels`). A sample file stores the map, the counts, the
room of every cell, the doors and the planning statistics; labels are computed from the counts
when the data is loaded, so the labelling rule can change without replanning. Files are
compressed ``.npz`` (no pickles) plus one ``manifest.json`` per data folder.

:class:`CriticalRegionDataset` serves network inputs at :data:`~sharp_mj.abstraction.predictor.
PREDICTOR_RESOLUTION` with the dihedral augmentation (the 8 rotations and flips of the square).
"""

from __future__ import annotations

import hashlib
import json
import time
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from sharp_mj.abstraction.predictor import (
    PREDICTOR_RESOLUTION,
    input_features,
    resample,
    scale_factor,
)
from sharp_mj.abstraction.training.labels import (
    harp_label,
    pass_through_counts,
    pool_label,
    sharp_label,
)
from sharp_mj.core.exceptions import ArgumentError, MapError, UnknownNameError
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.environments.floorplan import FloorPlan, cells_in, clearance_grid, rasterize

CLEARANCE = 0.4  # [m], least clearance of a path point (Husky half-width plus margin)
PLANNER = "rrt_connect"
PLAN_CHECKS = (
    1_000_000  # validity checks per query (about 1.5 s of the grid lookup on the development CPU):
)
# a query that finds nothing within them fails alike on every machine, so the sample is the same
PLAN_TIME_LIMIT = 20.0  # [s] per query, a backstop for a slow machine
MIN_PAIR_DISTANCE = 2.0  # [m], least straight-line distance between a start and its goal
SPLIT_SEEDS = {"train": 0, "val": 1, "test": 2}
SPLITS = (*SPLIT_SEEDS, "buildings")
FORMAT = "sharp-mj-critical-region-sample"
VERSION = 1
Rule = Literal["sharp", "harp", "doors"]
RULES: tuple[str, ...] = ("sharp", "harp", "doors")


@dataclass(frozen=True)
class MapSpec:
    """One map of the dataset and how to plan on it.

    Attributes:
        map_id: File stem, unique in the dataset.
        split: ``train``, ``val``, ``test`` or ``buildings``.
        seed: Generator seed of the floor plan (``-1`` for a test building).
        building: Test building name (``""`` for generated plans).
        n_pairs: Start/goal pairs to plan.
    """

    map_id: str
    split: str
    seed: int
    building: str
    n_pairs: int

    def plan(self) -> FloorPlan:
        """The floor plan."""
        if self.building:
            from sharp_mj.environments.buildings import building

            return building(self.building)
        from sharp_mj.environments.floorgen import generate_floorplan

        return generate_floorplan(self.seed, name=self.map_id)


def map_specs(split: str, n: int, *, n_pairs: int = 300, seed: int | None = None) -> list[MapSpec]:
    """The first ``n`` maps of ``split``; generated maps use the seeds of ``training_floorplans``.

    Args:
        split: One of :data:`SPLITS`; ``buildings`` lists S1, S2, L1, L2, L3 (``n`` caps it).
        n: Number of maps.
        n_pairs: Pairs per map (the 75 m buildings get twice as many).
        seed: Master seed of a generated split (default :data:`SPLIT_SEEDS`).
    """
    if split not in SPLITS:
        raise UnknownNameError("dataset split", split, SPLITS)
    if n < 1 or n_pairs < 1:
        raise MapError(f"need n >= 1 and n_pairs >= 1, got n={n}, n_pairs={n_pairs}")
    if split == "buildings":
        from sharp_mj.environments.buildings import ENVIRONMENT_NAMES

        return [
            MapSpec(name, split, -1, name, n_pairs if name.startswith("s") else 2 * n_pairs)
            for name in ENVIRONMENT_NAMES[:n]
        ]
    master = SPLIT_SEEDS[split] if seed is None else seed
    seeds = np.random.SeedSequence(master).generate_state(n)
    return [
        MapSpec(f"{split}_{master}_{i:03d}", split, int(s), "", n_pairs)
        for i, s in enumerate(seeds)
    ]


def room_grid(plan: FloorPlan, shape: tuple[int, int], resolution: float) -> NDArray[np.int16]:
    """Index of the room (in ``plan.rooms``) holding each cell centre, ``-1`` elsewhere."""
    grid = np.full(shape, -1, dtype=np.int16)
    for i, room in enumerate(plan.rooms):
        grid[cells_in(room.rect, shape, resolution)] = i
    return grid


def door_rects(plan: FloorPlan) -> NDArray[np.float64]:
    """``(k, 4)`` ``[xmin, ymin, xmax, ymax]`` of the openings of the plan's doors [m]."""
    return np.array([d.opening().as_list() for d in plan.doors], dtype=float).reshape(-1, 4)


def room_rects(plan: FloorPlan) -> NDArray[np.float64]:
    """``(k, 4)`` ``[xmin, ymin, xmax, ymax]`` of the plan's room interiors [m]."""
    return np.array([r.rect.as_list() for r in plan.rooms], dtype=float).reshape(-1, 4)


def sample_pairs(
    valid: NDArray[np.bool_],
    rooms: NDArray[np.integer],
    n: int,
    rng: np.random.Generator,
    *,
    resolution: float,
    min_distance: float = MIN_PAIR_DISTANCE,
) -> NDArray[np.float64]:
    """``(n, 2, 2)`` start/goal ``(x, y)`` pairs: valid cell centres in different rooms."""
    cells = np.argwhere(valid & (rooms >= 0))
    if len(np.unique(rooms[tuple(cells.T)])) < 2:
        raise MapError("pairs need valid cells in at least two rooms")
    out = np.empty((n, 2, 2))
    k = 0
    while k < n:
        a, b = cells[rng.integers(len(cells), size=2)]
        if rooms[tuple(a)] == rooms[tuple(b)]:
            continue
        xa, xb = (a[::-1] + 0.5) * resolution, (b[::-1] + 0.5) * resolution
        if np.linalg.norm(xa - xb) < min_distance:
            continue
        out[k] = xa, xb
        k += 1
    return out


def plan_pairs(
    valid: NDArray[np.bool_],
    resolution: float,
    pairs: NDArray[np.float64],
    *,
    seed: int,
    planner: str = PLANNER,
    time_limit_s: float = PLAN_TIME_LIMIT,
    max_checks: int = PLAN_CHECKS,
) -> tuple[list[NDArray[np.float64]], dict[str, float]]:
    """Plan every pair on the grid ``valid`` (origin ``(0, 0)``); returns solved paths and stats."""
    from sharp_mj.motion.ompl_adapter import PlanningSpace, plan_path

    rows, cols = valid.shape

    def is_valid(q: NDArray[np.float64]) -> bool:
        r, c = int(q[1] / resolution), int(q[0] / resolution)
        return 0 <= r < rows and 0 <= c < cols and bool(valid[r, c])

    space = PlanningSpace.real_vector([0.0, 0.0], [cols * resolution, rows * resolution])
    seeds = np.random.SeedSequence(seed).generate_state(len(pairs))
    paths, failed, t0 = [], 0, time.perf_counter()
    for (start, goal), s in zip(pairs, seeds, strict=True):
        result = plan_path(
            space, is_valid, start, goal, planner=planner, seed=int(s) % (2**31),
            time_limit_s=time_limit_s, max_checks=max_checks, validity_resolution=resolution / 2,
            max_step=resolution / 2,
        )  # fmt: skip
        if result.solved:
            paths.append(np.array(result.path))
        else:
            failed += 1
    stats = {"n_solved": len(paths), "n_failed": failed, "plan_time_s": time.perf_counter() - t0}
    return paths, stats


def make_sample(spec: MapSpec) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    """Plan on one map and return its arrays and metadata (deterministic for the spec)."""
    plan = spec.plan()
    occ = rasterize(plan)
    res = occ.resolution
    valid = clearance_grid(occ) >= CLEARANCE
    rooms = room_grid(plan, occ.shape, res)
    key = zlib.crc32(spec.building.encode()) if spec.building else spec.seed
    rng = np.random.default_rng(np.random.SeedSequence([key, spec.n_pairs]))
    pairs = sample_pairs(valid, rooms, spec.n_pairs, rng, resolution=res)
    paths, stats = plan_pairs(valid, res, pairs, seed=int(rng.integers(2**31)))
    counts = pass_through_counts(paths, occ.shape, resolution=res)
    arrays = {
        "occupied": occ.occupied,
        "counts": counts,
        "rooms": rooms,
        "doors": door_rects(plan),
        "room_rects": room_rects(plan),
        "pairs": pairs,
    }
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "map_id": spec.map_id,
        "split": spec.split,
        "seed": spec.seed,
        "building": spec.building,
        "planner": PLANNER,
        "clearance": CLEARANCE,
        "resolution": res,
        "shape": list(occ.shape),
        "n_pairs": spec.n_pairs,
        "n_paths": stats["n_solved"],
        "n_failed": stats["n_failed"],
        "plan_time_s": round(stats["plan_time_s"], 3),
        "counts_max": int(counts.max()),
        "counts_sum": int(counts.sum()),
        "n_rooms": len(plan.rooms),
        "n_doors": len(plan.doors),
    }
    return arrays, meta


def save_sample(path: Path, arrays: dict[str, NDArray[Any]], meta: dict[str, Any]) -> Path:
    """Write one sample atomically as a compressed ``.npz``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.npz")
    payload: dict[str, Any] = {"meta": np.array(json.dumps(meta, sort_keys=True)), **arrays}
    np.savez_compressed(tmp, **payload)
    tmp.replace(path)
    return path


@dataclass(frozen=True, eq=False)
class MapSample:
    """One stored map: its grid, pass-through counts, rooms and doors (see :func:`make_sample`)."""

    meta: dict[str, Any]
    occupied: NDArray[np.bool_]
    counts: NDArray[np.int32]
    rooms: NDArray[np.int16]
    doors: NDArray[np.float64]
    room_rects: NDArray[np.float64]
    _labels: dict[str, NDArray[np.bool_]] = field(default_factory=dict, repr=False)

    @property
    def map_id(self) -> str:
        return str(self.meta["map_id"])

    @property
    def resolution(self) -> float:
        return float(self.meta["resolution"])

    def fine_label(self, rule: str = "sharp") -> NDArray[np.bool_]:
        """The label on the map's own grid under ``rule`` (one of :data:`RULES`), cached."""
        if rule not in RULES:
            raise UnknownNameError("labelling rule", rule, RULES)
        if rule not in self._labels:
            free = ~self.occupied
            n = max(int(self.meta["n_paths"]), 1)
            if rule == "harp":
                label = harp_label(self.counts, n, free=free)
            else:
                valid = clearance_grid(OccupancyMap(self.occupied, self.resolution)) >= CLEARANCE
                label = sharp_label(
                    self.counts, n, free=free, valid=valid, rooms=self.rooms,
                    resolution=self.resolution, hubs=rule == "sharp",
                )  # fmt: skip
            self._labels[rule] = label
        return self._labels[rule]

    def network_arrays(
        self, rule: str = "sharp"
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_]]:
        """``(input (2, h, w), label (h, w), free (h, w))`` at the predictor's resolution."""
        factor = scale_factor(self.resolution)
        coarse = resample(self.occupied, factor)
        label = pool_label(self.fine_label(rule), factor)[: coarse.shape[0], : coarse.shape[1]]
        return input_features(coarse, PREDICTOR_RESOLUTION), label & ~coarse, ~coarse


def load_sample(path: str | Path) -> MapSample:
    """Read a sample written by :func:`save_sample` (``MapError`` if it is not one)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {k: data[k] for k in ("occupied", "counts", "rooms", "doors", "room_rects")}
    except (OSError, ValueError, KeyError) as exc:
        raise MapError(f"{path}: not a readable critical-region sample ({exc})") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise MapError(f"{path}: not a critical-region sample of format version {VERSION}")
    return MapSample(meta=meta, **arrays)


def write_manifest(data_dir: Path) -> dict[str, Any]:
    """Rebuild ``manifest.json`` from every sample under ``data_dir`` and return it."""
    entries = []
    for path in sorted(data_dir.glob("*/*.npz")):
        if path.name.startswith("."):
            continue
        sample = load_sample(path)
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        entries.append({**sample.meta, "file": str(path.relative_to(data_dir)), "sha256": digest})
    manifest = {"format": FORMAT, "version": VERSION, "samples": entries}
    tmp = data_dir / ".manifest.json.tmp"
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
    tmp.replace(data_dir / "manifest.json")
    return manifest


def load_split(data_dir: str | Path, split: str) -> list[MapSample]:
    """Every sample of ``split`` under ``data_dir``, sorted by map id."""
    if split not in SPLITS:
        raise UnknownNameError("dataset split", split, SPLITS)
    files = sorted(Path(data_dir, split).glob("[!.]*.npz"))
    if not files:
        raise MapError(f"{data_dir}: no {split!r} samples (run tools/make_cr_dataset.py first)")
    return [load_sample(p) for p in files]


def dihedral(array: NDArray[Any], k: int) -> NDArray[Any]:
    """Apply the ``k``-th of the 8 symmetries of the square to the last two axes of ``array``.

    ``k % 4`` quarter turns, then a left-right flip if ``k >= 4``.
    """
    if not 0 <= k < 8:
        raise ArgumentError(f"k must be in 0..7, got {k}")
    out = np.rot90(array, k % 4, axes=(-2, -1))
    return np.flip(out, axis=-1) if k >= 4 else out


class CriticalRegionDataset:
    """Labelled maps served as random crops with the dihedral augmentation.

    Args:
        samples: Stored maps.
        rule: Labelling rule (one of :data:`RULES`).
        crop: Side of the square crops [cells], a multiple of 16; smaller maps are padded with
            occupied cells (masked out of the loss).
        augment: Draw one of the 8 symmetries per crop.
    """

    def __init__(
        self, samples: Sequence[MapSample], *, rule: str = "sharp", crop: int = 128,
        augment: bool = True,
    ) -> None:  # fmt: skip
        if not samples:
            raise MapError("a dataset needs at least one map")
        if crop < 16 or crop % 16:
            raise ArgumentError(f"crop must be a positive multiple of 16, got {crop}")
        self.samples, self.crop, self.augment = list(samples), crop, augment
        self.arrays = [s.network_arrays(rule) for s in self.samples]

    def __len__(self) -> int:
        return len(self.samples)

    def positive_fraction(self) -> float:
        """Fraction of free cells labelled critical, over all maps."""
        pos = sum(int(label.sum()) for _, label, _ in self.arrays)
        return pos / max(sum(int(free.sum()) for _, _, free in self.arrays), 1)

    def crop_of(
        self, i: int, rng: np.random.Generator
    ) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
        """One random crop ``(x (2, c, c), y (1, c, c), mask (1, c, c))`` of map ``i``."""
        x, label, free = self.arrays[i]
        c = self.crop
        xs = np.zeros((2, c, c), dtype=np.float32)
        xs[0] = 1.0  # padding is occupied, clearance 0
        ys = np.zeros((1, c, c), dtype=np.float32)
        ms = np.zeros((1, c, c), dtype=np.float32)
        h, w = label.shape
        r0 = int(rng.integers(0, max(h - c, 0) + 1))
        c0 = int(rng.integers(0, max(w - c, 0) + 1))
        hh, ww = min(h, c), min(w, c)
        xs[:, :hh, :ww] = x[:, r0 : r0 + hh, c0 : c0 + ww]
        ys[0, :hh, :ww] = label[r0 : r0 + hh, c0 : c0 + ww]
        ms[0, :hh, :ww] = free[r0 : r0 + hh, c0 : c0 + ww]
        if self.augment:
            k = int(rng.integers(8))
            xs, ys, ms = (np.ascontiguousarray(dihedral(a, k)) for a in (xs, ys, ms))
        return xs, ys, ms

    def batches(
        self, batch_size: int, rng: np.random.Generator, *, repeats: int = 1
    ) -> Iterator[tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]]:
        """One epoch: every map ``repeats`` times in random order, ``batch_size`` crops a batch."""
        order = np.concatenate([rng.permutation(len(self)) for _ in range(repeats)])
        for start in range(0, len(order), batch_size):
            crops = [self.crop_of(int(i), rng) for i in order[start : start + batch_size]]
            yield tuple(np.stack(parts) for parts in zip(*crops, strict=True))  # type: ignore[misc]
