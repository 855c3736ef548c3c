"""The seeded training-map generator: indoor floor plans with rooms, corridors and doors.

The building rectangle is cut recursively (guillotine cuts on a 0.1 m grid) into rooms, with
long thin strips set aside as corridors. Doors follow a random spanning tree of the room
adjacency graph (corridor doors drawn first, so corridors become hubs) plus a few extra doors
that close loops; widths of 1.1-1.6 m let a Husky-sized base (0.99 x 0.67 m) through. Rooms get
furniture boxes, each kept only if the room stays traversable for a disc of
:data:`PASSAGE_RADIUS`; every finished plan is checked to be connected for that disc. The doors
are reported with the plan: they are the bottlenecks a critical-region predictor should find.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from sharp_mj.core.exceptions import MapError
from sharp_mj.environments.floorplan import (
    PASSAGE_RADIUS,
    RESOLUTION,
    WALL_THICKNESS,
    FloorPlan,
    Rect,
    Room,
    cells_in,
    disc_components,
    rasterize,
)
from sharp_mj.environments.layout import Layout

SIZE_RANGE = (10, 30)  # [m], side lengths of generated buildings (whole metres)
DOOR_WIDTHS = (1.1, 1.2, 1.3, 1.4, 1.5, 1.6)  # [m]
CORRIDOR_WIDTHS = (1.8, 2.0, 2.2, 2.4)  # [m] between wall centre lines
MIN_SIDE = 2.6  # [m], shortest side of a room between wall centre lines
MAX_SIDE = 8.0  # [m], a room with a longer side is cut again whenever it can be
EXTRA_DOOR_PROBABILITY = 0.15  # per adjacent pair left out of the spanning tree
DOOR_KEEPOUT = 1.2  # [m], least distance from furniture to a door centre
_ATTEMPTS = 50


def _grid(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A random multiple of 0.1 m in ``[lo, hi]``."""
    return round(
        int(rng.integers(math.ceil(lo * 10 - 1e-6), math.floor(hi * 10 + 1e-6) + 1)) / 10, 1
    )


def _split(rect: Rect, axis: str, at: float) -> tuple[Rect, Rect]:
    if axis == "x":  # cut across x at x = at
        return Rect(rect.xmin, rect.ymin, at, rect.ymax), Rect(at, rect.ymin, rect.xmax, rect.ymax)
    return Rect(rect.xmin, rect.ymin, rect.xmax, at), Rect(rect.xmin, at, rect.xmax, rect.ymax)


def _subdivide(
    rng: np.random.Generator, rect: Rect, depth: int, out: list[tuple[str, Rect]]
) -> None:
    """Append ``(kind, cell)`` leaves of a recursive subdivision of ``rect`` to ``out``."""
    long_axis = "x" if rect.width >= rect.height else "y"
    length, short = max(rect.width, rect.height), min(rect.width, rect.height)
    if length < 2 * MIN_SIDE:
        out.append(("room", rect))
        return
    if length <= MAX_SIDE and length <= 2 * short and rng.random() < 0.55:
        out.append(("room", rect))
        return
    lo = rect.xmin if long_axis == "x" else rect.ymin
    across_lo = rect.ymin if long_axis == "x" else rect.xmin
    width = float(rng.choice(CORRIDOR_WIDTHS))
    if depth <= 2 and length >= 10 and short >= 2 * MIN_SIDE + width and rng.random() < 0.5:
        # A corridor running along the long side, rooms on both sides of it.
        at = _grid(rng, across_lo + MIN_SIDE, across_lo + short - MIN_SIDE - width)
        cut = "y" if long_axis == "x" else "x"
        first, rest = _split(rect, cut, at)
        corridor, second = _split(rest, cut, at + width)
        _subdivide(rng, first, depth + 1, out)
        out.append(("corridor", corridor))
        _subdivide(rng, second, depth + 1, out)
        return
    axis, start, extent = long_axis, lo, length
    if short >= 2 * MIN_SIDE and rng.random() < 0.2:
        axis, start, extent = ("y" if long_axis == "x" else "x"), across_lo, short
    first, second = _split(rect, axis, _grid(rng, start + MIN_SIDE, start + extent - MIN_SIDE))
    _subdivide(rng, first, depth + 1, out)
    _subdivide(rng, second, depth + 1, out)


def _spanning_doors(rng: np.random.Generator, layout: Layout, kinds: dict[str, str]) -> bool:
    """Cut doors along a random spanning tree plus extras; False if some room is unreachable."""
    names = list(layout.cells)
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            try:
                _, _, lo, hi = layout.door_span(a, b)
            except MapError:
                continue
            if hi - lo >= max(DOOR_WIDTHS):
                hub = kinds[a] == "corridor" or kinds[b] == "corridor"
                pairs.append((float(rng.random()) + (0.0 if hub else 0.5), a, b))
    parent = {n: n for n in names}

    def root(n: str) -> str:
        while parent[n] != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    for _, a, b in sorted(pairs):
        ra, rb = root(a), root(b)
        if ra != rb or rng.random() < EXTRA_DOOR_PROBABILITY:
            parent[ra] = rb
            _, _, lo, hi = layout.door_span(a, b)
            width = float(rng.choice(DOOR_WIDTHS))
            layout.door(a, b, width=width, at=_grid(rng, lo, hi - width) + width / 2)
    return len({root(n) for n in names}) == 1


def _room_passable(grid: np.ndarray, room: Room, openings: list[Rect]) -> bool:
    """Whether the room's disc-passable space is one region reaching all its door openings."""
    rows, cols = cells_in(room.rect.shrink(-1.0), grid.shape, RESOLUTION)
    clearance = ndimage.distance_transform_edt(~grid[rows, cols]) * RESOLUTION - RESOLUTION / 2
    region = np.zeros_like(grid)
    for rect in (room.rect, *openings):
        region[cells_in(rect, grid.shape, RESOLUTION)] = True
    labels, count = ndimage.label(
        region[rows, cols] & (clearance >= PASSAGE_RADIUS), np.ones((3, 3), dtype=bool)
    )
    if count != 1:
        return False
    for hole in openings:
        r, c = (math.floor(v / RESOLUTION) for v in (hole.center[1], hole.center[0]))
        if labels[r - rows.start, c - cols.start] != 1:
            return False
    return True


def _furnish(rng: np.random.Generator, layout: Layout, kinds: dict[str, str]) -> None:
    """Add furniture boxes to rooms, keeping every room traversable."""
    plan = layout.build()
    grid = np.array(rasterize(plan).occupied)
    for room in plan.rooms:
        if kinds[room.name] != "room":
            continue
        doors = [d for d in plan.doors if room.name in d.rooms]
        openings = [d.opening() for d in doors]
        box = room.rect
        for _ in range(int(rng.integers(0, 4))):
            w, h = _grid(rng, 0.4, 1.6), _grid(rng, 0.4, 1.2)
            if rng.random() < 0.5:
                w, h = h, w
            if w > box.width - 1.2 or h > box.height - 1.2:
                continue
            x, y = _grid(rng, box.xmin, box.xmax - w), _grid(rng, box.ymin, box.ymax - h)
            side = int(rng.integers(0, 6))  # 0-3: against a wall, 4-5: free standing
            x = {0: box.xmin, 1: box.xmax - w}.get(side, x)
            y = {2: box.ymin, 3: box.ymax - h}.get(side, y)
            item = Rect(x, y, x + w, y + h)
            if any(item.distance(d.center) < DOOR_KEEPOUT for d in doors):
                continue
            trial = grid.copy()
            trial[cells_in(item, grid.shape, RESOLUTION)] = True
            if _room_passable(trial, room, openings):
                grid = trial
                layout.add_furniture(item.xmin, item.ymin, item.xmax, item.ymax)


def generate_floorplan(
    seed: int, *, size: tuple[float, float] | None = None, name: str | None = None
) -> FloorPlan:
    """A random indoor floor plan, the same for the same ``seed``.

    Args:
        seed: Non-negative integer seed.
        size: ``(w, h)`` in [m], multiples of 0.1 m between 6 and 100; drawn from
            :data:`SIZE_RANGE` (whole metres, squares and rectangles) if None.
        name: Plan name; ``"gen_<seed>"`` if None.

    Returns:
        A plan whose rooms are all connected for a disc of :data:`PASSAGE_RADIUS`.

    Raises:
        MapError: for a bad seed or size.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise MapError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(int(seed))
    if size is None:
        w = float(rng.integers(SIZE_RANGE[0], SIZE_RANGE[1] + 1))
        h = w if rng.random() < 0.4 else float(rng.integers(SIZE_RANGE[0], SIZE_RANGE[1] + 1))
    else:
        w, h = (float(v) for v in size)
        if not all(6.0 <= v <= 100.0 and abs(v * 10 - round(v * 10)) < 1e-6 for v in (w, h)):
            raise MapError(f"size must be two multiples of 0.1 m in [6, 100], got {size!r}")
    half = WALL_THICKNESS / 2
    outline = Rect(half, half, w - half, h - half)
    for _ in range(_ATTEMPTS):
        leaves: list[tuple[str, Rect]] = []
        _subdivide(rng, outline, 0, leaves)
        layout = Layout(name or f"gen_{seed}", (w, h))
        kinds, counts = {}, {"room": 0, "corridor": 0}
        for kind, cell in leaves:
            kinds[layout.cell(f"{kind}_{counts[kind]}", *cell.as_list())] = kind
            counts[kind] += 1
        if not _spanning_doors(rng, layout, kinds):
            continue
        _furnish(rng, layout, kinds)
        plan = layout.build()
        if is_connected(plan):
            return plan
    raise MapError(f"no connected floor plan of size {w} x {h} m found for seed {seed}")


def is_connected(plan: FloorPlan, *, radius: float = PASSAGE_RADIUS) -> bool:
    """Whether a disc of ``radius`` [m] can reach every room of ``plan`` from every other."""
    labels, count = disc_components(rasterize(plan), radius)
    if count != 1:
        return False
    return all(labels[cells_in(room.rect, labels.shape, RESOLUTION)].any() for room in plan.rooms)


def training_floorplans(n: int = 30, *, seed: int = 0) -> list[FloorPlan]:
    """``n`` generated training plans, named ``train_<seed>_<i>``, deterministic for ``seed``."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise MapError(f"n must be a positive integer, got {n!r}")
    seeds = np.random.SeedSequence(seed).generate_state(n)
    return [generate_floorplan(int(s), name=f"train_{seed}_{i:03d}") for i, s in enumerate(seeds)]
