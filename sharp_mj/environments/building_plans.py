"""Layouts of the test environments, written out by hand with :class:`~sharp_mj.environments.layout.Layout`.

S1 is a corridor with offices on both sides, S2 a side corridor with a pillared hall. L1 is a comb
(a long spine corridor with double-loaded wings and halls between them), L2 a cloister (a ring
corridor around a pillared atrium, rooms inside and outside the ring), L3 a campus of three
buildings (offices, a shelved warehouse, a gallery of rooms opening into one another) joined by
long corridors. Coordinates are wall centre lines in [m].
"""

from __future__ import annotations

from collections.abc import Callable

from sharp_mj.environments.floorplan import FloorPlan
from sharp_mj.environments.layout import Layout

_WIDTHS = (1.2, 1.4, 1.6, 1.1, 1.3, 1.5)  # [m], door widths, used in turn
ARCHWAY = 2.0  # [m], width of openings between corridor pieces


class _Doors:
    """Cuts doors with widths taken in turn from :data:`_WIDTHS`."""

    def __init__(self, layout: Layout) -> None:
        self.layout, self.count = layout, 0

    def __call__(
        self, a: str, b: str, *, at: float | None = None, width: float | None = None
    ) -> None:
        if width is None:
            width = _WIDTHS[self.count % len(_WIDTHS)]
            self.count += 1
        self.layout.door(a, b, width=width, at=at)


def _row(
    layout: Layout, prefix: str, along: str, lo: float, hi: float, a0: float, a1: float, n: int
) -> list[str]:
    """``n`` cells side by side splitting ``[lo, hi]`` along ``along``, spanning ``[a0, a1]``."""
    cuts = [lo] + [round(lo + (hi - lo) * i / n, 1) for i in range(1, n)] + [hi]
    names = []
    for i in range(n):
        box = (cuts[i], a0, cuts[i + 1], a1) if along == "x" else (a0, cuts[i], a1, cuts[i + 1])
        names.append(layout.cell(f"{prefix}_{i}", *box))
    return names


def _pillars(
    layout: Layout, xs: tuple[float, ...], ys: tuple[float, ...], side: float = 0.4
) -> None:
    for x in xs:
        for y in ys:
            layout.add_furniture(x - side / 2, y - side / 2, x + side / 2, y + side / 2)


def _s1() -> FloorPlan:
    lay = Layout("s1", (15.0, 15.0))
    door = _Doors(lay)
    lay.cell("corridor", 0.1, 6.6, 14.9, 8.6)
    for name, box in (
        ("office_sw", (0.1, 0.1, 5.0, 6.6)),
        ("lab", (5.0, 0.1, 10.0, 6.6)),
        ("office_se", (10.0, 0.1, 14.9, 6.6)),
        ("office_nw", (0.1, 8.6, 4.0, 14.9)),
        ("meeting", (4.0, 8.6, 9.5, 14.9)),
        ("office_ne", (9.5, 8.6, 14.9, 14.9)),
    ):
        lay.cell(name, *box)
        door(name, "corridor")
    door("office_sw", "lab", at=2.0)
    door("meeting", "office_ne", at=12.5)
    lay.add_furniture(6.0, 2.0, 9.0, 3.0)  # lab bench
    lay.add_furniture(5.9, 10.8, 7.7, 12.6)  # meeting table
    lay.add_furniture(0.2, 0.2, 1.4, 0.8)
    lay.add_furniture(13.6, 13.2, 14.8, 14.8)
    return lay.build()


def _s2() -> FloorPlan:
    lay = Layout("s2", (15.0, 15.0))
    door = _Doors(lay)
    lay.cell("corridor", 5.0, 0.1, 7.0, 14.9)
    for i, (y0, y1) in enumerate(((0.1, 4.5), (4.5, 9.8), (9.8, 14.9))):
        door(lay.cell(f"room_w{i}", 0.1, y0, 5.0, y1), "corridor")
    lay.cell("hall", 7.0, 0.1, 14.9, 8.0)
    lay.cell("office_n", 7.0, 8.0, 11.0, 14.9)
    lay.cell("store", 11.0, 8.0, 14.9, 14.9)
    door("hall", "corridor", at=1.8)
    door("hall", "corridor", at=6.2)
    door("office_n", "corridor")
    door("office_n", "store")
    door("store", "hall", at=13.0)
    door("room_w0", "room_w1", at=1.5)
    _pillars(lay, (9.6, 12.4), (2.8, 5.4))
    lay.add_furniture(0.2, 12.0, 0.9, 14.8)  # shelf
    lay.add_furniture(7.8, 13.8, 10.2, 14.8)  # desk
    return lay.build()


def _wing(
    lay: Layout,
    door: _Doors,
    name: str,
    x: float,
    y0: float,
    y1: float,
    depth: tuple[float, float],
    n: int,
) -> str:
    """A north-south corridor at ``x`` with ``n`` rooms on each side, ``depth`` = (west, east)."""
    corridor = lay.cell(name, x - 1.3, y0, x + 1.3, y1)
    for side, (a0, a1) in (
        ("w", (x - 1.3 - depth[0], x - 1.3)),
        ("e", (x + 1.3, x + 1.3 + depth[1])),
    ):
        rooms = _row(lay, f"{name}_{side}", "y", y0, y1, a0, a1, n)
        for i, room in enumerate(rooms):
            door(room, corridor)
            if i % 2 == 1:
                door(room, rooms[i - 1])
    return corridor


def _l1() -> FloorPlan:
    lay = Layout("l1", (75.0, 75.0))
    door = _Doors(lay)
    spine = lay.cell("spine", 0.1, 36.0, 74.9, 39.0)
    for k, x in enumerate((9.9, 37.5, 65.0)):
        wing = _wing(lay, door, f"north{k}", x, 39.0, 74.9, (8.5 if k == 0 else 7.0, 7.0), 6)
        door(wing, spine, width=ARCHWAY)
    for k, x in enumerate((22.0, 52.0)):
        wing = _wing(lay, door, f"south{k}", x, 0.1, 36.0, (8.0, 8.0), 5)
        door(wing, spine, width=ARCHWAY)
    lay.cell("canteen", 18.2, 39.0, 29.2, 52.0)
    door("canteen", spine, at=21.0)
    door("canteen", spine, at=26.0)
    door("canteen", "north1_w_0")
    _pillars(lay, (21.4, 25.4), (43.4, 47.6))
    lay.cell("auditorium", 31.3, 14.0, 42.7, 36.0)
    door("auditorium", spine, at=34.0)
    door("auditorium", spine, at=40.0)
    door("auditorium", "south1_w_2")
    for r in range(4):
        lay.add_furniture(33.0, 17.0 + 3.0 * r, 41.0, 17.6 + 3.0 * r)  # rows of seats
    lay.cell("store_west", 0.1, 22.0, 12.7, 36.0)
    door("store_west", spine)
    lay.cell("lab_east", 61.3, 24.0, 74.9, 36.0)
    lay.cell("lab_back", 61.3, 12.0, 74.9, 24.0)
    door("lab_east", spine)
    door("lab_back", "lab_east")
    door("lab_back", "south1_e_2")
    lay.add_furniture(64.0, 27.0, 72.0, 28.0)
    lay.add_furniture(64.0, 31.0, 72.0, 32.0)
    return lay.build()


def _l2() -> FloorPlan:
    lay = Layout("l2", (75.0, 75.0))
    door = _Doors(lay)
    ring = {
        "ring_s": (10.0, 10.0, 65.0, 12.6),
        "ring_n": (10.0, 62.4, 65.0, 65.0),
        "ring_w": (10.0, 12.6, 12.6, 62.4),
        "ring_e": (62.4, 12.6, 65.0, 62.4),
    }
    for name, box in ring.items():
        lay.cell(name, *box)
    for a, b in (
        ("ring_w", "ring_s"),
        ("ring_w", "ring_n"),
        ("ring_e", "ring_s"),
        ("ring_e", "ring_n"),
    ):
        door(a, b, width=ARCHWAY)
    for name, box in (
        ("corner_sw", (0.1, 0.1, 10.0, 10.0)),
        ("corner_se", (65.0, 0.1, 74.9, 10.0)),
        ("corner_nw", (0.1, 65.0, 10.0, 74.9)),
        ("corner_ne", (65.0, 65.0, 74.9, 74.9)),
    ):
        lay.cell(name, *box)
    outer = {
        "ring_s": _row(lay, "outer_s", "x", 10.0, 65.0, 0.1, 10.0, 6),
        "ring_n": _row(lay, "outer_n", "x", 10.0, 65.0, 65.0, 74.9, 6),
        "ring_w": _row(lay, "outer_w", "y", 10.0, 65.0, 0.1, 10.0, 6),
        "ring_e": _row(lay, "outer_e", "y", 10.0, 65.0, 65.0, 74.9, 6),
    }
    for corridor, rooms in outer.items():
        for room in rooms:
            door(room, corridor)
    for corner, a, b in (
        ("corner_sw", "outer_s_0", "outer_w_0"),
        ("corner_se", "outer_s_5", "outer_e_0"),
        ("corner_nw", "outer_n_0", "outer_w_5"),
        ("corner_ne", "outer_n_5", "outer_e_5"),
    ):
        door(corner, a)
        door(corner, b)
    inner = {
        "ring_s": _row(lay, "inner_s", "x", 12.6, 62.4, 12.6, 20.6, 5),
        "ring_n": _row(lay, "inner_n", "x", 12.6, 62.4, 54.4, 62.4, 5),
        "ring_w": _row(lay, "inner_w", "y", 20.6, 54.4, 12.6, 20.6, 3),
        "ring_e": _row(lay, "inner_e", "y", 20.6, 54.4, 54.4, 62.4, 3),
    }
    for corridor, rooms in inner.items():
        for i, room in enumerate(rooms):
            if corridor in ("ring_s", "ring_n") or i != 1:
                door(room, corridor)
    atrium = lay.cell("atrium", 20.6, 20.6, 54.4, 54.4)
    for room in ("inner_s_2", "inner_n_2", "inner_w_1", "inner_e_1"):
        door(room, atrium, width=1.6)
    for a, b in (("inner_w_1", "inner_w_0"), ("inner_e_1", "inner_e_2")):
        door(a, b)
    _pillars(lay, (27.5, 33.0, 42.0, 47.5), (27.5, 33.0, 42.0, 47.5), side=0.6)
    lay.add_furniture(35.5, 35.5, 39.5, 39.5)  # fountain
    return lay.build()


def _l3() -> FloorPlan:
    lay = Layout("l3", (75.0, 75.0))
    door = _Doors(lay)
    # Building A: offices on both sides of a corridor that runs on east to building B.
    corridor = lay.cell("corridor_a", 0.1, 55.0, 45.0, 57.4)
    for room in _row(lay, "office_n", "x", 0.1, 30.0, 57.4, 74.9, 5):
        door(room, corridor)
    for room in _row(lay, "office_s", "x", 0.1, 30.0, 40.0, 55.0, 5):
        door(room, corridor)
    # Building B: a warehouse hall with shelf rows, offices along its south side.
    hall = lay.cell("warehouse", 45.0, 52.0, 74.9, 74.9)
    door(hall, corridor, width=1.6)
    for i, room in enumerate(_row(lay, "depot", "x", 45.0, 74.9, 45.0, 52.0, 4)):
        door(room, hall)
        if i == 1:
            door(room, "depot_2")
    for k in range(6):
        x = 49.0 + 4.2 * k
        lay.add_furniture(x, 56.0, x + 0.8, 70.0)
    # Building C: a gallery of 3 x 6 rooms opening into one another.
    rows = [
        _row(lay, f"gallery_{r}", "x", 10.0, 74.9, 0.1 + 8.3 * r, 0.1 + 8.3 * (r + 1), 6)
        for r in range(3)
    ]
    for r, row in enumerate(rows):
        for c, room in enumerate(row):
            if c > 0 and (r != 1 or c != 3):
                door(room, row[c - 1])
            if r > 0 and c in ((0, 3, 5) if r == 1 else (1, 4)):
                door(room, rows[r - 1][c])
    # Long corridors joining the buildings.
    lay.cell("bridge_ac", 14.0, 25.0, 16.6, 40.0)
    door("bridge_ac", "office_s_2", width=1.6)
    door("bridge_ac", "gallery_2_0", width=1.6)
    lay.cell("bridge_bc", 54.0, 25.0, 56.6, 45.0)
    door("bridge_bc", "depot_1", width=1.6)
    door("bridge_bc", "gallery_2_4", width=1.6)
    return lay.build()


PLAN_BUILDERS: dict[str, Callable[[], FloorPlan]] = {
    "s1": _s1,
    "s2": _s2,
    "l1": _l1,
    "l2": _l2,
    "l3": _l3,
}
"""Functions building each test environment's plan, by environment name."""
