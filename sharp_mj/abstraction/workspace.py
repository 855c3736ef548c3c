"""The arm's workspace as a voxel grid: obstacle occupancy and the end effector's reachable voxels.

The workspace abstraction of the Fetch arm (paper Sec. 4, HARP's Fetch pipeline) partitions the
space its end effector can occupy, not its 8-D configuration space. This module gives the grid it
lives on and the two masks every later stage needs:

* :func:`voxelize`: the voxels a scene's boxes overlap (HARP "prods" each voxel with a
  voxel-sized box; for axis-aligned boxes the overlap test here is exact, boxes at other yaws are
  tested conservatively through their bounding box);
* :func:`reachable_voxels`: the free voxels the end effector reaches at collision-free
  configurations. Uniform random configurations are drawn inside the joint limits, the
  collision-free ones are kept and their end-effector positions binned; a binary closing fills the
  sampling holes inside the reached volume, and voxels an obstacle overlaps are removed.

Arrays are indexed ``[ix, iy, iz]`` (x, y, z axes in that order); :class:`VoxelGrid` converts
between world points [m] and voxel indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import ArgumentError, ModelError
from sharp_mj.core.world import Scene, World

VOXEL_SIZE = 0.05  # [m]
WORKSPACE_LOW = (-0.65, -1.15, 0.0)  # [m], corner of the default grid
WORKSPACE_SHAPE = (38, 46, 42)  # voxels: x in [-0.65, 1.25], y in [-1.15, 1.15], z in [0, 2.1]
REACH_SAMPLES = 200_000
ISLAND_FRACTION = 0.01


@dataclass(frozen=True)
class VoxelGrid:
    """A regular grid of cubic voxels.

    Attributes:
        origin: World position of the grid's lower corner ``(x, y, z)`` [m].
        resolution: Voxel edge length [m].
        shape: Voxels along x, y and z.
    """

    origin: tuple[float, float, float]
    resolution: float
    shape: tuple[int, int, int]

    def __post_init__(self) -> None:
        if len(self.origin) != 3 or len(self.shape) != 3:
            raise ModelError(f"a voxel grid needs a 3-D origin and shape, got {self}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise ModelError(f"voxel resolution must be positive, got {self.resolution}")
        if min(self.shape) < 1:
            raise ModelError(f"voxel grid shape must be positive, got {self.shape}")

    @property
    def high(self) -> tuple[float, float, float]:
        """World position of the grid's upper corner [m]."""
        return tuple(o + n * self.resolution for o, n in zip(self.origin, self.shape, strict=True))  # type: ignore[return-value]

    def cell_of(self, points: ArrayLike) -> NDArray[np.int64]:
        """Voxel index ``(.., 3)`` of world points ``(.., 3)`` (may lie outside the grid)."""
        p = np.asarray(points, dtype=float)
        return np.floor((p - np.asarray(self.origin)) / self.resolution).astype(np.int64)

    def inside(self, cells: ArrayLike) -> NDArray[np.bool_]:
        """Whether voxel indices ``(.., 3)`` lie in the grid."""
        c = np.asarray(cells)
        return np.all((c >= 0) & (c < np.asarray(self.shape)), axis=-1)

    def center_of(self, cells: ArrayLike) -> NDArray[np.float64]:
        """World centre ``(.., 3)`` of voxel indices ``(.., 3)`` [m]."""
        c = np.asarray(cells, dtype=float)
        return np.asarray(self.origin) + (c + 0.5) * self.resolution

    def centers(self) -> NDArray[np.float64]:
        """World centres of every voxel, shape ``(*shape, 3)``."""
        axes = [
            o + (np.arange(n) + 0.5) * self.resolution
            for o, n in zip(self.origin, self.shape, strict=True)
        ]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def lookup(self, volume: NDArray, points: ArrayLike, *, outside: int = -1) -> NDArray:
        """Values of ``volume`` (shaped like the grid) at world points ``(n, 3)``."""
        cells = np.atleast_2d(self.cell_of(points))
        ok = self.inside(cells)
        out = np.full(len(cells), outside, dtype=volume.dtype)
        out[ok] = volume[cells[ok, 0], cells[ok, 1], cells[ok, 2]]
        return out


DEFAULT_GRID = VoxelGrid(WORKSPACE_LOW, VOXEL_SIZE, WORKSPACE_SHAPE)


def voxelize(scene: Scene, grid: VoxelGrid = DEFAULT_GRID) -> NDArray[np.bool_]:
    """Voxels overlapped by any of the scene's boxes (the floor at ``z = 0`` is not a box).

    A voxel is occupied when the box and the voxel's cube share interior volume. Boxes with a yaw
    other than a multiple of 90 degrees are tested through their axis-aligned bounding box.
    """
    occupied = np.zeros(grid.shape, dtype=bool)
    origin, res = np.asarray(grid.origin), grid.resolution
    for box in scene.boxes:
        half = np.asarray(box.half_size, dtype=float)
        c, s = abs(math.cos(box.yaw)), abs(math.sin(box.yaw))
        half = np.array([c * half[0] + s * half[1], s * half[0] + c * half[1], half[2]])
        lo = (np.asarray(box.center) - half - origin) / res
        hi = (np.asarray(box.center) + half - origin) / res
        # voxel k spans [k, k + 1): overlapped when k < hi and k + 1 > lo (with a tiny tolerance)
        start = np.maximum(np.floor(lo + 1e-9).astype(int), 0)
        stop = np.minimum(np.ceil(hi - 1e-9).astype(int), np.asarray(grid.shape))
        if np.any(stop <= start):
            continue
        occupied[start[0] : stop[0], start[1] : stop[1], start[2] : stop[2]] = True
    return occupied


def end_effector_positions(world: World, qs: ArrayLike) -> NDArray[np.float64]:
    """World positions ``(n, 3)`` of the ``ee`` site at configurations ``qs`` (forward kinematics
    on a private :class:`mujoco.MjData`, about 7 us each)."""
    model = world.model
    data = mujoco.MjData(model)
    binding = world.robot.bind(model)
    site = model.site("ee").id
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    positions = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        binding.set_configuration(data, q)
        mujoco.mj_kinematics(model, data)
        positions[k] = data.site_xpos[site]
    return positions


def end_effector_samples(
    world: World, n: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Collision-free configurations drawn uniformly inside the joint limits, and their
    end-effector positions.

    Args:
        world: The arm in its scene.
        n: Configurations drawn (the collision-free ones are returned).
        rng: The sampling stream.

    Returns:
        ``(qs, positions)``, shapes ``(m, dim)`` and ``(m, 3)`` with ``m <= n``.
    """
    robot = world.robot
    if robot.kind != "arm":
        raise ModelError(f"robot {robot.name!r} is not an arm; the workspace is an arm's")
    qs = rng.uniform(robot.lower, robot.upper, size=(n, robot.dim))
    qs = qs[CollisionChecker(world).free_mask(qs)]
    return qs, end_effector_positions(world, qs)


def sample_counts(positions: ArrayLike, grid: VoxelGrid = DEFAULT_GRID) -> NDArray[np.int32]:
    """How many of ``positions`` ``(n, 3)`` fall in each voxel (those outside the grid are not
    counted)."""
    counts = np.zeros(grid.shape, dtype=np.int32)
    cells = grid.cell_of(np.reshape(positions, (-1, 3)))
    cells = cells[grid.inside(cells)]
    np.add.at(counts, tuple(cells.T), 1)
    return counts


def reachable_from(counts: NDArray[np.integer], occupied: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The reachable voxels given the end-effector sample counts: the sampled voxels (even where
    a box overlaps part of one) plus the free voxels a binary closing fills between them, without
    the islands (:func:`drop_islands`)."""
    sampled = np.asarray(counts) > 0
    structure = ndimage.generate_binary_structure(3, 1)
    closed = ndimage.binary_closing(sampled, structure=structure, iterations=1)
    return drop_islands(sampled | (closed & ~occupied))


def reachable_voxels(
    world: World,
    grid: VoxelGrid = DEFAULT_GRID,
    *,
    samples: int = REACH_SAMPLES,
    seed: int = 0,
    occupied: NDArray[np.bool_] | None = None,
) -> NDArray[np.bool_]:
    """Free voxels that the end effector reaches at some collision-free configuration.

    Args:
        world: The arm in its scene.
        grid: The voxel grid.
        samples: Random configurations drawn.
        seed: Seed of the sampling stream.
        occupied: The scene's occupancy on ``grid`` (computed when not given).
    """
    if samples < 1:
        raise ArgumentError(f"samples must be >= 1, got {samples}")
    _, positions = end_effector_samples(world, samples, np.random.default_rng(seed))
    if occupied is None:
        occupied = voxelize(world.scene, grid)
    return reachable_from(sample_counts(positions, grid), occupied)


def drop_islands(
    mask: NDArray[np.bool_], *, fraction: float = ISLAND_FRACTION
) -> NDArray[np.bool_]:
    """``mask`` without its 26-connected components smaller than ``fraction`` of the largest
    (the scattered voxels sampling reaches beyond a thin board or at the edge of the reach)."""
    components, n = ndimage.label(mask, structure=np.ones((3, 3, 3)))
    if n <= 1:
        return mask
    sizes = np.bincount(components.ravel())
    sizes[0] = 0
    keep = sizes >= fraction * sizes.max()
    return keep[components]
