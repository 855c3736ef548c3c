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
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import MapError, UnknownNameError
from sharp_mj.core.world import Box, Scene, build_world
from sharp_mj.environments.scene_parts import (
    AXES,
    BUILDERS,
    INWARD,
    PART_TRIES,
    Hole,
    Part,
    Rect,
    make_box,
    overlap,
    to_world,
)
from sharp_mj.environments.scenes import BOUNDS, Opening, scene_names
from sharp_mj.environments.scenes import scene as fixed_scene
from sharp_mj.robots_xml.fetch import NOMINAL_Q, Fetch

KINDS: tuple[str, ...] = ("cabinet", "window", "slot")
SIDES: tuple[str, ...] = ("front", "left", "right")
EXTRA_PARTS: tuple[str, ...] = ("slot", "table", "cabinet", "window")

BASE_CLEARANCE = 0.4  # [m], least distance of every part's near face from the base's axis
NOMINAL_MARGIN = 0.05  # [m], clearance of NOMINAL_Q to every obstacle
APPROACH = 0.25  # [m] in front of an opening that another part must leave clear
EXTRA_PROBABILITY = 0.6  # of a second part on another side

TRAINING_SEED_BASE = 10_000_000
TRAINING_SET_SIZE = 1_000_000  # seeds per training set, the most scenes one set can hold
TRAINING_SETS = 1000
TRAINING_SEEDS = range(TRAINING_SEED_BASE, TRAINING_SEED_BASE + TRAINING_SETS * TRAINING_SET_SIZE)
"""Generator seeds of :func:`training_scenes`; set ``k`` uses the ``k``-th block of
:data:`TRAINING_SET_SIZE`."""

_SALT = 0x5CE7E6E7  # keeps these streams apart from other users of the same integer seeds
_ATTEMPTS = 25  # scene draws per seed
_EXTRA_TRIES = 8
_MAIN_SIDES = {"cabinet": (0.6, 0.3, 0.1), "window": (0.6, 0.3, 0.1), "slot": (0.3, 0.4, 0.3)}
_EXTRA_WEIGHTS = (0.35, 0.35, 0.15, 0.15)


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


# -- assembly --------------------------------------------------------------------------------------
def _boxes(parts: Sequence[Part]) -> tuple[Box, ...]:
    return tuple(
        make_box(f"{p.side}_{p.kind}_{name}", *to_world(p.side, lo, hi))
        for p in parts
        for name, lo, hi in p.slabs
    )


def _opening(part: Part, hole: Hole) -> Opening:
    lo, hi = to_world(part.side, hole.lo, hole.hi)
    box = make_box("", lo, hi)
    axes = AXES[part.side]
    return Opening(
        f"{part.side}_{part.kind}_{hole.name}",
        hole.kind,
        box.center,
        box.half_size,
        INWARD[part.side],
        tuple(sorted(axes[a] for a in hole.framed)),
    )


def _footprint(part: Part) -> Rect:
    """World ``(xmin, xmax, ymin, ymax)`` of a part and of the approaches to its openings."""
    boxes = [(lo, hi) for _, lo, hi in part.slabs]
    boxes += [((h.lo[0] - APPROACH, h.lo[1], h.lo[2]), h.hi) for h in part.holes]
    corners = [to_world(part.side, lo, hi) for lo, hi in boxes]
    return (
        min(c[0][0] for c in corners),
        max(c[1][0] for c in corners),
        min(c[0][1] for c in corners),
        max(c[1][1] for c in corners),
    )


def _nominal_free(robot: Fetch, name: str, parts: Sequence[Part]) -> bool:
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
    parts: list[Part] = []
    for _ in range(PART_TRIES):
        side = SIDES[int(rng.choice(len(SIDES), p=_MAIN_SIDES[kind]))]
        part = BUILDERS[kind](rng, side)
        if part is not None and _nominal_free(robot, name, [part]):
            parts.append(part)
            break
    if not parts:
        return None
    if rng.random() < EXTRA_PROBABILITY:
        for _ in range(_EXTRA_TRIES):
            side = str(rng.choice([s for s in SIDES if s != parts[0].side]))
            extra = EXTRA_PARTS[int(rng.choice(len(EXTRA_PARTS), p=_EXTRA_WEIGHTS))]
            part = BUILDERS[extra](rng, side)
            if part is None or overlap(_footprint(part), _footprint(parts[0]), 0.05):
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
