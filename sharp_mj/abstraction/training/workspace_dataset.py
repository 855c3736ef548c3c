"""Training data of the arm's workspace critical-region predictor: voxel scenes and motion plans.

For one scene (a generated training scene of :mod:`sharp_mj.environments.scenegen`, or M1/M2 for evaluation
only) :func:`make_workspace_sample` computes

* the network's inputs: the obstacle voxels and the end effector's reachable voxels
  (:mod:`sharp_mj.abstraction.workspace`);
* the labels' raw material: RRT-Connect plans in the arm's 8-D configuration space (MuJoCo
  collision checks) between random collision-free configurations whose end effectors lie at
  least :data:`MIN_PAIR_DISTANCE` apart, and the number of plans whose end effector passes through
  each voxel. Start and goal configurations are drawn so that every reachable voxel is about
  equally likely to hold an end effector (each sample is weighted by the inverse of its voxel's
  sample count, times a bias toward enclosed voxels), so compartments and openings are asked
  for about as often as open space.

Two labelling rules turn a sample into the critical-region label (paper Def. 2: many solution
paths pass through, a uniform sampler rarely lands there). :func:`opening_label`, the one the
shipped predictor is trained on, marks the scene's openings (compartments, windows, slots) that
the plans use, plus hubs where windows and slots lead (the planar predictor's bottleneck-and-hub
rule). :func:`workspace_label` is the pure pass-through rule: voxels with a high blurred plan
frequency (against HARP's robust maximum) close to obstacles on several sides; with 60-150 plans
per scene the plans' end-effector paths are too spread for it to find compartments
(docs/model_card_workspace_regions.md).
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from sharp_mj.abstraction.training.dataset import save_sample as save_sample  # the same .npz layout
from sharp_mj.abstraction.training.labels import robust_normaliser
from sharp_mj.abstraction.workspace import (
    DEFAULT_GRID,
    REACH_SAMPLES,
    VoxelGrid,
    end_effector_positions,
    end_effector_samples,
    reachable_from,
    sample_counts,
    voxelize,
)
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ArgumentError, MapError, UnknownNameError
from sharp_mj.core.world import World

if TYPE_CHECKING:
    from sharp_mj.environments.scenes import Opening

LABEL_RULES = ("openings", "traffic")
FORMAT = "sharp-mj-workspace-sample"
VERSION = 1
MIN_PAIR_DISTANCE = 0.5  # [m] between the end effectors of a start and its goal
PLAN_CHECKS = 100_000  # validity checks per query (about 2 s of MuJoCo collision checks on the development CPU):
# a query that finds nothing within them fails alike on every machine, so the sample is the same
PLAN_TIME_LIMIT = 20.0  # [s] per query, a backstop for a slow machine
PATH_STEP = 0.02  # [rad] / [m], densification of a plan before its end effector is binned
LABEL_THRESHOLD = 0.2  # of the robust maximum of the blurred pass-through frequency
LABEL_ENCLOSURE = 0.3
MIN_OPENING_FRACTION = 0.005  # of the paths, through an opening for it to be critical
OPENING_DEPTH = 0.1  # [m], least half-depth of an opening's region along the passage
HUB_RADIUS = 0.15  # [m], of the hubs before and behind a window and behind a slot
LABEL_SIGMA = 6.0
LABEL_BLUR = 0.7  # [voxels]
LABEL_REBINARISE = 0.3
ENCLOSURE_REACH = 7  # [voxels], how far :func:`enclosure` looks for obstacles
ENCLOSED_BIAS = 0.2  # weight of open space against enclosed voxels when drawing query endpoints
TRAFFIC_BLUR = 1.0  # [voxels]


def path_voxels(
    world: World, path: NDArray[np.float64], grid: VoxelGrid, *, step: float = PATH_STEP
) -> NDArray[np.int64]:
    """Flat indices of the distinct voxels the end effector visits along a configuration path."""
    dense = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        dense.extend(a + (b - a) * k / n for k in range(1, n + 1))
    points = end_effector_positions(world, np.array(dense))
    cells = grid.cell_of(points)
    cells = cells[grid.inside(cells)]
    return np.unique(np.ravel_multi_index(tuple(cells.T), grid.shape))


def enclosure(
    occupied: NDArray[np.bool_], *, reach: float = ENCLOSURE_REACH
) -> NDArray[np.float64]:
    """Per voxel, the fraction of the 26 grid directions in which an obstacle voxel lies within
    ``reach`` voxels (1 inside a closed box, about 1/3 beside a wall, 0 in open space)."""
    steps = int(reach)
    directions = [d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)]
    padded = np.pad(np.asarray(occupied, dtype=bool), steps, constant_values=False)
    n = occupied.shape
    hits = np.zeros(n, dtype=np.int32)
    for d in directions:
        hit = np.zeros(n, dtype=bool)
        for k in range(1, steps + 1):
            o = [steps + k * di for di in d]
            hit |= padded[o[0] : o[0] + n[0], o[1] : o[1] + n[1], o[2] : o[2] + n[2]]
        hits += hit
    return hits / len(directions)


def sample_pairs(
    qs: NDArray[np.float64],
    positions: NDArray[np.float64],
    grid: VoxelGrid,
    n: int,
    rng: np.random.Generator,
    *,
    enclosed: NDArray[np.floating] | None = None,
    min_distance: float = MIN_PAIR_DISTANCE,
) -> NDArray[np.int64]:
    """``(n, 2)`` indices into ``qs`` of start/goal pairs.

    End effectors are voxel-uniform (each sample weighs the inverse of its voxel's count), times
    ``ENCLOSED_BIAS + enclosed`` at their voxel when ``enclosed`` is given, so queries start and
    end in compartments and openings about as often as in open space.
    """
    cells = grid.cell_of(positions)
    cells = np.clip(cells, 0, np.array(grid.shape) - 1)
    flat = np.ravel_multi_index(tuple(cells.T), grid.shape)
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    weight = 1.0 / counts[inverse]
    if enclosed is not None:
        weight = weight * (ENCLOSED_BIAS + enclosed[tuple(cells.T)])
    weight /= weight.sum()
    out = np.empty((n, 2), dtype=np.int64)
    k = 0
    for _ in range(100 * n):
        if k == n:
            break
        a, b = rng.choice(len(qs), size=2, p=weight)
        if np.linalg.norm(positions[a] - positions[b]) >= min_distance:
            out[k] = a, b
            k += 1
    if k < n:
        raise MapError(f"found only {k} of {n} start/goal pairs {min_distance} m apart")
    return out


def make_workspace_sample(
    world: World,
    *,
    n_pairs: int,
    seed: int,
    openings: Sequence[Opening] = (),
    grid: VoxelGrid = DEFAULT_GRID,
    time_limit_s: float = PLAN_TIME_LIMIT,
    max_checks: int = PLAN_CHECKS,
) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    """Plan ``n_pairs`` queries in ``world`` and return the sample's arrays and metadata."""
    from sharp_mj.motion.ompl_adapter import PlanningSpace, plan_path

    t0 = time.perf_counter()
    robot = world.robot
    rng = np.random.default_rng(np.random.SeedSequence([seed, n_pairs]))
    reach_seed, pair_seed, plan_seed = (int(s) for s in rng.integers(2**31, size=3))
    occupied = voxelize(world.scene, grid)
    qs, positions = end_effector_samples(world, REACH_SAMPLES, np.random.default_rng(reach_seed))
    density = sample_counts(positions, grid)
    reachable = reachable_from(density, occupied)

    enclosed = enclosure(occupied)
    pairs = sample_pairs(
        qs, positions, grid, n_pairs, np.random.default_rng(pair_seed), enclosed=enclosed
    )
    checker = CollisionChecker(world)
    space = PlanningSpace.real_vector(robot.lower, robot.upper)
    counts = np.zeros(int(np.prod(grid.shape)), dtype=np.int32)
    seeds = np.random.SeedSequence(plan_seed).generate_state(n_pairs)
    solved = failed = 0
    t_plan = time.perf_counter()
    for (a, b), s in zip(pairs, seeds, strict=True):
        result = plan_path(
            space, checker.is_free, qs[a], qs[b], seed=int(s) % (2**31),
            time_limit_s=time_limit_s, max_checks=max_checks, validity_resolution=0.01,
        )  # fmt: skip
        if not result.solved:
            failed += 1
            continue
        solved += 1
        counts[path_voxels(world, np.asarray(result.path), grid)] += 1
    arrays = {
        "occupied": occupied,
        "reachable": reachable,
        "density": density,
        "counts": counts.reshape(grid.shape),
        "openings": openings_array(openings),
    }
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "scene": world.scene.name,
        "scene_sha256": world.scene.sha256(),
        "seed": seed,
        "openings": [[o.name, o.kind] for o in openings],
        "origin": list(grid.origin),
        "resolution": grid.resolution,
        "shape": list(grid.shape),
        "n_pairs": n_pairs,
        "n_paths": solved,
        "n_failed": failed,
        "reach_samples": REACH_SAMPLES,
        "plan_time_s": round(time.perf_counter() - t_plan, 3),
        "time_s": round(time.perf_counter() - t0, 3),
    }
    return arrays, meta


def workspace_label(
    counts: NDArray[np.integer],
    n_paths: int,
    occupied: NDArray[np.bool_],
    reachable: NDArray[np.bool_],
    *,
    threshold: float = LABEL_THRESHOLD,
    min_enclosure: float = LABEL_ENCLOSURE,
) -> NDArray[np.bool_]:
    """Critical voxels: many solution paths pass through, close to obstacles on several sides.

    The pass-through frequency is blurred (``TRAFFIC_BLUR``) and divided by its robust maximum
    (HARP's normaliser); voxels at or above ``threshold`` whose :func:`enclosure` is at least
    ``min_enclosure`` (openings, compartments, the space under a table: places a uniform sampler
    rarely reaches) are marked, the mark is smoothed and re-binarised and kept on reachable voxels.

    Args:
        counts: Plans passing through each voxel.
        n_paths: Plans counted.
        occupied: Obstacle voxels.
        reachable: Voxels the label may cover.
        threshold: Fraction of the robust maximum of the traffic at which a voxel may be critical.
        min_enclosure: Least enclosure of a critical voxel.
    """
    if n_paths < 1:
        raise ArgumentError(f"n_paths must be >= 1, got {n_paths}")
    reachable = np.asarray(reachable, dtype=bool)
    traffic = ndimage.gaussian_filter(np.asarray(counts, dtype=float) / n_paths, TRAFFIC_BLUR)
    traffic /= robust_normaliser(traffic[reachable], sigma=LABEL_SIGMA)
    marked = (traffic >= threshold) & (enclosure(occupied) >= min_enclosure) & reachable
    smooth = ndimage.gaussian_filter(marked.astype(float), LABEL_BLUR, mode="constant", radius=2)
    return (smooth >= LABEL_REBINARISE) & reachable


def opening_label(
    openings: Sequence[Opening],
    counts: NDArray[np.integer],
    n_paths: int,
    reachable: NDArray[np.bool_],
    occupied: NDArray[np.bool_],
    grid: VoxelGrid = DEFAULT_GRID,
    *,
    min_fraction: float = MIN_OPENING_FRACTION,
) -> NDArray[np.bool_]:
    """Critical voxels from the scene's openings and the plans through them (the rule the shipped
        predictor is trained on; the planar predictor's bottleneck-and-hub rule in three dimensions).

        An opening (a compartment's inside, a window's hole, a slot) counts when at least
        ``min_fraction`` of the solution paths pass through its free box; its critical region is the
        box's reachable voxels, extended along the direction of passage to at least
        ``OPENING_DEPTH`` on either side of its centre, so a thin window is a region one can stand
        in, without the voxels an obstacle overlaps (so regions never join across a board). Behind a
        window a hub of radius ``HUB_RADIUS`` is marked on either side of it (where the arm comes from
    and where the window leads), and one behind a slot.

        Args:
            openings: The scene's openings (:class:`sharp_mj.environments.scenegen.Opening`).
            counts: Plans passing through each voxel.
            n_paths: Plans counted.
            reachable: Voxels the label may cover.
            occupied: Obstacle voxels (never critical).
            grid: The voxel grid.
            min_fraction: Least fraction of the paths through an opening for it to count.
    """
    if n_paths < 1:
        raise ArgumentError(f"n_paths must be >= 1, got {n_paths}")
    centres = grid.centers()
    allowed = np.asarray(reachable, dtype=bool) & ~np.asarray(occupied, dtype=bool)
    label = np.zeros(grid.shape, dtype=bool)
    for opening in openings:
        centre = np.asarray(opening.center)
        inward = np.asarray(opening.inward)
        half = np.abs(np.asarray(opening.half_size))
        along = np.abs(inward) > 0.5
        half = np.where(along, np.maximum(half, OPENING_DEPTH), half)
        box = np.all(np.abs(centres - centre) <= half + 1e-9, axis=-1) & allowed
        if not box.any() or counts[box].max() < min_fraction * n_paths:
            continue
        label |= box
        depth = half[along].max() + HUB_RADIUS + grid.resolution
        sides = {"window": (1.0, -1.0), "slot": (1.0,)}.get(opening.kind, ())
        for side in sides:
            hub_centre = centre + side * inward * depth
            label |= (np.linalg.norm(centres - hub_centre, axis=-1) <= HUB_RADIUS) & allowed
    return label


def input_channels(
    occupied: NDArray[np.bool_], reachable: NDArray[np.bool_]
) -> NDArray[np.float32]:
    """The predictor's input ``(2, *grid)``: obstacle voxels and reachable voxels."""
    return np.stack([occupied, reachable]).astype(np.float32)


def openings_array(openings: Sequence[Opening]) -> NDArray[np.float64]:
    """``(k, 9)``: centre, half size and inward direction of each opening."""
    return np.array([[*o.center, *o.half_size, *o.inward] for o in openings], dtype=float).reshape(
        -1, 9
    )


@dataclass(frozen=True, eq=False)
class WorkspaceSample:
    """One stored scene: its voxel masks, sample density and pass-through counts."""

    meta: dict[str, Any]
    occupied: NDArray[np.bool_]
    reachable: NDArray[np.bool_]
    density: NDArray[np.int32]
    counts: NDArray[np.int32]
    openings: NDArray[np.float64]

    @property
    def grid(self) -> VoxelGrid:
        m = self.meta
        return VoxelGrid(tuple(m["origin"]), float(m["resolution"]), tuple(m["shape"]))

    def opening_list(self) -> list[Opening]:
        from sharp_mj.environments.scenes import Opening

        return [
            Opening(name, kind, tuple(row[:3]), tuple(row[3:6]), tuple(row[6:9]), ())
            for (name, kind), row in zip(self.meta["openings"], self.openings.tolist(), strict=True)
        ]

    def label(self, rule: str = "openings") -> NDArray[np.bool_]:
        """The critical-region label under ``rule``: ``"openings"`` (:func:`opening_label`, the
        trained one) or ``"traffic"`` (:func:`workspace_label`)."""
        n = max(int(self.meta["n_paths"]), 1)
        if rule == "openings":
            return opening_label(
                self.opening_list(), self.counts, n, self.reachable, self.occupied, self.grid
            )
        if rule == "traffic":
            return workspace_label(self.counts, n, self.occupied, self.reachable)
        raise UnknownNameError("labelling rule", rule, LABEL_RULES)

    def network_arrays(
        self, rule: str = "openings"
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_]]:
        """``(input (2, *grid), label, mask)``; the loss and metrics count reachable voxels."""
        return input_channels(self.occupied, self.reachable), self.label(rule), self.reachable


def load_sample(path: str | Path) -> WorkspaceSample:
    """Read a sample written by :func:`save_sample` (``MapError`` naming the file if not one)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            keys = ("occupied", "reachable", "density", "counts", "openings")
            arrays = {k: data[k] for k in keys}
    except (OSError, ValueError, KeyError) as exc:
        raise MapError(f"{path}: not a readable workspace sample ({exc})") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise MapError(f"{path}: not a workspace sample of format version {VERSION}")
    return WorkspaceSample(meta=meta, **arrays)


def load_split(data_dir: str | Path, split: str) -> list[WorkspaceSample]:
    """Every sample of ``data_dir/split``, by file name (``MapError`` if there are none)."""
    folder = Path(data_dir) / split
    paths = sorted(folder.glob("*.npz"))
    if not paths:
        raise MapError(
            f"{folder}: no workspace samples (make them with tools/make_workspace_dataset.py)"
        )
    return [load_sample(p) for p in paths]
