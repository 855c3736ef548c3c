"""Indoor floor plans: rooms, walls, doors and furniture as rectangles, and their occupancy maps.

A :class:`FloorPlan` is an exact geometric description of a building: wall and furniture
rectangles (occupied), rooms (the free interiors between wall faces) and doors (openings cut
through a wall, joining two rooms). :func:`rasterize` turns it into an
:class:`~sharp_mj.core.maps.OccupancyMap`. Plans are built with :class:`sharp_mj.environments.layout.Layout`; the
seeded training-map generator (:func:`generate_floorplan`) lives in :mod:`sharp_mj.environments.floorgen`.

Passability is judged on the rasterised map with :func:`clearance_grid` (distance from each free
cell to the nearest occupied cell [m]): a disc of radius ``r`` fits where the clearance is at
least ``r``; :func:`disc_components` labels the regions a disc can move within.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from sharp_mj.core.exceptions import MapError, UnknownNameError
from sharp_mj.core.maps import OccupancyMap

WALL_THICKNESS = 0.2  # [m]
RESOLUTION = 0.1  # [m], cell size of the rasterised maps
PASSAGE_RADIUS = 0.45  # [m], disc that must get through every plan (Husky half-width + margin)
Axis = Literal["x", "y"]
EPS = 1e-6  # [m], tolerance of coordinate comparisons


def snap_mm(value: float) -> float:
    """Round a coordinate to the millimetre, so plans compare and serialise exactly."""
    return round(float(value), 3) + 0.0


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle ``[xmin, xmax] x [ymin, ymax]`` in [m]."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    def __post_init__(self) -> None:
        values = (self.xmin, self.ymin, self.xmax, self.ymax)
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise MapError(f"rectangle corners must be finite numbers, got {values}")
        if self.xmax - self.xmin <= EPS or self.ymax - self.ymin <= EPS:
            raise MapError(f"rectangle must have positive width and height, got {values}")
        for name, v in zip(("xmin", "ymin", "xmax", "ymax"), values, strict=True):
            object.__setattr__(self, name, snap_mm(v))

    @property
    def width(self) -> float:
        return self.xmax - self.xmin

    @property
    def height(self) -> float:
        return self.ymax - self.ymin

    @property
    def center(self) -> tuple[float, float]:
        return snap_mm((self.xmin + self.xmax) / 2), snap_mm((self.ymin + self.ymax) / 2)

    def contains(self, xy: ArrayLike) -> bool:
        """Whether the point ``(x, y)`` lies in the closed rectangle."""
        x, y = np.asarray(xy, dtype=float)[:2]
        return bool(self.xmin <= x <= self.xmax and self.ymin <= y <= self.ymax)

    def distance(self, xy: ArrayLike) -> float:
        """Euclidean distance in [m] from the point ``(x, y)`` to the rectangle (0 inside)."""
        x, y = np.asarray(xy, dtype=float)[:2]
        dx = max(self.xmin - x, 0.0, x - self.xmax)
        dy = max(self.ymin - y, 0.0, y - self.ymax)
        return math.hypot(dx, dy)

    def shrink(self, margin: float) -> Rect:
        """The rectangle moved inward by ``margin`` [m] on every side (outward if negative)."""
        return Rect(self.xmin + margin, self.ymin + margin, self.xmax - margin, self.ymax - margin)

    def intersection(self, other: Rect) -> Rect | None:
        """The overlap of two rectangles, or None if they only touch or are apart."""
        x0, y0 = max(self.xmin, other.xmin), max(self.ymin, other.ymin)
        x1, y1 = min(self.xmax, other.xmax), min(self.ymax, other.ymax)
        if x1 - x0 <= EPS or y1 - y0 <= EPS:
            return None
        return Rect(x0, y0, x1, y1)

    def minus(self, other: Rect) -> tuple[Rect, ...]:
        """This rectangle with ``other`` cut out, as up to four disjoint rectangles."""
        cut = self.intersection(other)
        if cut is None:
            return (self,)
        pieces = []
        if cut.xmin - self.xmin > EPS:
            pieces.append(Rect(self.xmin, self.ymin, cut.xmin, self.ymax))
        if self.xmax - cut.xmax > EPS:
            pieces.append(Rect(cut.xmax, self.ymin, self.xmax, self.ymax))
        if cut.ymin - self.ymin > EPS:
            pieces.append(Rect(cut.xmin, self.ymin, cut.xmax, cut.ymin))
        if self.ymax - cut.ymax > EPS:
            pieces.append(Rect(cut.xmin, cut.ymax, cut.xmax, self.ymax))
        return tuple(pieces)

    def as_list(self) -> list[float]:
        return [self.xmin, self.ymin, self.xmax, self.ymax]


@dataclass(frozen=True)
class Room:
    """A room: its name and its free interior (between the faces of its walls)."""

    name: str
    rect: Rect


@dataclass(frozen=True)
class Door:
    """An opening through a wall, joining two rooms.

    Attributes:
        center: ``(x, y)`` of the middle of the opening, on the wall's centre line [m].
        width: Clear width of the opening along the wall [m].
        axis: Direction along which the wall runs: ``"x"`` for a wall parallel to the x axis
            (the door is crossed moving along y), ``"y"`` for one parallel to the y axis.
        rooms: Names of the two rooms it joins.
    """

    center: tuple[float, float]
    width: float
    axis: Axis
    rooms: tuple[str, str]

    def __post_init__(self) -> None:
        if self.axis not in ("x", "y"):
            raise MapError(f"door axis must be 'x' or 'y', got {self.axis!r}")
        if not (math.isfinite(self.width) and self.width > 0):
            raise MapError(f"door width must be a positive number, got {self.width!r}")
        if len(self.rooms) != 2 or self.rooms[0] == self.rooms[1]:
            raise MapError(f"a door joins two different rooms, got {self.rooms!r}")
        object.__setattr__(self, "center", (snap_mm(self.center[0]), snap_mm(self.center[1])))
        object.__setattr__(self, "width", snap_mm(self.width))
        object.__setattr__(self, "rooms", (str(self.rooms[0]), str(self.rooms[1])))

    def opening(self, thickness: float = WALL_THICKNESS) -> Rect:
        """The rectangle cut out of a wall of ``thickness`` [m] for this door."""
        (x, y), half, t = self.center, self.width / 2, thickness / 2 + 0.01
        if self.axis == "x":
            return Rect(x - half, y - t, x + half, y + t)
        return Rect(x - t, y - half, x + t, y + half)

    def sides(self, offset: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Two points ``offset`` [m] from the centre line, one on each side of the wall."""
        x, y = self.center
        if self.axis == "x":
            return (x, y - offset), (x, y + offset)
        return (x - offset, y), (x + offset, y)


@dataclass(frozen=True)
class FloorPlan:
    """A building: walls, rooms, doors and furniture inside ``[0, w] x [0, h]``.

    Attributes:
        name: Label, also used for the rasterised map.
        size: ``(w, h)`` in [m].
        walls: Occupied wall rectangles, door openings already cut out.
        rooms: The rooms (free interiors), names unique.
        doors: The doors; each joins two rooms of ``rooms``.
        furniture: Occupied furniture rectangles inside rooms.
    """

    name: str
    size: tuple[float, float]
    walls: tuple[Rect, ...]
    rooms: tuple[Room, ...]
    doors: tuple[Door, ...]
    furniture: tuple[Rect, ...] = ()
    _by_name: dict[str, Room] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        w, h = self.size
        if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
            raise MapError(
                f"plan {self.name!r}: size must be two positive numbers, got {self.size}"
            )
        object.__setattr__(self, "size", (snap_mm(w), snap_mm(h)))
        by_name = {room.name: room for room in self.rooms}
        if len(by_name) != len(self.rooms):
            raise MapError(f"plan {self.name!r}: room names must be unique")
        for door in self.doors:
            missing = [r for r in door.rooms if r not in by_name]
            if missing:
                raise UnknownNameError(f"room of a door of plan {self.name!r}", missing[0], by_name)
        object.__setattr__(self, "_by_name", by_name)

    def room(self, name: str) -> Room:
        """The room called ``name``."""
        if name not in self._by_name:
            raise UnknownNameError(f"room of plan {self.name!r}", name, self._by_name)
        return self._by_name[name]


def room_of(plan: FloorPlan, xy: ArrayLike) -> Room | None:
    """The room whose interior holds the point ``(x, y)``; None in walls and door openings."""
    for room in plan.rooms:
        if room.rect.contains(xy):
            return room
    return None


def cells_in(rect: Rect, shape: tuple[int, int], resolution: float) -> tuple[slice, slice]:
    """``(rows, cols)`` slices of the cells of a grid at origin (0, 0) with centres in ``rect``."""
    spans = []
    for lo, hi, n in ((rect.ymin, rect.ymax, shape[0]), (rect.xmin, rect.xmax, shape[1])):
        a = math.ceil(lo / resolution - 0.5 - 1e-9)
        b = math.ceil(hi / resolution - 0.5 - 1e-9)
        spans.append(slice(min(max(a, 0), n), max(min(b, n), 0)))
    return spans[0], spans[1]


def rasterize(plan: FloorPlan, *, resolution: float = RESOLUTION) -> OccupancyMap:
    """The occupancy map of ``plan``, origin ``(0, 0)`` and row 0 at the bottom.

    A cell is occupied when its centre lies inside a wall or furniture rectangle; the outermost
    ring of cells is always occupied, so the map is closed even if the plan's walls are not.
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapError(f"resolution must be a positive number of metres, got {resolution!r}")
    w, h = plan.size
    cols, rows = round(w / resolution), round(h / resolution)
    grid = np.zeros((rows, cols), dtype=bool)
    for rect in (*plan.walls, *plan.furniture):
        grid[cells_in(rect, grid.shape, resolution)] = True
    grid[[0, -1], :] = True
    grid[:, [0, -1]] = True
    return OccupancyMap(grid, resolution, (0.0, 0.0), plan.name)


def clearance_grid(occ_map: OccupancyMap) -> NDArray[np.float64]:
    """Distance [m] from each free cell to the nearest occupied cell's edge; 0 where occupied.

    The Euclidean distance transform between cell centres minus half a cell, so a disc of radius
    ``r`` centred on a cell fits in free space where the value is at least ``r``.
    """
    free = occ_map.free
    dist = ndimage.distance_transform_edt(free) * occ_map.resolution - occ_map.resolution / 2
    return np.where(free, np.maximum(dist, 0.0), 0.0)


def disc_components(occ_map: OccupancyMap, radius: float) -> tuple[NDArray[np.int32], int]:
    """Connected regions (8-neighbourhood) of the cells where a disc of ``radius`` [m] fits.

    Returns:
        ``(labels, count)``: label 0 where the disc does not fit, 1..count elsewhere.
    """
    passable = clearance_grid(occ_map) >= radius
    labels, count = ndimage.label(passable, structure=np.ones((3, 3), dtype=bool))
    return labels.astype(np.int32), int(count)


def shared_side(a: Rect, b: Rect) -> tuple[Axis, float, float, float] | None:
    """The stretch of boundary two touching cells share: ``(axis, at, lo, hi)`` or None.

    ``axis`` is the direction of the shared wall, ``at`` its centre-line coordinate across that
    direction and ``[lo, hi]`` its extent along it [m].
    """
    for axis, at_pairs, span in (
        ("y", ((a.xmax, b.xmin), (a.xmin, b.xmax)), (max(a.ymin, b.ymin), min(a.ymax, b.ymax))),
        ("x", ((a.ymax, b.ymin), (a.ymin, b.ymax)), (max(a.xmin, b.xmin), min(a.xmax, b.xmax))),
    ):
        for p, q in at_pairs:
            if abs(p - q) < EPS and span[1] - span[0] > EPS:
                return axis, p, span[0], span[1]  # type: ignore[return-value]
    return None


__all__ = [
    "PASSAGE_RADIUS",
    "RESOLUTION",
    "WALL_THICKNESS",
    "Door",
    "FloorPlan",
    "Rect",
    "Room",
    "cells_in",
    "clearance_grid",
    "disc_components",
    "rasterize",
    "room_of",
    "shared_side",
]
