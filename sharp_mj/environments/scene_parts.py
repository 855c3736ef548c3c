"""The pieces of a generated manipulation scene: cabinets, windows, slots and tables, drawn in
a part's local frame and placed on a side of the robot (:mod:`sharp_mj.environments.scenegen`
assembles them into scenes).

Every drawn length is a multiple of :data:`GRID`, and every part stays within the arm's reach of
its shoulder, so that its openings are bottlenecks the arm can pass.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sharp_mj.core.world import Box

SHOULDER_X = 0.03265  # [m], x of the shoulder-pan axis (torso joint x + pan offset)
SHOULDER_Z = (0.72601, 1.11216)  # [m], shoulder-pan height with the torso down and up
REACH = 1.125  # [m], pan axis to fingertips with the arm straight
COMPARTMENT_REACH = 0.9  # [m], most distance from the shoulder to a compartment's centre
WINDOW_REACH = 0.8  # [m], to a window's centre (the arm reaches 0.3 m or more beyond it)
SLOT_REACH = 0.75  # [m], to the nearest point of a slot
OPENING_SIZES = (0.25, 0.5)  # [m], range of the narrow sides of windows, compartments and slots
GRID = 0.005  # [m], every drawn length is a multiple of this
PART_TRIES = 40  # draws of one part's parameters
LATERAL = {"front": (-0.35, 0.35), "left": (0.0, 0.6), "right": (0.0, 0.6)}  # part centre v

Point = tuple[float, float, float]
Slab = tuple[str, Point, Point]  # name, min corner, max corner (local frame)
Rect = tuple[float, float, float, float]  # u0, u1, v0, v1


@dataclass(frozen=True)
class Hole:
    """An opening in a part, in the part's local frame."""

    name: str
    kind: str
    lo: Point  # local frame
    hi: Point
    framed: tuple[int, ...]  # local axes: 1 = v, 2 = z


@dataclass(frozen=True)
class Part:
    """One piece of furniture: its slabs and the openings they frame."""

    kind: str
    side: str
    slabs: tuple[Slab, ...]
    holes: tuple[Hole, ...] = ()


# -- geometry helpers ------------------------------------------------------------------------------
def _grid(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A random multiple of :data:`GRID` in ``[lo, hi]``."""
    k0 = math.ceil(lo / GRID - 1e-6)
    k1 = max(k0, math.floor(hi / GRID + 1e-6))
    return round(int(rng.integers(k0, k1 + 1)) * GRID, 6)


def to_world(side: str, lo: Point, hi: Point) -> tuple[Point, Point]:
    """World corners of a local box of a part placed on ``side``."""
    (u0, v0, z0), (u1, v1, z1) = lo, hi
    if side == "front":
        return (u0, v0, z0), (u1, v1, z1)
    if side == "left":
        return (v0, u0, z0), (v1, u1, z1)
    return (v0, -u1, z0), (v1, -u0, z1)


AXES = {"front": (0, 1, 2), "left": (1, 0, 2), "right": (1, 0, 2)}  # world axis of local u, v, z
INWARD: dict[str, Point] = {"front": (1.0, 0.0, 0.0), "left": (0.0, 1.0, 0.0)}
INWARD["right"] = (0.0, -1.0, 0.0)


def make_box(name: str, lo: Point, hi: Point) -> Box:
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
    wlo, whi = to_world(side, lo, lo if hi is None else hi)
    return reach(wlo, whi)


def overlap(a: Rect, b: Rect, gap: float) -> bool:
    return a[0] < b[1] + gap and b[0] < a[1] + gap and a[2] < b[3] + gap and b[2] < a[3] + gap


def _table(
    name: str, rect: Rect, top: float, thickness: float, *, leg: float, block: bool = False
) -> list[Slab]:
    """A table top with four legs at its corners, or a solid block, in the local frame."""
    u0, u1, v0, v1 = rect
    if block:
        return [(f"{name}_block", (u0, v0, 0.0), (u1, v1, top))]
    slabs: list[Slab] = [(f"{name}_top", (u0, v0, top - thickness), (u1, v1, top))]
    inset = 0.02
    far_u, far_v = u1 - inset - leg, v1 - inset - leg
    corners = ((u0 + inset, v0 + inset), (u0 + inset, far_v), (far_u, v0 + inset), (far_u, far_v))
    for i, (u, v) in enumerate(corners):
        slabs.append((f"{name}_leg_{i}", (u, v, 0.0), (u + leg, v + leg, top - thickness)))
    return slabs


def _clutter(
    rng: np.random.Generator,
    name: str,
    areas: Sequence[Rect],
    z: float,
    count: int,
    max_height: float,
) -> list[Slab]:
    """Up to ``count`` boxes standing at height ``z`` inside ``areas``, 0.03 m apart at least."""
    placed: list[Rect] = []
    slabs: list[Slab] = []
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
            if rect[1] > u1 or rect[3] > v1 or any(overlap(rect, p, 0.03) for p in placed):
                continue
            height = _grid(rng, 0.04, min(0.25, max_height))
            placed.append(rect)
            slabs.append((f"{name}_{len(slabs)}", (u, v, z), (rect[1], rect[3], z + height)))
            break
    return slabs


# -- parts -----------------------------------------------------------------------------------------
def _cabinet(rng: np.random.Generator, side: str) -> Part | None:
    for _ in range(PART_TRIES):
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
        lo, hi = LATERAL[side]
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
            Hole(f"bay{i}_level{j}", "compartment", (uf, a, c), (ub, b, d), (1, 2))
            for i, (a, b) in enumerate(bay_v)
            for j, (c, d) in enumerate(level_z)
        ]
        centres = [tuple((p + q) / 2 for p, q in zip(h.lo, h.hi, strict=True)) for h in holes]
        if any(_reach(side, (c[0], c[1], c[2])) > COMPARTMENT_REACH for c in centres):
            continue

        slabs: list[Slab] = [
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
        return Part("cabinet", side, tuple(slabs), tuple(holes))
    return None


def _window(rng: np.random.Generator, side: str) -> Part | None:
    for _ in range(PART_TRIES):
        u = _grid(rng, 0.50, 0.80)
        t = _grid(rng, 0.02, 0.05)
        count = 1 + int(rng.random() < 0.5)
        sizes = [
            (_grid(rng, 0.25, 0.50), _grid(rng, 0.25, 0.45), _grid(rng, 0.60, 1.05))
            for _ in range(count)
        ]
        gap = _grid(rng, 0.10, 0.40)  # wall between two windows
        span = sum(w for w, _, _ in sizes) + (count - 1) * gap
        lo, hi = LATERAL[side]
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
            Hole(f"window_{i}", "window", (u, v0, z0), (u + t, v1, z1), (1, 2))
            for i, (v0, v1, z0, z1) in enumerate(windows)
        ]
        mids = [(u + t / 2, (v0 + v1) / 2, (z0 + z1) / 2) for v0, v1, z0, z1 in windows]
        if any(_reach(side, m) > WINDOW_REACH for m in mids):
            continue

        vl, vh = windows[0][0] - margins[0], windows[-1][1] + margins[1]
        edges = [vl, *(e for win in windows for e in win[:2]), vh]
        slabs: list[Slab] = []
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
        return Part("window", side, tuple(slabs), tuple(holes))
    return None


def _slot(rng: np.random.Generator, side: str) -> Part | None:
    for _ in range(PART_TRIES):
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
        centre = _grid(rng, *LATERAL[side])
        panels = bool(rng.random() < 0.5)
        panel_t = _grid(rng, 0.03, 0.05) if panels else 0.0
        back_t = _grid(rng, 0.05, 0.15) if rng.random() < 0.5 else 0.0

        v0, v1 = centre - length / 2, centre + length / 2
        vi0, vi1 = v0 + panel_t, v1 - panel_t
        hole = Hole(
            "slot",
            "slot",
            (u, vi0, rail_h),
            (u + min(apron_t, rail_t), vi1, under),
            (1, 2) if panels else (2,),
        )
        if _reach(side, hole.lo, hole.hi) > SLOT_REACH:
            continue
        slabs: list[Slab] = [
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
        return Part("slot", side, tuple(slabs), (hole,))
    return None


def _plain_table(rng: np.random.Generator, side: str) -> Part | None:
    for _ in range(PART_TRIES):
        u = _grid(rng, 0.45, 0.70)
        depth, width = _grid(rng, 0.40, 0.80), _grid(rng, 0.60, 1.40)
        top, thickness = _grid(rng, 0.40, 0.80), _grid(rng, 0.03, 0.05)
        centre = _grid(rng, *LATERAL[side])
        rect = (u, u + depth, centre - width / 2, centre + width / 2)
        if _reach(side, (rect[0], rect[2], top), (rect[1], rect[3], top)) > 0.8:
            continue
        slabs = _table("table", rect, top, thickness, leg=_grid(rng, 0.04, 0.06))
        slabs += _clutter(rng, "clutter", [rect], top, int(rng.integers(1, 5)), 0.25)
        return Part("table", side, tuple(slabs))
    return None


BUILDERS: dict[str, Callable[[np.random.Generator, str], Part | None]] = {
    "cabinet": _cabinet,
    "window": _window,
    "slot": _slot,
    "table": _plain_table,
}
