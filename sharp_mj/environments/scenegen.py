"""The seeded training-scene generator of the Fetch arm: cabinets, windows and slots, as boxes.

Scenes are built for the workspace critical-region predictor (a 3D UNet on voxel grids with
labels from motion plans, as in HARP's Fetch pipeline). They are in the families of the fixed
scenes M1 and M2 (:mod:`sharp_mj.environments.scenes`) but drawn at random: every scene has one main *part* of
its kind, placed in front of the robot, to its left or to its right, and possibly one extra part on
another side. The parts are:

* ``cabinet``: a legged table (top 0.40-0.75 m) carrying a cabinet open toward the robot, with 1-3
  bays (0.30-0.50 m wide) on 2-4 levels (0.25-0.40 m high), 0.28-0.45 m deep, boards 0.02-0.04 m
  thick, with or without a bottom board; 0-3 clutter boxes on the free table beside it.
* ``window``: a wall 0.50-0.80 m from the robot, 0.02-0.05 m thick, with one or two windows
  (0.25-0.50 m wide, 0.25-0.45 m high, sill 0.60-1.05 m, 0.10-0.40 m of wall between two),
  in 65 % of window parts a block or legged table behind it (top 0.08-0.30 m under the lowest
  sill, at least 0.35 m high) with 0-3 clutter boxes lower than the sills.
* ``slot``: a side table (top 0.60-0.80 m) whose near edge has an apron and a low rail, leaving a
  slot 0.25-0.45 m high into the space under its top, with side panels (which frame the slot on
  its ends too) or open ends, and a back panel or back legs; 0-2 clutter boxes on top.
* ``table`` (extra parts only): a legged table (top 0.40-0.80 m) with 1-4 clutter boxes.

Main parts stand in front (60 %), left (30 %) or right (10 %) for cabinets and windows, and
front, left or right (30, 40, 30 %) for slots; a second part of kind slot, table, cabinet or
window (35, 35, 15, 15 %) is added on another side in 60 % of scenes when one fits (clear of the
first part and of the :data:`APPROACH` in front of its openings). A part is built in a local
frame (``u`` away from the robot, ``v`` across, ``z`` up) and placed by an axis permutation
(front: ``(x, y) = (u, v)``; left: ``(v, u)``; right: ``(v, -u)``), so all boxes stay
axis-aligned; coordinates are multiples of 5 mm. Every near face is at least
:data:`BASE_CLEARANCE` from the base's axis; openings are inside the arm's reach (:func:`reach`:
compartment centres within :data:`COMPARTMENT_REACH`, window centres within
:data:`WINDOW_REACH`, the slot within :data:`SLOT_REACH`). A part is kept only if
:data:`NOMINAL_Q` stays free with :data:`NOMINAL_MARGIN` of clearance (checked by MuJoCo), and a
finished scene only if it keeps the base clear, has unique box names and differs from M1 and M2.
Rejections redraw: a part's parameters until its openings are in reach, the main part (side
included) until NOMINAL_Q is free, the extra part up to 8 times (then the scene has none), and a
whole scene from the next derived stream. The streams are ``SeedSequence([_SALT, seed, k])``
(``k = 0`` draws the kind, ``k = 1, 2, ...`` the successive scene draws), so the result depends
only on the seed and the kind. The openings are reported with the scene (:class:`Opening`): they
are the bottlenecks a critical-region predictor should find.

Seeds: :func:`training_scenes` draws from :data:`TRAINING_SEEDS`, ``[10**7, 10**9 + 10**7)``:
training set ``k`` (0-999) uses the block ``[10**7 + k * 10**6, 10**7 + (k + 1) * 10**6)``.
Seeds in ``[0, 10**7)`` are never used by it and are left to validation and test scenes and to
unit tests. The streams are salted, so equal integer seeds of other generators (floor plans) do
not give related draws.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import ArrayLike

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import MapError, UnknownNameError
from sharp_mj.core.world import Box, Scene, build_world
from sharp_mj.environments.scenes import BOUNDS, Opening, scene_names
from sharp_mj.environments.scenes import scene as fixed_scene
from sharp_mj.robots_xml.fetch import NOMINAL_Q, Fetch

KINDS: tuple[str, ...] = ("cabinet", "window", "slot")
SIDES: tuple[str, ...] = ("front", "left", "right")
EXTRA_PARTS: tuple[str, ...] = ("slot", "table", "cabinet", "window")

SHOULDER_X = 0.03265  # [m], x of the shoulder-pan axis (torso joint x + pan offset)
SHOULDER_Z = (0.72601, 1.11216)  # [m], shoulder-pan height with the torso down and up
REACH = 1.125  # [m], pan axis to fingertips with the arm straight
COMPARTMENT_REACH = 0.9  # [m], most distance from the shoulder to a compartment's centre
WINDOW_REACH = 0.8  # [m], to a window's centre (the arm reaches 0.3 m or more beyond it)
SLOT_REACH = 0.75  # [m], to the nearest point of a slot
OPENING_SIZES = (0.25, 0.5)  # [m], range of the narrow sides of windows, compartments and slots
BASE_CLEARANCE = 0.4  # [m], least distance of every part's near face from the base's axis
NOMINAL_MARGIN = 0.05  # [m], clearance of NOMINAL_Q to every obstacle
APPROACH = 0.25  # [m] in front of an opening that another part must leave clear
EXTRA_PROBABILITY = 0.6  # of a second part on another side
GRID = 0.005  # [m], every drawn length is a multiple of this

TRAINING_SEED_BASE = 10_000_000
TRAINING_SET_SIZE = 1_000_000  # seeds per training set, the most scenes one set can hold
TRAINING_SETS = 1000
TRAINING_SEEDS = range(TRAINING_SEED_BASE, TRAINING_SEED_BASE + TRAINING_SETS * TRAINING_SET_SIZE)
"""Generator seeds of :func:`training_scenes`; set ``k`` uses the ``k``-th block of
:data:`TRAINING_SET_SIZE`."""

_SALT = 0x5CE7E6E7  # keeps these streams apart from other users of the same integer seeds
_ATTEMPTS = 25  # scene draws per seed
_PART_TRIES = 40  # draws of one part's parameters
_EXTRA_TRIES = 8
_MAIN_SIDES = {"cabinet": (0.6, 0.3, 0.1), "window": (0.6, 0.3, 0.1), "slot": (0.3, 0.4, 0.3)}
_EXTRA_WEIGHTS = (0.35, 0.35, 0.15, 0.15)
_LATERAL = {"front": (-0.35, 0.35), "left": (0.0, 0.6), "right": (0.0, 0.6)}  # part centre v

Point = tuple[float, float, float]
_Slab = tuple[str, Point, Point]  # name, min corner, max corner (local frame)
_Rect = tuple[float, float, float, float]  # u0, u1, v0, v1


@dataclass(frozen=True, eq=False)
class GeneratedScene:
    """A generated scene and how it was made.

    Attributes:
        seed: The generator seed.
        kind: One of :data:`KINDS`, the kind of the main part.
        scene: The boxes, named ``gen_<seed>``.
        openings: The openings of all parts.
        parts: ``(part, side)`` of each part, the main part first.
        attempt: Index of the derived draw that was kept (0 for the first).
    """

    seed: int
    kind: str
    scene: Scene
    openings: tuple[Opening, ...]
    parts: tuple[tuple[str, str], ...]
    attempt: int


@dataclass(frozen=True)
class _Hole:
    name: str
    kind: str
    lo: Point  # local frame
    hi: Point
    framed: tuple[int, ...]  # local axes: 1 = v, 2 = z


@dataclass(frozen=True)
class _Part:
    kind: str
    side: str
    slabs: tuple[_Slab, ...]
    holes: tuple[_Hole, ...] = ()


# -- geometry helpers ------------------------------------------------------------------------------
def _grid(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A random multiple of :data:`GRID` in ``[lo, hi]``."""
    k0 = math.ceil(lo / GRID - 1e-6)
    k1 = max(k0, math.floor(hi / GRID + 1e-6))
    return round(int(rng.integers(k0, k1 + 1)) * GRID, 6)


def _world(side: str, lo: Point, hi: Point) -> tuple[Point, Point]:
    """World corners of a local box of a part placed on ``side``."""
    (u0, v0, z0), (u1, v1, z1) = lo, hi
    if side == "front":
        return (u0, v0, z0), (u1, v1, z1)
    if side == "left":
        return (v0, u0, z0), (v1, u1, z1)
    return (v0, -u1, z0), (v1, -u0, z1)


_AXES = {"front": (0, 1, 2), "left": (1, 0, 2), "right": (1, 0, 2)}  # world axis of local u, v, z
_INWARD: dict[str, Point] = {"front": (1.0, 0.0, 0.0), "left": (0.0, 1.0, 0.0)}
_INWARD["right"] = (0.0, -1.0, 0.0)


def _box(name: str, lo: Point, hi: Point) -> Box:
    center = tuple(round((a + b) / 2, 6) for a, b in zip(lo, hi, strict=True))
    half = tuple(round((b - a) / 2, 6) for a, b in zip(lo, hi, strict=True))
    return Box((center[0], center[1], center[2]), (half[0], half[1], half[2]), name=name)


def reach(lo: ArrayLike, hi: ArrayLike | None = None) -> float:
    """Distance in [m] from the shoulder's segment (pan axis, torso down to up) to a point or box.

    Args:
        lo: A world point, or the min corner of a world box.
        hi: The box's max corner; None for a point.
    """
    a = np.asarray(lo, dtype=float)
    b = a if hi is None else np.asarray(hi, dtype=float)
    gap = np.maximum.reduce(
        [a - (SHOULDER_X, 0.0, SHOULDER_Z[1]), (SHOULDER_X, 0.0, SHOULDER_Z[0]) - b, np.zeros(3)]
    )
    return float(np.linalg.norm(gap))


def _reach(side: str, lo: Point, hi: Point | None = None) -> float:
    wlo, whi = _world(side, lo, lo if hi is None else hi)
    return reach(wlo, whi)


def _overlap(a: _Rect, b: _Rect, gap: float) -> bool:
    return a[0] < b[1] + gap and b[0] < a[1] + gap and a[2] < b[3] + gap and b[2] < a[3] + gap


def _table(
    name: str, rect: _Rect, top: float, thickness: float, *, leg: float, block: bool = False
) -> list[_Slab]:
    """A table top with four legs at its corners, or a solid block, in the local frame."""
    u0, u1, v0, v1 = rect
    if block:
        return [(f"{name}_block", (u0, v0, 0.0), (u1, v1, top))]
    slabs: list[_Slab] = [(f"{name}_top", (u0, v0, top - thickness), (u1, v1, top))]
    inset = 0.02
    far_u, far_v = u1 - inset - leg, v1 - inset - leg
    corners = ((u0 + inset, v0 + inset), (u0 + inset, far_v), (far_u, v0 + inset), (far_u, far_v))
    for i, (u, v) in enumerate(corners):
        slabs.append((f"{name}_leg_{i}", (u, v, 0.0), (u + leg, v + leg, top - thickness)))
    return slabs


def _clutter(
    rng: np.random.Generator,
    name: str,
    areas: Sequence[_Rect],
    z: float,
    count: int,
    max_height: float,
) -> list[_Slab]:
    """Up to ``count`` boxes standing at height ``z`` inside ``areas``, 0.03 m apart at least."""
    placed: list[_Rect] = []
    slabs: list[_Slab] = []
    usable = [a for a in areas if a[1] - a[0] >= 0.09 and a[3] - a[2] >= 0.09]
    if not usable or max_height < 0.04:
        return slabs
    for _ in range(count):
        for _ in range(10):
            u0, u1, v0, v1 = usable[int(rng.integers(len(usable)))]
            du = _grid(rng, 0.05, min(0.2, u1 - u0 - 0.04))
            dv = _grid(rng, 0.05, min(0.2, v1 - v0 - 0.04))
            u = _grid(rng, u0 + 0.02, u1 - 0.02 - du)
            v = _grid(rng, v0 + 0.02, v1 - 0.02 - dv)
            rect = (u, round(u + du, 6), v, round(v + dv, 6))
            if rect[1] > u1 or rect[3] > v1 or any(_overlap(rect, p, 0.03) for p in placed):
                continue
            height = _grid(rng, 0.04, min(0.25, max_height))
            placed.append(rect)
            slabs.append((f"{name}_{len(slabs)}", (u, v, z), (rect[1], rect[3], z + height)))
            break
    return slabs


# -- parts -----------------------------------------------------------------------------------------
def _cabinet(rng: np.random.Generator, side: str) -> _Part | None:
    for _ in range(_PART_TRIES):
        u_table = _grid(rng, 0.45, 0.65)
        t_top = _grid(rng, 0.03, 0.05)
        t = _grid(rng, 0.02, 0.04)
        bays = [_grid(rng, 0.30, 0.50) for _ in range(int(rng.integers(1, 4)))]
        if rng.random() < 0.5:
            bays = [bays[0]] * len(bays)
        levels = [_grid(rng, 0.25, 0.40) for _ in range(int(rng.integers(2, 5)))]
        depth = _grid(rng, 0.28, 0.45)
        inset = _grid(rng, 0.0, 0.12)
        bottom = bool(rng.random() < 0.5)
        width = sum(bays) + (len(bays) + 1) * t
        # Tall cabinets stand on low tables and wide ones near the middle, so that most draws
        # keep every compartment in reach.
        rise = (t if bottom else 0.0) + sum(levels) - levels[-1] / 2 + (len(levels) - 1) * t
        top = _grid(rng, 0.40, max(0.40, min(0.75, 1.50 - rise)))
        lo, hi = _LATERAL[side]
        shift = max(0.0, width / 2 - 0.25)
        centre = _grid(rng, min(lo + shift, 0.0), max(hi - shift, 0.0))
        extra = (_grid(rng, 0.05, 0.6), _grid(rng, 0.05, 0.6))
        spare = _grid(rng, 0.02, 0.2)

        uf, ub = u_table + inset, u_table + inset + depth  # front and inner back of the cabinet
        vl, vh = centre - width / 2, centre + width / 2
        z0 = top
        zb = top + (t if bottom else 0.0)
        bay_v = []  # inner v range of each bay
        v = vl + t
        for w in bays:
            bay_v.append((v, v + w))
            v += w + t
        level_z = []
        z = zb
        for h in levels:
            level_z.append((z, z + h))
            z += h + t
        z_in = level_z[-1][1]  # inside top
        holes = [
            _Hole(f"bay{i}_level{j}", "compartment", (uf, a, c), (ub, b, d), (1, 2))
            for i, (a, b) in enumerate(bay_v)
            for j, (c, d) in enumerate(level_z)
        ]
        centres = [tuple((p + q) / 2 for p, q in zip(h.lo, h.hi, strict=True)) for h in holes]
        if any(_reach(side, (c[0], c[1], c[2])) > COMPARTMENT_REACH for c in centres):
            continue

        slabs: list[_Slab] = [
            ("back", (ub, vl, z0), (ub + t, vh, z_in + t)),
            ("side_0", (uf, vl, z0), (ub + t, vl + t, z_in + t)),
            ("side_1", (uf, vh - t, z0), (ub + t, vh, z_in + t)),
            ("top", (uf, vl, z_in), (ub + t, vh, z_in + t)),
        ]
        if bottom:
            slabs.append(("bottom", (uf, vl + t, z0), (ub, vh - t, zb)))
        for i, (_, b) in enumerate(bay_v[:-1]):
            slabs.append((f"divider_{i}", (uf, b, zb), (ub, b + t, z_in)))
        for j, (_, d) in enumerate(level_z[:-1]):
            slabs.append((f"shelf_{j}", (uf, vl + t, d), (ub, vh - t, d + t)))
        rect = (u_table, ub + t + spare, vl - extra[0], vh + extra[1])
        slabs += _table("table", rect, top, t_top, leg=_grid(rng, 0.04, 0.06))
        beside = [(rect[0], rect[1], rect[2], vl), (rect[0], rect[1], vh, rect[3])]
        slabs += _clutter(rng, "clutter", beside, top, int(rng.integers(0, 4)), 0.25)
        return _Part("cabinet", side, tuple(slabs), tuple(holes))
    return None


def _window(rng: np.random.Generator, side: str) -> _Part | None:
    for _ in range(_PART_TRIES):
        u = _grid(rng, 0.50, 0.80)
        t = _grid(rng, 0.02, 0.05)
        count = 1 + int(rng.random() < 0.5)
        sizes = [
            (_grid(rng, 0.25, 0.50), _grid(rng, 0.25, 0.45), _grid(rng, 0.60, 1.05))
            for _ in range(count)
        ]
        gap = _grid(rng, 0.10, 0.40)  # wall between two windows
        span = sum(w for w, _, _ in sizes) + (count - 1) * gap
        lo, hi = _LATERAL[side]
        shift = max(0.0, span / 2 - 0.25)
        v = _grid(rng, min(lo + shift, 0.0), max(hi - shift, 0.0)) - span / 2
        windows = []  # v0, v1, z0, z1
        for w, h, b in sizes:
            windows.append((v, v + w, b, b + h))
            v += w + gap
        margins = (_grid(rng, 0.2, 0.7), _grid(rng, 0.2, 0.7))
        height = max(win[3] for win in windows) + _grid(rng, 0.1, 0.5)
        back = bool(rng.random() < 0.65)
        holes = [
            _Hole(f"window_{i}", "window", (u, v0, z0), (u + t, v1, z1), (1, 2))
            for i, (v0, v1, z0, z1) in enumerate(windows)
        ]
        mids = [(u + t / 2, (v0 + v1) / 2, (z0 + z1) / 2) for v0, v1, z0, z1 in windows]
        if any(_reach(side, m) > WINDOW_REACH for m in mids):
            continue

        vl, vh = windows[0][0] - margins[0], windows[-1][1] + margins[1]
        edges = [vl, *(e for win in windows for e in win[:2]), vh]
        slabs: list[_Slab] = []
        for i in range(len(edges) - 1):
            a, c = edges[i], edges[i + 1]
            if i % 2 == 0:  # wall between windows, floor to top
                slabs.append((f"wall_{len(slabs)}", (u, a, 0.0), (u + t, c, height)))
            else:
                _, _, z0, z1 = windows[i // 2]
                slabs.append((f"wall_{len(slabs)}", (u, a, 0.0), (u + t, c, z0)))
                slabs.append((f"wall_{len(slabs)}", (u, a, z1), (u + t, c, height)))
        if back:
            sill = min(win[2] for win in windows)
            top = max(0.35, sill - _grid(rng, 0.08, 0.30))
            u0 = u + t + _grid(rng, 0.0, 0.1)
            u1 = u0 + _grid(rng, 0.40, 0.70)
            v0 = max(vl, windows[0][0] - _grid(rng, 0.0, 0.3))
            v1 = min(vh, windows[-1][1] + _grid(rng, 0.0, 0.3))
            block = bool(rng.random() < 0.5)
            thickness = _grid(rng, 0.03, 0.05)
            table = (u0, u1, v0, v1)
            slabs += _table("back_table", table, top, thickness, leg=0.05, block=block)
            items = int(rng.integers(0, 4))
            slabs += _clutter(rng, "clutter", [table], top, items, sill - top - 0.03)
        return _Part("window", side, tuple(slabs), tuple(holes))
    return None


def _slot(rng: np.random.Generator, side: str) -> _Part | None:
    for _ in range(_PART_TRIES):
        u = _grid(rng, 0.40, 0.60)
        depth = _grid(rng, 0.45, 0.75)
        top = _grid(rng, 0.60, 0.80)
        t_top = _grid(rng, 0.03, 0.05)
        apron_h, apron_t = _grid(rng, 0.05, 0.12), _grid(rng, 0.02, 0.04)
        rail_t = _grid(rng, apron_t, 0.06)
        under = round(top - t_top - apron_h, 6)  # bottom of the apron
        slot = _grid(rng, 0.25, min(0.45, under - 0.10))
        rail_h = round(under - slot, 6)
        length = _grid(rng, 0.70, 1.30)
        centre = _grid(rng, *_LATERAL[side])
        panels = bool(rng.random() < 0.5)
        panel_t = _grid(rng, 0.03, 0.05) if panels else 0.0
        back_t = _grid(rng, 0.05, 0.15) if rng.random() < 0.5 else 0.0

        v0, v1 = centre - length / 2, centre + length / 2
        vi0, vi1 = v0 + panel_t, v1 - panel_t
        hole = _Hole(
            "slot",
            "slot",
            (u, vi0, rail_h),
            (u + min(apron_t, rail_t), vi1, under),
            (1, 2) if panels else (2,),
        )
        if _reach(side, hole.lo, hole.hi) > SLOT_REACH:
            continue
        slabs: list[_Slab] = [
            ("top", (u, v0, top - t_top), (u + depth, v1, top)),
            ("apron", (u, vi0, under), (u + apron_t, vi1, top - t_top)),
            ("rail", (u, vi0, 0.0), (u + rail_t, vi1, rail_h)),
        ]
        if panels:
            slabs.append(("panel_0", (u, v0, 0.0), (u + depth, vi0, top - t_top)))
            slabs.append(("panel_1", (u, vi1, 0.0), (u + depth, v1, top - t_top)))
        if back_t > 0:
            slabs.append(("back", (u + depth - back_t, vi0, 0.0), (u + depth, vi1, top - t_top)))
        else:
            leg = 0.05
            for i, v in enumerate((vi0, vi1 - leg)):
                lo = (u + depth - leg - 0.02, v, 0.0)
                slabs.append((f"leg_{i}", lo, (u + depth - 0.02, v + leg, top - t_top)))
        area = (u, u + depth, v0, v1)
        slabs += _clutter(rng, "clutter", [area], top, int(rng.integers(0, 3)), 0.25)
        return _Part("slot", side, tuple(slabs), (hole,))
    return None


def _plain_table(rng: np.random.Generator, side: str) -> _Part | None:
    for _ in range(_PART_TRIES):
        u = _grid(rng, 0.45, 0.70)
        depth, width = _grid(rng, 0.40, 0.80), _grid(rng, 0.60, 1.40)
        top, thickness = _grid(rng, 0.40, 0.80), _grid(rng, 0.03, 0.05)
        centre = _grid(rng, *_LATERAL[side])
        rect = (u, u + depth, centre - width / 2, centre + width / 2)
        if _reach(side, (rect[0], rect[2], top), (rect[1], rect[3], top)) > 0.8:
            continue
        slabs = _table("table", rect, top, thickness, leg=_grid(rng, 0.04, 0.06))
        slabs += _clutter(rng, "clutter", [rect], top, int(rng.integers(1, 5)), 0.25)
        return _Part("table", side, tuple(slabs))
    return None


_BUILDERS: dict[str, Callable[[np.random.Generator, str], _Part | None]] = {
    "cabinet": _cabinet,
    "window": _window,
    "slot": _slot,
    "table": _plain_table,
}


# -- assembly --------------------------------------------------------------------------------------
def _boxes(parts: Sequence[_Part]) -> tuple[Box, ...]:
    return tuple(
        _box(f"{p.side}_{p.kind}_{name}", *_world(p.side, lo, hi))
        for p in parts
        for name, lo, hi in p.slabs
    )


def _opening(part: _Part, hole: _Hole) -> Opening:
    lo, hi = _world(part.side, hole.lo, hole.hi)
    box = _box("", lo, hi)
    axes = _AXES[part.side]
    return Opening(
        f"{part.side}_{part.kind}_{hole.name}",
        hole.kind,
        box.center,
        box.half_size,
        _INWARD[part.side],
        tuple(sorted(axes[a] for a in hole.framed)),
    )


def _footprint(part: _Part) -> _Rect:
    """World ``(xmin, xmax, ymin, ymax)`` of a part and of the approaches to its openings."""
    boxes = [(lo, hi) for _, lo, hi in part.slabs]
    boxes += [((h.lo[0] - APPROACH, h.lo[1], h.lo[2]), h.hi) for h in part.holes]
    corners = [_world(part.side, lo, hi) for lo, hi in boxes]
    return (
        min(c[0][0] for c in corners),
        max(c[1][0] for c in corners),
        min(c[0][1] for c in corners),
        max(c[1][1] for c in corners),
    )


def _nominal_free(robot: Fetch, name: str, parts: Sequence[_Part]) -> bool:
    scene = Scene(name, _boxes(parts), BOUNDS, enclose=False)
    return CollisionChecker(build_world(robot, scene), margin=NOMINAL_MARGIN).is_free(NOMINAL_Q)


def base_gap(box: Box) -> float:
    """Horizontal distance in [m] from the base's axis (the origin) to an unrotated box."""
    (cx, cy, _), (hx, hy, _) = box.center, box.half_size
    return math.hypot(max(abs(cx) - hx, 0.0), max(abs(cy) - hy, 0.0))


@cache
def _fixed_digests() -> frozenset[str]:
    return frozenset(fixed_scene(n).sha256() for n in scene_names())


def _attempt(seed: int, kind: str, attempt: int, robot: Fetch) -> GeneratedScene | None:
    rng = np.random.default_rng(np.random.SeedSequence([_SALT, seed, attempt + 1]))
    name = f"gen_{seed}"
    parts: list[_Part] = []
    for _ in range(_PART_TRIES):
        side = SIDES[int(rng.choice(len(SIDES), p=_MAIN_SIDES[kind]))]
        part = _BUILDERS[kind](rng, side)
        if part is not None and _nominal_free(robot, name, [part]):
            parts.append(part)
            break
    if not parts:
        return None
    if rng.random() < EXTRA_PROBABILITY:
        for _ in range(_EXTRA_TRIES):
            side = str(rng.choice([s for s in SIDES if s != parts[0].side]))
            extra = EXTRA_PARTS[int(rng.choice(len(EXTRA_PARTS), p=_EXTRA_WEIGHTS))]
            part = _BUILDERS[extra](rng, side)
            if part is None or _overlap(_footprint(part), _footprint(parts[0]), 0.05):
                continue
            if _nominal_free(robot, name, [*parts, part]):
                parts.append(part)
                break
    boxes = _boxes(parts)
    scene = Scene(name, boxes, BOUNDS, enclose=False)
    if (
        any(base_gap(b) < BASE_CLEARANCE - 1e-9 for b in boxes)
        or len({b.name for b in boxes}) != len(boxes)
        or scene.sha256() in _fixed_digests()
    ):
        return None
    openings = tuple(_opening(p, h) for p in parts for h in p.holes)
    return GeneratedScene(
        seed, kind, scene, openings, tuple((p.kind, p.side) for p in parts), attempt
    )


def _check_seed(seed: object, what: str = "seed") -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise MapError(f"{what} must be a non-negative integer, got {seed!r}")
    return int(seed)


def scene_kind(seed: int) -> str:
    """The kind :func:`generate` draws for ``seed`` when no kind is given."""
    rng = np.random.default_rng(np.random.SeedSequence([_SALT, _check_seed(seed), 0]))
    return KINDS[int(rng.integers(len(KINDS)))]


def generate(seed: int, *, kind: str | None = None) -> GeneratedScene:
    """A random scene for the Fetch arm with its openings, the same for the same arguments.

    ``generate(s)`` equals ``generate(s, kind=scene_kind(s))``.

    Args:
        seed: Non-negative integer seed.
        kind: One of :data:`KINDS` (any case); drawn from the seed if None.

    Returns:
        A scene that keeps the base clear and leaves :data:`NOMINAL_Q` free with
        :data:`NOMINAL_MARGIN` of clearance.

    Raises:
        MapError: for a bad seed, or if no valid scene was found (not seen in practice).
        UnknownNameError: for an unknown kind.
    """
    seed = _check_seed(seed)
    if kind is None:
        kind = scene_kind(seed)
    elif not isinstance(kind, str) or kind.lower() not in KINDS:
        raise UnknownNameError("generated scene kind", kind, KINDS)
    robot = Fetch()
    for attempt in range(_ATTEMPTS):
        result = _attempt(seed, kind.lower(), attempt, robot)
        if result is not None:
            return result
    raise MapError(f"no valid {kind} scene found for seed {seed} in {_ATTEMPTS} attempts")


def generate_scene(seed: int, *, kind: str | None = None) -> Scene:
    """The scene of :func:`generate`, named ``gen_<seed>``."""
    return generate(seed, kind=kind).scene


def training_seeds(n: int, *, seed: int = 0) -> list[int]:
    """The generator seeds of training set ``seed``: ``n`` consecutive ones in its block.

    Raises:
        MapError: if ``n`` is not in ``[1, TRAINING_SET_SIZE]`` or ``seed`` not in
            ``[0, TRAINING_SETS)``.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= TRAINING_SET_SIZE:
        raise MapError(f"n must be an integer in [1, {TRAINING_SET_SIZE}], got {n!r}")
    if _check_seed(seed, "the training-set seed") >= TRAINING_SETS:
        raise MapError(f"the training-set seed must be below {TRAINING_SETS}, got {seed}")
    start = TRAINING_SEED_BASE + int(seed) * TRAINING_SET_SIZE
    return list(range(start, start + n))


def training_scenes(n: int, *, seed: int = 0) -> list[Scene]:
    """``n`` generated training scenes of training set ``seed``, named ``gen_<generator seed>``.

    The generator seeds are :func:`training_seeds` (inside :data:`TRAINING_SEEDS`, apart from
    the seeds below ``TRAINING_SEED_BASE`` that validation and test scenes use).
    """
    return [generate_scene(s) for s in training_seeds(n, seed=seed)]


def free_fraction(scene: Scene, *, n: int = 200, seed: int = 0, margin: float = 0.0) -> float:
    """Fraction of ``n`` uniform random Fetch configurations that are collision-free in ``scene``.

    A cheap measure of how much of the workspace a scene leaves free (0.835 with no obstacles at
    the defaults, where self-collisions are the rest). Deterministic for ``seed``.

    Raises:
        MapError: if ``n`` is not a positive integer or ``seed`` is negative.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise MapError(f"n must be a positive integer, got {n!r}")
    robot = Fetch()
    qs = np.random.default_rng(_check_seed(seed)).uniform(robot.lower, robot.upper, (n, robot.dim))
    checker = CollisionChecker(build_world(robot, scene), margin=margin)
    return float(checker.free_mask(qs).mean())
