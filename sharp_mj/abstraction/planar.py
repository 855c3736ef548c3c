"""The learned state abstraction of a planar robot on a map (paper Sec. 3.1, Def. 3-6).

:func:`build_abstraction` runs the pipeline once per (map, robot): the critical-region predictor
gives a criticality map, :mod:`sharp_mj.abstraction.critical_regions` turns it into regions, and
:mod:`sharp_mj.abstraction.rbvd` partitions the space the robot's centre can occupy by geodesic distance to
them. The result, :class:`Abstraction`, exposes the paper's objects: the abstract states ``S``,
the abstraction function ``alpha`` (a constant-time grid lookup), the neighbour relation ``V``,
region centroids (centroid regions, Def. 4) and interface points (Def. 6). It is task-independent
and cached on disk under a key that changes with the map, the robot's footprint, the weights and
the parameters.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sharp_mj.abstraction.critical_regions import (
    DEFAULT_MIN_CELLS,
    DEFAULT_THRESHOLD,
    extract_regions,
    region_centroids,
)
from sharp_mj.abstraction.rbvd import RBVD, best_border_cells, build_rbvd
from sharp_mj.core import numerics
from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.files import file_sha256, keep_aside
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import Robot

CACHE_VERSION = (
    2  # 2: the predictor runs on one thread, without oneDNN (sharp_mj.abstraction.unet.infer)
)
PLACEMENT_MARGIN = 0.05  # [m] beyond the inscribed radius for centroids and interface points


@dataclass(frozen=True, eq=False)
class Abstraction:
    """Abstract states of one robot on one map.

    Attributes:
        occupancy: The map.
        labels: Abstract state per map cell (``-1`` on occupied cells).
        probability: The predicted criticality per cell.
        region_labels: Critical region per cell (region ``i`` belongs to state ``i``), ``-1``.
        synthetic: Per state: its region was added for a free component with no prediction.
        neighbours: Pairs ``(i, j)``, ``i < j``, with ``V(s_i, s_j) = 1``.
        centroids: ``(n, 2)`` world ``(x, y)`` of each state's region centroid.
        interfaces: ``(i, j) -> (x, y)`` border point of neighbouring states with most clearance.
        key: The cache key.
    """

    occupancy: OccupancyMap
    labels: NDArray[np.int32]
    probability: NDArray[np.float32]
    region_labels: NDArray[np.int32]
    synthetic: NDArray[np.bool_]
    neighbours: tuple[tuple[int, int], ...]
    centroids: NDArray[np.float64]
    interfaces: dict[tuple[int, int], tuple[float, float]]
    key: str = ""
    _graph: nx.Graph = field(init=False, repr=False)

    def __post_init__(self) -> None:
        graph = nx.Graph()
        graph.add_nodes_from(range(self.n_states))
        graph.add_edges_from(self.neighbours)
        object.__setattr__(self, "_graph", graph)

    # -- the paper's objects -------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return int(self.synthetic.size)

    @property
    def states(self) -> range:
        """The abstract states ``S`` (ids ``0..n-1``)."""
        return range(self.n_states)

    @property
    def graph(self) -> nx.Graph:
        """The neighbour relation as an undirected graph (a read-only view)."""
        return self._graph.copy(as_view=True)

    def position(self, x: ArrayLike) -> NDArray[np.float64]:
        """The point of configuration ``x`` that the abstraction partitions: its ``(x, y)``."""
        return np.asarray(x, dtype=float)[:2]

    def alpha(self, x: ArrayLike) -> int:
        """The abstract state of configuration ``x`` (its ``(x, y)``); ``-1`` if occupied/outside."""
        xy = np.asarray(x, dtype=float)[:2]
        row, col = self.occupancy.cell_of(xy)
        rows, cols = self.labels.shape
        if not (0 <= row < rows and 0 <= col < cols):
            return -1
        return int(self.labels[row, col])

    def alpha_many(self, xs: ArrayLike) -> NDArray[np.int32]:
        """:meth:`alpha` for each row of ``xs``."""
        xy = np.atleast_2d(np.asarray(xs, dtype=float))[:, :2]
        cells = self.occupancy.cell_of(xy)
        rows, cols = self.labels.shape
        inside = (
            (cells[:, 0] >= 0) & (cells[:, 0] < rows) & (cells[:, 1] >= 0) & (cells[:, 1] < cols)
        )
        out = np.full(len(xy), -1, dtype=np.int32)
        out[inside] = self.labels[cells[inside, 0], cells[inside, 1]]
        return out

    def are_neighbours(self, i: int, j: int) -> bool:
        """``V(s_i, s_j)``."""
        return bool(self._graph.has_edge(i, j))

    def neighbours_of(self, i: int) -> tuple[int, ...]:
        return tuple(sorted(self._graph.neighbors(i)))

    def interface(self, i: int, j: int) -> tuple[float, float]:
        """The interface point of neighbouring states ``i`` and ``j`` (either order)."""
        key = (min(i, j), max(i, j))
        if key not in self.interfaces:
            raise ModelError(f"states {i} and {j} are not neighbours")
        return self.interfaces[key]

    def in_centroid_region(self, i: int, x: ArrayLike, t: float) -> bool:
        """Def. 4: ``x`` lies in state ``i`` within ``t`` [m] of its region centroid."""
        xy = np.asarray(x, dtype=float)[:2]
        return self.alpha(xy) == i and float(np.linalg.norm(xy - self.centroids[i])) < t

    def in_interface_region(self, i: int, j: int, x: ArrayLike, t: float) -> bool:
        """Def. 6: ``x`` lies in state ``i`` or ``j`` within ``t`` [m] of their interface point."""
        xy = np.asarray(x, dtype=float)[:2]
        return self.alpha(xy) in (i, j) and float(np.linalg.norm(xy - self.interface(i, j))) < t

    # -- persistence -----------------------------------------------------------------------------
    def save(self, path: Path) -> Path:
        """Write the abstraction to an ``.npz`` file atomically."""
        path.parent.mkdir(parents=True, exist_ok=True)
        pairs = np.array(sorted(self.interfaces), dtype=np.int64).reshape(-1, 2)
        points = np.array([self.interfaces[(a, b)] for a, b in pairs.tolist()]).reshape(-1, 2)
        tmp = path.with_name(f".{path.name}.tmp.npz")
        np.savez_compressed(
            tmp,
            labels=self.labels,
            probability=self.probability,
            region_labels=self.region_labels,
            synthetic=self.synthetic,
            neighbours=np.array(self.neighbours, dtype=np.int64).reshape(-1, 2),
            centroids=self.centroids,
            interface_pairs=pairs,
            interface_points=points,
            meta=np.array(json.dumps({"version": CACHE_VERSION, "key": self.key})),
        )
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: Path, occupancy: OccupancyMap) -> Abstraction:
        """Read an abstraction written by :meth:`save` (``ValueError`` if it does not fit)."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            if meta.get("version") != CACHE_VERSION or data["labels"].shape != occupancy.shape:
                raise ValueError(f"{path}: stale abstraction cache")
            pairs = data["interface_pairs"].tolist()
            points = data["interface_points"].tolist()
            return cls(
                occupancy=occupancy,
                labels=data["labels"],
                probability=data["probability"],
                region_labels=data["region_labels"],
                synthetic=data["synthetic"],
                neighbours=tuple((int(a), int(b)) for a, b in data["neighbours"].tolist()),
                centroids=data["centroids"],
                interfaces={
                    (int(a), int(b)): (float(p[0]), float(p[1]))
                    for (a, b), p in zip(pairs, points, strict=True)
                },
                key=str(meta.get("key", "")),
            )


def abstract_from_probability(
    occupancy: OccupancyMap,
    probability: NDArray[np.floating],
    robot: Robot,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    min_cells: int = DEFAULT_MIN_CELLS,
    key: str = "",
) -> Abstraction:
    """The abstraction of ``robot`` on ``occupancy`` given a criticality map."""
    if robot.footprint is None:
        raise ModelError(
            f"robot {robot.name!r} has no planar footprint; use the workspace abstraction"
        )
    res = occupancy.resolution
    clearance = ndimage.distance_transform_edt(occupancy.free) * res
    inscribed = robot.footprint.inscribed_radius
    space = clearance >= inscribed  # cells the robot's centre can occupy
    regions = extract_regions(probability, space, threshold=threshold, min_cells=min_cells)
    rbvd = build_rbvd(space, regions, spacing=res)
    labels = _fill_free_cells(rbvd, occupancy.free)
    placeable = clearance >= inscribed + PLACEMENT_MARGIN
    centroid_cells = region_centroids(rbvd.region_labels, placeable, fallback=rbvd.labels)
    centroids = occupancy.center_of(centroid_cells)
    best = best_border_cells(rbvd.labels, clearance)
    interfaces = {
        pair: tuple(float(v) for v in occupancy.center_of(best[pair])) for pair in rbvd.neighbours
    }
    return Abstraction(
        occupancy=occupancy,
        labels=labels,
        probability=np.asarray(probability, dtype=np.float32),
        region_labels=rbvd.region_labels,
        synthetic=rbvd.synthetic,
        neighbours=rbvd.neighbours,
        centroids=centroids,
        interfaces=interfaces,  # type: ignore[arg-type]
        key=key,
    )


def _fill_free_cells(rbvd: RBVD, free: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Give free cells outside the partitioned space the label of the nearest partitioned cell."""
    labelled = rbvd.labels >= 0
    if not labelled.any():
        return rbvd.labels.copy()
    _, nearest = ndimage.distance_transform_edt(~labelled, return_indices=True)
    filled = rbvd.labels[tuple(nearest)]
    return np.where(free, filled, -1).astype(np.int32)


def cache_key(
    occupancy: OccupancyMap, robot: Robot, weights_sha256: str, params: dict[str, float]
) -> str:
    """Key that changes when the map, the robot's footprint, the weights or the parameters do."""
    footprint = robot.footprint
    blob = json.dumps(
        {
            "version": CACHE_VERSION,
            "portable": numerics.current().applied,
            "map": occupancy.sha256(),
            "footprint": None
            if footprint is None
            else [footprint.length, footprint.width, footprint.disc],
            "weights": weights_sha256,
            "params": params,
        },
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def default_cache_dir() -> Path:
    """``$SHARP_MJ_CACHE`` or ``~/.cache/sharp-mj``, subfolder ``abstractions``."""
    root = os.environ.get("SHARP_MJ_CACHE") or Path.home() / ".cache" / "sharp-mj"
    return Path(root) / "abstractions"


def set_aside(cache_file: Path, problem: Exception) -> None:
    """Keep a cached abstraction that cannot be loaded aside (it is rebuilt), and say so."""
    aside = keep_aside(cache_file)
    warnings.warn(
        f"{cache_file}: unreadable cached abstraction ({problem}); kept as {aside.name}, "
        "rebuilding it",
        stacklevel=3,
    )


def build_abstraction(
    *,
    robot: str | Robot,
    env: str | Path | OccupancyMap,
    use_cache: bool = True,
    weights: str | Path | None = None,
    threshold: float = DEFAULT_THRESHOLD,
    min_cells: int = DEFAULT_MIN_CELLS,
    cache_dir: Path | None = None,
) -> Abstraction:
    """Build (or load from the cache) the abstraction of ``robot`` on ``env``.

    Args:
        robot: A planar robot or its name.
        env: A navigation environment name, the path of a ROS map YAML file, or a map.
        use_cache: Read and write the on-disk cache.
        weights: Predictor weights (default: the shipped planar predictor).
        threshold: Criticality threshold for regions.
        min_cells: Smallest region kept, in map cells.
        cache_dir: Where cached abstractions live (default :func:`default_cache_dir`).
    """
    from sharp_mj.abstraction.predictor import CriticalRegionPredictor, default_weights_path
    from sharp_mj.robots_xml import get_robot

    robot_obj = get_robot(robot) if isinstance(robot, str) else robot
    occupancy = env if isinstance(env, OccupancyMap) else _occupancy_of(env)
    weights_path = Path(weights) if weights is not None else default_weights_path()
    params = {"threshold": float(threshold), "min_cells": float(min_cells)}
    key = cache_key(
        occupancy,
        robot_obj,
        file_sha256(weights_path) if weights_path.is_file() else "missing",
        params,
    )
    cache_file = (cache_dir or default_cache_dir()) / f"{key}.npz"
    if use_cache and cache_file.is_file():
        try:
            return Abstraction.load(cache_file, occupancy)
        except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            set_aside(cache_file, exc)  # and rebuilt below
    predictor = CriticalRegionPredictor.load(weights_path)
    probability = predictor.predict(occupancy)
    abstraction = abstract_from_probability(
        occupancy, probability, robot_obj, threshold=threshold, min_cells=min_cells, key=key
    )
    if use_cache:
        abstraction.save(cache_file)
    return abstraction


def _occupancy_of(env: str | Path) -> OccupancyMap:
    from sharp_mj import tasks

    spec = tasks.environment_spec(env)
    occupancy = spec.scene().occupancy
    if occupancy is None:
        raise ModelError(f"environment {spec.name!r} has no occupancy map (a manipulation scene?)")
    return occupancy
