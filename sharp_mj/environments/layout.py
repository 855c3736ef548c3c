"""A builder for floor plans: rooms given as *cells*, rectangles bounded by their walls' centre lines.

Every cell gets walls of ``thickness`` centred on its four sides, so that neighbouring cells share
one wall; walls on the same line are merged; area of the map that no cell covers is filled solid
(outside the building, courtyards, shafts). Doors are cut through the wall two cells share.
Coordinates on the 0.1 m grid keep the rasterised walls exact.
"""

from __future__ import annotations

import numpy as np

from sharp_mj.core.exceptions import MapError, UnknownNameError
from sharp_mj.core.world import merge_rectangles
from sharp_mj.environments.floorplan import (
    EPS,
    RESOLUTION,
    WALL_THICKNESS,
    Axis,
    Door,
    FloorPlan,
    Rect,
    Room,
    cells_in,
    shared_side,
)

DOOR_MARGIN = 0.2  # [m], least distance from a door opening to a wall meeting its wall


class Layout:
    """Builds a :class:`FloorPlan` from cells (rooms given by their walls' centre lines).

    Every cell gets walls of ``thickness`` centred on its four sides; walls shared by neighbours
    are merged; area of ``[0, w] x [0, h]`` that no cell covers is filled solid (outside the
    building, courtyards, shafts). Doors are cut through the wall two cells share. Coordinates
    on a 0.1 m grid keep the rasterised walls exact.
    """

    def __init__(self, name: str, size: tuple[float, float], *, thickness: float = WALL_THICKNESS):
        self.name = name
        self.size = (float(size[0]), float(size[1]))
        self.thickness = float(thickness)
        self.cells: dict[str, Rect] = {}
        self.doors: list[Door] = []
        self.furniture: list[Rect] = []

    def cell(self, name: str, xmin: float, ymin: float, xmax: float, ymax: float) -> str:
        """Add the cell ``name``; its coordinates are the centre lines of its walls [m]."""
        if name in self.cells:
            raise MapError(f"plan {self.name!r}: cell {name!r} is defined twice")
        rect = Rect(xmin, ymin, xmax, ymax)
        w, h = self.size
        if rect.xmin < -EPS or rect.ymin < -EPS or rect.xmax > w + EPS or rect.ymax > h + EPS:
            raise MapError(f"plan {self.name!r}: cell {name!r} {rect.as_list()} leaves the map")
        for other, orect in self.cells.items():
            if rect.intersection(orect) is not None:
                raise MapError(f"plan {self.name!r}: cells {name!r} and {other!r} overlap")
        self.cells[name] = rect
        return name

    def door_span(self, a: str, b: str) -> tuple[Axis, float, float, float]:
        """``(axis, at, lo, hi)``: where the centre of a door of zero width may go on a-b."""
        for n in (a, b):
            if n not in self.cells:
                raise UnknownNameError(f"cell of plan {self.name!r}", n, self.cells)
        side = shared_side(self.cells[a], self.cells[b])
        if side is None:
            raise MapError(f"plan {self.name!r}: cells {a!r} and {b!r} share no wall")
        axis, at, lo, hi = side
        pad = self.thickness / 2 + DOOR_MARGIN
        return axis, at, lo + pad, hi - pad

    def door(self, a: str, b: str, *, width: float = 1.4, at: float | None = None) -> Door:
        """Cut a door of ``width`` [m] through the wall of cells ``a`` and ``b``.

        Args:
            a: One cell.
            b: The other cell.
            width: Clear width [m].
            at: Coordinate along the wall of the door's centre [m]; the middle of the shared
                wall if None. The centre is moved (by less than 5 cm) so that the opening's
                edges lie on the 0.1 m grid.
        """
        axis, line, lo, hi = self.door_span(a, b)
        centre = (lo + hi) / 2 if at is None else float(at)
        edge = round((centre - width / 2) / RESOLUTION) * RESOLUTION
        if edge < lo - EPS or edge + width > hi + EPS:
            raise MapError(
                f"plan {self.name!r}: a {width} m door at {centre} does not fit in the wall of "
                f"{a!r} and {b!r} (its centre must leave the door within [{lo:.2f}, {hi:.2f}])"
            )
        along = edge + width / 2
        door = Door((along, line) if axis == "x" else (line, along), width, axis, (a, b))
        self.doors.append(door)
        return door

    def add_furniture(self, xmin: float, ymin: float, xmax: float, ymax: float) -> Rect:
        """Add a furniture box (occupied rectangle, interior coordinates) [m]."""
        rect = Rect(xmin, ymin, xmax, ymax)
        self.furniture.append(rect)
        return rect

    def walls(self) -> tuple[Rect, ...]:
        """Wall rectangles: merged cell sides and solid fill, door openings cut out."""
        t2 = self.thickness / 2
        lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
        for r in self.cells.values():
            for key, span in (
                (("x", r.ymin), (r.xmin, r.xmax)),
                (("x", r.ymax), (r.xmin, r.xmax)),
                (("y", r.xmin), (r.ymin, r.ymax)),
                (("y", r.xmax), (r.ymin, r.ymax)),
            ):
                lines.setdefault(key, []).append(span)
        rects = []
        for (axis, at), spans in sorted(lines.items()):
            for lo, hi in _union(spans):
                if axis == "x":
                    rects.append(Rect(lo - t2, at - t2, hi + t2, at + t2))
                else:
                    rects.append(Rect(at - t2, lo - t2, at + t2, hi + t2))
        rects.extend(self._solid_fill())
        for door in self.doors:
            hole = door.opening(self.thickness)
            rects = [piece for rect in rects for piece in rect.minus(hole)]
        return tuple(rects)

    def _solid_fill(self) -> list[Rect]:
        w, h = self.size
        cols, rows = round(w / RESOLUTION), round(h / RESOLUTION)
        covered = np.zeros((rows, cols), dtype=bool)
        for r in self.cells.values():
            covered[cells_in(r, covered.shape, RESOLUTION)] = True
        res = RESOLUTION
        return [
            Rect(c * res, r * res, (c + nc) * res, (r + nr) * res)
            for r, c, nr, nc in merge_rectangles(~covered)
        ]

    def build(self) -> FloorPlan:
        """The finished plan; rooms are the cells' interiors."""
        rooms = tuple(Room(n, r.shrink(self.thickness / 2)) for n, r in self.cells.items())
        return FloorPlan(
            self.name, self.size, self.walls(), rooms, tuple(self.doors), tuple(self.furniture)
        )


def _union(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Union of closed intervals, touching ones merged."""
    merged: list[list[float]] = []
    for lo, hi in sorted(spans):
        if merged and lo <= merged[-1][1] + EPS:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [(lo, hi) for lo, hi in merged]
