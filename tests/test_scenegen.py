"""The seeded training-scene generator of the Fetch arm (cabinets, windows, slots)."""

from __future__ import annotations

import copy
from functools import cache

import mujoco
import numpy as np
import pytest

from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.exceptions import MapError, UnknownNameError
from sharp_mj.core.world import Box, Scene, World, build_world
from sharp_mj.environments import scene_parts, scenegen, scenes
from sharp_mj.environments.scenegen import GeneratedScene, Opening
from sharp_mj.robots_xml.fetch import NOMINAL_Q, Fetch

SEEDS = tuple(range(30))
EPS = 0.005  # [m], how far past an opening's edge a probe of its frame lies (boards >= 0.02 m)
REACH_OF = {
    "compartment": scene_parts.COMPARTMENT_REACH,
    "window": scene_parts.WINDOW_REACH,
    "slot": scene_parts.SLOT_REACH,
}


@cache
def generated(seed: int, kind: str | None = None) -> GeneratedScene:
    return scenegen.generate(seed, kind=kind)


@cache
def world_of(seed: int, kind: str | None = None) -> World:
    return build_world(Fetch(), generated(seed, kind).scene)


def all_generated() -> list[GeneratedScene]:
    """The scenes of :data:`SEEDS` plus one of each kind for three more seeds."""
    extra = [generated(s, k) for s in (100, 101, 102) for k in scenegen.KINDS]
    return [generated(s) for s in SEEDS] + extra


def _ids() -> list[str]:
    return [f"{s}" for s in SEEDS] + [f"{s}-{k}" for s in (100, 101, 102) for k in scenegen.KINDS]


CASES = [(s, None) for s in SEEDS] + [(s, k) for s in (100, 101, 102) for k in scenegen.KINDS]


def _inside(box: Box, point: np.ndarray) -> bool:
    c, h = np.asarray(box.center), np.asarray(box.half_size)
    return bool(np.all(np.abs(point - c) < h))


def _occupied(scene: Scene, point: np.ndarray) -> bool:
    return any(_inside(b, point) for b in scene.boxes)


def _overlap_volume(box: Box, center: np.ndarray, half: np.ndarray) -> float:
    c, h = np.asarray(box.center), np.asarray(box.half_size)
    sides = np.minimum(c + h, center + half) - np.maximum(c - h, center - half)
    return float(np.prod(np.clip(sides, 0.0, None)))


# -- determinism, variety, names -------------------------------------------------------------------
def test_same_seed_same_scene() -> None:
    for seed in (0, 7, 123456):
        a, b = scenegen.generate_scene(seed), scenegen.generate_scene(seed)
        assert a.sha256() == b.sha256() and a.name == b.name == f"gen_{seed}"
        assert [x.name for x in a.boxes] == [x.name for x in b.boxes]


def test_default_kind_is_the_seeds_kind() -> None:
    for seed in (3, 4, 5):
        kind = scenegen.scene_kind(seed)
        assert generated(seed).kind == kind
        assert generated(seed).scene.sha256() == generated(seed, kind).scene.sha256()
        assert scenegen.generate_scene(seed, kind=kind.upper()).sha256() == (
            generated(seed).scene.sha256()
        )


def test_seeds_give_varied_scenes() -> None:
    got = [generated(s) for s in range(10)]
    assert len({g.scene.sha256() for g in got}) == 10
    assert len({g.kind for g in got}) >= 2
    assert len({g.parts[0][1] for g in got}) >= 2  # placed on more than one side
    assert len({len(g.scene.boxes) for g in got}) >= 3


def test_each_kind_has_its_main_part_and_openings() -> None:
    for seed in (100, 101, 102):
        for kind in scenegen.KINDS:
            g = generated(seed, kind)
            assert g.kind == kind and g.parts[0][0] == kind
            side = g.parts[0][1]
            assert side in scenegen.SIDES
            own = [o for o in g.openings if o.name.startswith(f"{side}_{kind}_")]
            expected = {"cabinet": "compartment", "window": "window", "slot": "slot"}[kind]
            assert own and all(o.kind == expected for o in own)
            lo, hi = {"cabinet": (2, 12), "window": (1, 2), "slot": (1, 1)}[kind]
            assert lo <= len(own) <= hi, (kind, len(own))


def test_never_equal_to_m1_or_m2() -> None:
    fixed = {scenes.scene(n).sha256() for n in scenes.scene_names()}
    assert not fixed & {g.scene.sha256() for g in all_generated()}


@pytest.mark.parametrize(("seed", "kind"), CASES, ids=_ids())
def test_scene_is_valid(seed: int, kind: str | None) -> None:
    """Base clear, unique names, fixed bounds, compiles, NOMINAL_Q free with margin."""
    g = generated(seed, kind)
    scene = g.scene
    assert scene.bounds == scenes.BOUNDS and not scene.enclose
    assert len({b.name for b in scene.boxes}) == len(scene.boxes)
    assert len({o.name for o in g.openings}) == len(g.openings)
    for box in scene.boxes:
        assert box.yaw == 0.0 and min(box.half_size) > 0.0, box.name
        assert scenegen.base_gap(box) > 0.35, box.name  # base radius 0.285 m
        assert box.center[2] - box.half_size[2] >= -1e-9, box.name  # nothing under the floor
    world = world_of(seed, kind)
    assert len(world.obstacle_geoms) == len(scene.boxes)
    assert CollisionChecker(world, margin=0.05).is_free(NOMINAL_Q)


# -- openings --------------------------------------------------------------------------------------
def _check_opening_geometry(scene: Scene, opening: Opening) -> None:
    center, half = np.asarray(opening.center), np.asarray(opening.half_size)
    assert not _occupied(scene, center), opening.name
    assert all(_overlap_volume(b, center, half) < 1e-12 for b in scene.boxes), opening.name
    assert opening.framed and 2 in opening.framed
    for axis in opening.framed:
        for sign in (-1.0, 1.0):
            probe = center.copy()
            probe[axis] += sign * (half[axis] + EPS)
            assert _occupied(scene, probe), (opening.name, axis, sign)
    narrow = sorted(2 * half[a] for a in opening.framed)
    low, high = scene_parts.OPENING_SIZES
    assert narrow[0] >= low - 1e-9, (opening.name, narrow)
    if opening.kind == "slot":  # long along the table; its height is the narrow side
        assert low - 1e-9 <= 2 * half[2] <= high + 1e-9, (opening.name, half)
    else:
        assert all(low - 1e-9 <= s <= high + 1e-9 for s in narrow), (opening.name, narrow)
    lo, hi = center - half, center + half
    assert scene_parts.reach(lo, hi) <= REACH_OF[opening.kind]
    if opening.kind != "slot":
        assert scene_parts.reach(center) <= REACH_OF[opening.kind] + 1e-9


def _ray(world: World, model: mujoco.MjModel, start: np.ndarray, direction: np.ndarray) -> float:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    geom = np.array([-1], dtype=np.int32)
    groups = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    dist = mujoco.mj_ray(model, data, start, direction, groups, 1, -1, geom)
    assert dist < 0 or int(geom[0]) in set(world.obstacle_geoms.tolist())
    return float(dist)


def _obstacles_only(world: World) -> mujoco.MjModel:
    model = copy.deepcopy(world.model)
    keep = set(world.obstacle_geoms.tolist())
    for g in range(model.ngeom):
        if g not in keep:
            model.geom_group[g] = 5  # robot and floor out of the rays' groups
    return model


def _check_opening_rays(world: World, opening: Opening) -> None:
    """A ray along the opening's axis passes its free box; rays just past its frame hit."""
    model = _obstacles_only(world)
    center, half = np.asarray(opening.center), np.asarray(opening.half_size)
    inward = np.asarray(opening.inward)
    axis = int(np.argmax(np.abs(inward)))
    back = 0.2
    start = center - inward * (half[axis] + back)
    dist = _ray(world, model, start, inward)
    assert dist < 0 or dist >= back + 2 * half[axis] - 1e-6, (opening.name, dist)
    for a in opening.framed:
        for sign in (-1.0, 1.0):
            probe = start.copy()
            probe[a] += sign * (half[a] + EPS)
            hit = _ray(world, model, probe, inward)
            assert 0 <= hit <= back + 1e-6, (opening.name, a, sign, hit)


@pytest.mark.parametrize(("seed", "kind"), CASES, ids=_ids())
def test_openings_are_open_and_framed(seed: int, kind: str | None) -> None:
    g = generated(seed, kind)
    for opening in g.openings:
        _check_opening_geometry(g.scene, opening)
        _check_opening_rays(world_of(seed, kind), opening)


def test_a_window_is_a_hole_in_a_wall() -> None:
    g = generated(101, "window")
    window = next(o for o in g.openings if o.kind == "window")
    assert window.framed == (0, 2) or window.framed == (1, 2)
    center = np.asarray(window.center)
    assert not _occupied(g.scene, center)
    lateral = window.framed[0]
    for offset in (-1.0, 1.0):
        for axis in (lateral, 2):
            probe = center.copy()
            probe[axis] += offset * (window.half_size[axis] + 0.05)
            wall = [b for b in g.scene.boxes if _inside(b, probe)]
            assert wall and all("_wall_" in b.name for b in wall)


# -- training sets and seeds -----------------------------------------------------------------------
def test_training_scenes_use_their_own_seed_block() -> None:
    seeds = scenegen.training_seeds(3, seed=2)
    assert seeds == [
        scenegen.TRAINING_SEED_BASE + 2 * scenegen.TRAINING_SET_SIZE + i for i in (0, 1, 2)
    ]
    assert all(s in scenegen.TRAINING_SEEDS for s in seeds)
    assert scenegen.TRAINING_SEEDS.start == scenegen.TRAINING_SEED_BASE > max(SEEDS)
    assert not set(scenegen.training_seeds(5, seed=0)) & set(scenegen.training_seeds(5, seed=1))
    train = scenegen.training_scenes(3, seed=2)
    assert [s.name for s in train] == [f"gen_{s}" for s in seeds]
    assert [s.sha256() for s in train] == [scenegen.generate_scene(s).sha256() for s in seeds]


@pytest.mark.parametrize(
    ("n", "seed"), [(0, 0), (-1, 0), (True, 0), (1, -1), (1, scenegen.TRAINING_SETS), (2.0, 0)]
)
def test_training_scenes_reject_bad_arguments(n: object, seed: object) -> None:
    with pytest.raises(MapError):
        scenegen.training_scenes(n, seed=seed)  # type: ignore[arg-type]


def test_unknown_kind_lists_the_kinds() -> None:
    with pytest.raises(UnknownNameError, match="'cabinet', 'slot', 'window'"):
        scenegen.generate_scene(0, kind="shelf")
    with pytest.raises(UnknownNameError):
        scenegen.generate(0, kind=3)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [-1, 1.5, True, "0"])
def test_bad_seed_is_rejected(seed: object) -> None:
    with pytest.raises(MapError, match="seed"):
        scenegen.generate_scene(seed)  # type: ignore[arg-type]


# -- free fraction ---------------------------------------------------------------------------------
def test_free_fraction_measures_the_free_workspace() -> None:
    empty = Scene("empty", (), scenes.BOUNDS, enclose=False)
    free_empty = scenegen.free_fraction(empty)
    assert 0.8 < free_empty < 0.87  # measured 0.835: the rest are self-collisions
    fractions = [scenegen.free_fraction(generated(s).scene) for s in SEEDS[:6]]
    assert all(0.3 < f < free_empty for f in fractions), fractions
    assert scenegen.free_fraction(generated(0).scene) == fractions[0]  # deterministic
    assert scenegen.free_fraction(generated(0).scene, margin=0.05) < fractions[0]
    with pytest.raises(MapError):
        scenegen.free_fraction(empty, n=0)
