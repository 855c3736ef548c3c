"""The world builder: an occupancy map or a box scene plus a robot, as one MuJoCo model.

Occupied cells of a map are merged into few axis-aligned boxes (:func:`merge_rectangles`), walls
are extruded to a fixed height, and four boundary walls close the map, so a 75 x 75 m floor plan
becomes a few hundred geoms rather than hundreds of thousands.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.maps import OccupancyMap
from sharp_mj.core.robot import OBSTACLE_CONAFFINITY, OBSTACLE_CONTYPE, Robot

WALL_HEIGHT = 1.0  # [m]
BOUNDARY_THICKNESS = 0.2  # [m]
FLOOR_NAME = "floor"
OBSTACLE_PREFIX = "obstacle_"


@dataclass(frozen=True)
class Box:
    """A static box obstacle.

    Attributes:
        center: ``(x, y, z)`` of the box centre in [m].
        half_size: Half extents ``(hx, hy, hz)`` in [m].
        yaw: Rotation about +z in [rad].
        name: Optional label (the geom is always named ``obstacle_<index>``).
    """

    center: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw: float = 0.0
    name: str = ""


@dataclass(frozen=True, eq=False)
class Scene:
    """Static geometry of an environment.

    Attributes:
        name: Environment name.
        boxes: The obstacles.
        bounds: ``(xmin, xmax, ymin, ymax)`` of the floor in [m].
        occupancy: The occupancy map the scene came from, for navigation environments.
        enclose: Whether to add boundary walls around ``bounds``.
    """

    name: str
    boxes: tuple[Box, ...]
    bounds: tuple[float, float, float, float]
    occupancy: OccupancyMap | None = None
    enclose: bool = True

    def sha256(self) -> str:
        """Digest of the geometry (boxes and bounds)."""
        h = hashlib.sha256()
        for b in self.boxes:
            h.update(np.asarray([*b.center, *b.half_size, b.yaw], dtype=np.float64).tobytes())
        h.update(np.asarray(self.bounds, dtype=np.float64).tobytes())
        return h.hexdigest()


def merge_rectangles(grid: NDArray[np.bool_]) -> list[tuple[int, int, int, int]]:
    """Cover the ``True`` cells of ``grid`` with disjoint axis-aligned rectangles.

    Greedy: take the first uncovered cell in row-major order, grow it right along the row, then
    grow the run upward while the whole run stays uncovered and ``True``. Exact cover, usually
    close to minimal for floor plans made of straight walls.

    Returns:
        ``(row, col, n_rows, n_cols)`` per rectangle.
    """
    todo = np.array(grid, dtype=bool, copy=True)
    rows, cols = todo.shape
    rects: list[tuple[int, int, int, int]] = []
    for r in range(rows):
        line = todo[r]
        while line.any():
            c0 = int(np.argmax(line))
            run = line[c0:]
            width = int(np.argmin(run)) if not run.all() else run.size
            height = 1
            while r + height < rows and todo[r + height, c0 : c0 + width].all():
                height += 1
            todo[r : r + height, c0 : c0 + width] = False
            rects.append((r, c0, height, width))
    return rects


def scene_from_map(occ_map: OccupancyMap, *, wall_height: float = WALL_HEIGHT) -> Scene:
    """A scene whose boxes cover the occupied cells of ``occ_map``."""
    res = occ_map.resolution
    ox, oy = occ_map.origin
    boxes = []
    for r, c, h, w in merge_rectangles(occ_map.occupied):
        boxes.append(
            Box(
                center=(ox + (c + w / 2) * res, oy + (r + h / 2) * res, wall_height / 2),
                half_size=(w * res / 2, h * res / 2, wall_height / 2),
            )
        )
    return Scene(occ_map.name, tuple(boxes), occ_map.bounds, occupancy=occ_map)


@dataclass(frozen=True, eq=False)
class World:
    """A compiled model of one robot in one scene.

    Attributes:
        robot: The robot.
        scene: The static scene.
        spec: The MjSpec the model was compiled from.
        model: The compiled model.
        obstacle_geoms: Geom ids of the obstacles (not the floor).
        floor_geom: Geom id of the floor.
    """

    robot: Robot
    scene: Scene
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    obstacle_geoms: NDArray[np.int64] = field(repr=False)
    floor_geom: int

    def to_xml(self) -> str:
        return self.spec.to_xml()


def build_world(robot: Robot, scene: Scene) -> World:
    """Compile ``robot`` placed in ``scene`` into one model.

    The scene is added to the robot's own spec (so the robot keeps its compiler settings,
    defaults and contact exclusions); the robot's root sits where its MJCF puts it and tasks place
    it with :meth:`~sharp_mj.core.robot.RobotBinding.set_configuration`.
    """
    spec = robot.spec()
    spec.modelname = f"{robot.name}_{scene.name}" if scene.name else robot.name
    spec.compiler.degree = False
    spec.option.timestep = robot.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    spec.nuserdata = robot.dim  # holds the controller's current target configuration
    xmin, xmax, ymin, ymax = scene.bounds
    cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    hx, hy = (xmax - xmin) / 2 + 1.0, (ymax - ymin) / 2 + 1.0

    world = spec.worldbody
    spec.add_material(name="floor_mat", rgba=[0.82, 0.82, 0.78, 1.0])
    spec.add_material(name="obstacle_mat", rgba=[0.35, 0.38, 0.45, 1.0])
    world.add_geom(
        name=FLOOR_NAME,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[cx, cy, 0.0],
        size=[hx, hy, 0.1],
        material="floor_mat",
        contype=OBSTACLE_CONTYPE,
        conaffinity=OBSTACLE_CONAFFINITY,
    )
    world.add_light(
        name="sun",
        pos=[cx, cy, 30.0],
        dir=[0, 0, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=0,
    )
    extent = max(xmax - xmin, ymax - ymin)
    world.add_camera(name="top", pos=[cx, cy, 1.1 * extent], quat=[1, 0, 0, 0], fovy=53.0)

    boxes = list(scene.boxes)
    if scene.enclose:
        t = BOUNDARY_THICKNESS / 2
        h = WALL_HEIGHT / 2
        w2, h2 = (xmax - xmin) / 2, (ymax - ymin) / 2
        boxes += [
            Box((cx, ymin - t, h), (w2 + 2 * t, t, h), name="boundary_south"),
            Box((cx, ymax + t, h), (w2 + 2 * t, t, h), name="boundary_north"),
            Box((xmin - t, cy, h), (t, h2, h), name="boundary_west"),
            Box((xmax + t, cy, h), (t, h2, h), name="boundary_east"),
        ]
    for i, b in enumerate(boxes):
        world.add_geom(
            name=f"{OBSTACLE_PREFIX}{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=list(b.center),
            size=list(b.half_size),
            quat=[np.cos(b.yaw / 2), 0.0, 0.0, np.sin(b.yaw / 2)],
            material="obstacle_mat",
            contype=OBSTACLE_CONTYPE,
            conaffinity=OBSTACLE_CONAFFINITY,
        )

    model = spec.compile()
    obstacle = np.array(
        [model.geom(f"{OBSTACLE_PREFIX}{i}").id for i in range(len(boxes))], dtype=np.int64
    )
    return World(robot, scene, spec, model, obstacle, int(model.geom(FLOOR_NAME).id))
