"""The learned state abstraction of an arm: an RBVD of its end effector's workspace (Sec. 4).

As HARP did for the Fetch, the abstraction partitions where the end effector can be, not the
8-D configuration space: :func:`build_workspace_abstraction` voxelises the scene, finds the
reachable voxels (:mod:`sharp_mj.abstraction.workspace`), predicts criticality with the 3D UNet
(:mod:`sharp_mj.abstraction.workspace_predictor`), turns it into regions (:mod:`sharp_mj.abstraction.critical_regions`)
and partitions the reachable voxels by geodesic distance to them (:mod:`sharp_mj.abstraction.rbvd`, 26-
connected). ``position(q)`` is the end effector's position ``FK(q)`` and ``alpha(q)`` the cell
holding it; region centroids and interface points are 3-D points that
:mod:`sharp_mj.motion.arm_ik` turns into configuration targets.

:class:`WorkspaceAbstraction` answers the same questions as the planar
:class:`~sharp_mj.abstraction.planar.Abstraction` (states, ``alpha``, neighbours, centroids,
interfaces, centroid and interface regions), so options and the high-level plan are built from
either the same way.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sharp_mj.abstraction.critical_regions import extract_regions, region_centroids
from sharp_mj.abstraction.planar import default_cache_dir, set_aside
from sharp_mj.abstraction.rbvd import border_cells, build_rbvd
from sharp_mj.abstraction.workspace import DEFAULT_GRID, VoxelGrid, reachable_voxels, voxelize
from sharp_mj.core import numerics
from sharp_mj.core.exceptions import ModelError
from sharp_mj.core.files import file_sha256
from sharp_mj.core.robot import Robot
from sharp_mj.core.world import Scene, build_world

CACHE_VERSION = (
    2  # 2: the predictor runs on one thread, without oneDNN (sharp_mj.abstraction.unet.infer)
)
THRESHOLD = 0.35  # HARP's threshold for its Fetch predictor
MIN_VOXELS = 20
PLACEMENT_CLEARANCE = 0.08  # [m], least obstacle distance of a centroid or interface point


@dataclass(frozen=True, eq=False)
class WorkspaceAbstraction:
    """Abstract states of an arm in one scene: cells of the end effector's workspace.

    Attributes:
        robot: The arm.
        scene_name: Name of the scene.
        grid: The voxel grid.
        occupied: Obstacle voxels.
        reachable: Voxels the end effector reaches (the partitioned space).
        labels: Abstract state per voxel (``-1`` outside the reachable voxels).
        probability: Predicted criticality per voxel.
        region_labels: Critical region per voxel (region ``i`` belongs to state ``i``), ``-1``.
        synthetic: Per state: its region was added for a component with no prediction.
        neighbours: Pairs ``(i, j)``, ``i < j``, with ``V(s_i, s_j) = 1``.
        centroids: ``(n, 3)`` world positions of the region centroids [m].
        interfaces: ``(i, j) -> (x, y, z)``: the border point of two neighbours with most clearance.
        key: The cache key.
    """

    robot: Robot
    scene_name: str
    grid: VoxelGrid
    occupied: NDArray[np.bool_]
    reachable: NDArray[np.bool_]
    labels: NDArray[np.int32]
    probability: NDArray[np.float32]
    region_labels: NDArray[np.int32]
    synthetic: NDArray[np.bool_]
    neighbours: tuple[tuple[int, int], ...]
    centroids: NDArray[np.float64]
    interfaces: dict[tuple[int, int], tuple[float, float, float]]
    key: str = ""
    _graph: nx.Graph = field(init=False, repr=False)
    _lookup: NDArray[np.int32] = field(init=False, repr=False)
    _fk: list[Any] = field(init=False, repr=False, default_factory=list)

    def __post_init__(self) -> None:
        graph = nx.Graph()
        graph.add_nodes_from(range(self.n_states))
        graph.add_edges_from(self.neighbours)
        object.__setattr__(self, "_graph", graph)
        # Voxels outside the reachable set (sampling holes, partly occupied voxels) take the
        # label of the nearest reachable voxel, so alpha is defined wherever the end effector is.
        labelled = self.labels >= 0
        if labelled.any():
            _, nearest = ndimage.distance_transform_edt(~labelled, return_indices=True)
            lookup = self.labels[tuple(nearest)]
        else:
            lookup = self.labels.copy()
        object.__setattr__(self, "_lookup", lookup.astype(np.int32))

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_fk"] = []  # the forward-kinematics model is rebuilt in the receiving process
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    # -- the paper's objects -------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        return int(self.synthetic.size)

    @property
    def states(self) -> range:
        return range(self.n_states)

    @property
    def graph(self) -> nx.Graph:
        return self._graph.copy(as_view=True)

    def position(self, q: ArrayLike) -> NDArray[np.float64]:
        """The end effector's world position at configuration ``q`` (forward kinematics) [m]."""
        if not self._fk:
            model = mujoco.MjModel.from_xml_path(str(self.robot.xml_path()))
            self._fk.extend([model, mujoco.MjData(model), self.robot.bind(model)])
        model, data, binding = self._fk
        binding.set_configuration(data, q)
        mujoco.mj_kinematics(model, data)
        return binding.end_effector_position(data)

    def state_at(self, point: ArrayLike) -> int:
        """The abstract state of an end-effector position ``(3,)``; ``-1`` outside the grid."""
        return int(self.grid.lookup(self._lookup, np.reshape(point, (1, 3)))[0])

    def alpha(self, q: ArrayLike) -> int:
        """The abstract state of configuration ``q``: the cell of its end effector."""
        return self.state_at(self.position(q))

    def alpha_many(self, qs: ArrayLike) -> NDArray[np.int32]:
        qs = np.atleast_2d(np.asarray(qs, dtype=float))
        points = np.array([self.position(q) for q in qs]).reshape(-1, 3)
        return self.grid.lookup(self._lookup, points)

    def are_neighbours(self, i: int, j: int) -> bool:
        return bool(self._graph.has_edge(i, j))

    def neighbours_of(self, i: int) -> tuple[int, ...]:
        return tuple(sorted(self._graph.neighbors(i)))

    def interface(self, i: int, j: int) -> tuple[float, float, float]:
        key = (min(i, j), max(i, j))
        if key not in self.interfaces:
            raise ModelError(f"states {i} and {j} are not neighbours")
        return self.interfaces[key]

    def in_centroid_region(self, i: int, q: ArrayLike, t: float) -> bool:
        """Def. 4: the end effector lies in state ``i`` within ``t`` [m] of its centroid."""
        p = self.position(q)
        return self.state_at(p) == i and float(np.linalg.norm(p - self.centroids[i])) < t

    def in_interface_region(self, i: int, j: int, q: ArrayLike, t: float) -> bool:
        """Def. 6: the end effector lies in ``s_i`` or ``s_j`` within ``t`` of their interface."""
        p = self.position(q)
        near = float(np.linalg.norm(p - np.asarray(self.interface(i, j)))) < t
        return near and self.state_at(p) in (i, j)

    # -- persistence -----------------------------------------------------------------------------
    def save(self, path: Path) -> Path:
        """Write the abstraction to an ``.npz`` file atomically."""
        path.parent.mkdir(parents=True, exist_ok=True)
        pairs = np.array(sorted(self.interfaces), dtype=np.int64).reshape(-1, 2)
        points = np.array([self.interfaces[(a, b)] for a, b in pairs.tolist()]).reshape(-1, 3)
        tmp = path.with_name(f".{path.name}.tmp.npz")
        np.savez_compressed(
            tmp,
            occupied=self.occupied,
            reachable=self.reachable,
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
    def load(
        cls, path: Path, robot: Robot, scene_name: str, grid: VoxelGrid = DEFAULT_GRID
    ) -> WorkspaceAbstraction:
        """Read an abstraction written by :meth:`save` (``ValueError`` if it does not fit)."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            if meta.get("version") != CACHE_VERSION or data["labels"].shape != grid.shape:
                raise ValueError(f"{path}: stale workspace abstraction cache")
            pairs = data["interface_pairs"].tolist()
            points = data["interface_points"].tolist()
            return cls(
                robot=robot,
                scene_name=scene_name,
                grid=grid,
                occupied=data["occupied"],
                reachable=data["reachable"],
                labels=data["labels"],
                probability=data["probability"],
                region_labels=data["region_labels"],
                synthetic=data["synthetic"],
                neighbours=tuple((int(a), int(b)) for a, b in data["neighbours"].tolist()),
                centroids=data["centroids"],
                interfaces={
                    (int(a), int(b)): (float(p[0]), float(p[1]), float(p[2]))
                    for (a, b), p in zip(pairs, points, strict=True)
                },
                key=str(meta.get("key", "")),
            )


def interface_point(
    labels: NDArray[np.int32],
    placeable: NDArray[np.bool_],
    centroids: NDArray[np.float64],
    pair: tuple[int, int],
    grid: VoxelGrid,
) -> tuple[float, float, float]:
    """Def. 6's border point of two neighbouring cells: the border voxel (of either cell) with
    room for the gripper that is nearest to both centroids (least sum of distances).

    Open workspace has no doors, so the planar rule (the border cell with most clearance) would
    pick a point far behind the robot; this one lies on the way from one centroid to the other.
    """
    i, j = pair
    cells = np.concatenate([border_cells(labels, i, j), border_cells(labels, j, i)])
    good = cells[placeable[tuple(cells.T)]]
    if len(good):
        cells = good
    points = grid.center_of(cells)
    cost = np.linalg.norm(points - centroids[i], axis=1) + np.linalg.norm(
        points - centroids[j], axis=1
    )
    return tuple(float(v) for v in points[int(np.argmin(cost))])  # type: ignore[return-value]


def abstract_workspace(
    robot: Robot,
    scene_name: str,
    occupied: NDArray[np.bool_],
    reachable: NDArray[np.bool_],
    probability: NDArray[np.floating],
    *,
    grid: VoxelGrid = DEFAULT_GRID,
    threshold: float = THRESHOLD,
    min_voxels: int = MIN_VOXELS,
    key: str = "",
) -> WorkspaceAbstraction:
    """The workspace abstraction given the voxel masks and a criticality volume."""
    regions = extract_regions(probability, reachable, threshold=threshold, min_cells=min_voxels)
    rbvd = build_rbvd(reachable, regions, spacing=grid.resolution)
    clearance = ndimage.distance_transform_edt(~occupied) * grid.resolution
    placeable = reachable & (clearance >= PLACEMENT_CLEARANCE)
    centroid_cells = region_centroids(rbvd.region_labels, placeable, fallback=rbvd.labels)
    centroids = grid.center_of(centroid_cells).reshape(-1, 3)
    interfaces = {
        pair: interface_point(rbvd.labels, placeable, centroids, pair, grid)
        for pair in rbvd.neighbours
    }
    return WorkspaceAbstraction(
        robot=robot,
        scene_name=scene_name,
        grid=grid,
        occupied=occupied,
        reachable=reachable,
        labels=rbvd.labels,
        probability=np.asarray(probability, dtype=np.float32),
        region_labels=rbvd.region_labels,
        synthetic=rbvd.synthetic,
        neighbours=rbvd.neighbours,
        centroids=centroids,
        interfaces=interfaces,  # type: ignore[arg-type]
        key=key,
    )


def build_workspace_abstraction(
    *,
    robot: str | Robot = "fetch",
    scene: str | Scene,
    use_cache: bool = True,
    weights: str | Path | None = None,
    threshold: float = THRESHOLD,
    min_voxels: int = MIN_VOXELS,
    cache_dir: Path | None = None,
    seed: int = 0,
) -> WorkspaceAbstraction:
    """Build (or load from the cache) the workspace abstraction of an arm in a scene.

    Args:
        robot: The arm or its name.
        scene: A manipulation scene name (``"m1"``, ``"m2"``) or a scene.
        use_cache: Read and write the on-disk cache.
        weights: Predictor weights (default: the shipped workspace predictor).
        threshold: Criticality threshold for regions.
        min_voxels: Smallest region kept, in voxels.
        cache_dir: Where cached abstractions live.
        seed: Seed of the reachability sampling.
    """
    from sharp_mj.abstraction.workspace_predictor import WorkspacePredictor, default_weights_path
    from sharp_mj.environments import scenes
    from sharp_mj.robots_xml import get_robot

    robot_obj = get_robot(robot) if isinstance(robot, str) else robot
    if robot_obj.kind != "arm":
        raise ModelError(f"robot {robot_obj.name!r} is not an arm; use build_abstraction")
    scene_obj = scenes.scene(scene) if isinstance(scene, str) else scene
    weights_path = Path(weights) if weights is not None else default_weights_path()
    blob = json.dumps(
        {
            "version": CACHE_VERSION,
            "portable": numerics.current().applied,
            "robot": robot_obj.name,
            "scene": scene_obj.sha256(),
            "weights": file_sha256(weights_path) if weights_path.is_file() else "missing",
            "params": [threshold, min_voxels, seed],
            "grid": [DEFAULT_GRID.origin, DEFAULT_GRID.resolution, DEFAULT_GRID.shape],
        },
        sort_keys=True,
    )
    key = hashlib.sha256(blob.encode()).hexdigest()[:32]
    cache_file = (cache_dir or default_cache_dir()) / f"workspace-{key}.npz"
    if use_cache and cache_file.is_file():
        try:
            return WorkspaceAbstraction.load(cache_file, robot_obj, scene_obj.name)
        except (ValueError, OSError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            set_aside(cache_file, exc)  # and rebuilt below
    predictor = WorkspacePredictor.load(weights_path)
    world = build_world(robot_obj, scene_obj)
    occupied = voxelize(scene_obj, predictor.grid)
    reachable = reachable_voxels(world, predictor.grid, seed=seed, occupied=occupied)
    probability = predictor.predict(occupied, reachable)
    abstraction = abstract_workspace(
        robot_obj, scene_obj.name, occupied, reachable, probability,
        grid=predictor.grid, threshold=threshold, min_voxels=min_voxels, key=key,
    )  # fmt: skip
    if use_cache:
        abstraction.save(cache_file)
    return abstraction
