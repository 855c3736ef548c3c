"""The Fetch arm's workspace: voxels, reachability, labels from plans, the workspace abstraction,
its predictor, and option guides in the 8-D configuration space."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sharp_mj.abstraction.training.workspace_dataset import (
    enclosure,
    load_sample,
    make_workspace_sample,
    opening_label,
    save_sample,
)
from sharp_mj.abstraction.unet import UNet
from sharp_mj.abstraction.workspace import (
    DEFAULT_GRID,
    VoxelGrid,
    drop_islands,
    end_effector_samples,
    reachable_voxels,
    voxelize,
)
from sharp_mj.abstraction.workspace_abstraction import WorkspaceAbstraction, abstract_workspace
from sharp_mj.abstraction.workspace_predictor import (
    WorkspacePredictor,
    WorkspaceTrainConfig,
    train_workspace_predictor,
)
from sharp_mj.core.exceptions import MapError, WeightsError
from sharp_mj.core.world import Box, Scene, World, build_world
from sharp_mj.environments import scenes
from sharp_mj.environments.scenes import Opening
from sharp_mj.options.arm_guide import ARM_GUIDE_CHECKS, ArmGuidePlanner, follow_configuration_path
from sharp_mj.options.endpoints import Option, centroid_options
from sharp_mj.options.guide import Guide
from sharp_mj.robots_xml.fetch import NOMINAL_Q, Fetch

SMALL_REACH = 40_000  # samples: enough for the compartments of M1, ~1 s


@pytest.fixture(scope="module")
def m1() -> World:
    return build_world(Fetch(), scenes.scene("m1"))


@pytest.fixture(scope="module")
def m1_abstraction(m1: World) -> WorkspaceAbstraction:
    """M1's abstraction from its own opening label (what the predictor is trained to give)."""
    occupied = voxelize(m1.scene)
    reachable = reachable_voxels(m1, samples=SMALL_REACH, seed=0, occupied=occupied)
    counts = np.ones(DEFAULT_GRID.shape, dtype=np.int32)  # every opening counts as used
    label = opening_label(scenes.openings("m1"), counts, 1, reachable, occupied)
    return abstract_workspace(Fetch(), "m1", occupied, reachable, label.astype(np.float32))


# -- voxels ----------------------------------------------------------------------------------------
def test_grid_converts_points_and_cells() -> None:
    grid = VoxelGrid((0.0, 0.0, 0.0), 0.1, (4, 5, 6))
    cells = grid.cell_of([[0.05, 0.15, 0.55], [0.4, 0.0, 0.0], [-0.01, 0.0, 0.0]])
    np.testing.assert_array_equal(cells, [[0, 1, 5], [4, 0, 0], [-1, 0, 0]])
    np.testing.assert_array_equal(grid.inside(cells), [True, False, False])
    np.testing.assert_allclose(grid.center_of([0, 1, 5]), [0.05, 0.15, 0.55])
    assert grid.centers().shape == (4, 5, 6, 3)
    np.testing.assert_allclose(grid.high, (0.4, 0.5, 0.6))
    volume = np.arange(120).reshape(4, 5, 6)
    np.testing.assert_array_equal(grid.lookup(volume, [[0.05, 0.15, 0.55], [9, 9, 9]]), [11, -1])


def test_voxelize_marks_exactly_the_overlapped_voxels() -> None:
    grid = VoxelGrid((0.0, 0.0, 0.0), 0.1, (10, 10, 10))
    box = Box((0.25, 0.5, 0.3), (0.1, 0.05, 0.1))  # x [0.15, 0.35], y [0.45, 0.55], z [0.2, 0.4]
    occupied = voxelize(Scene("one", (box,), (0, 1, 0, 1), enclose=False), grid)
    expected = np.zeros(grid.shape, dtype=bool)
    expected[1:4, 4:6, 2:4] = True
    np.testing.assert_array_equal(occupied, expected)
    turned = Box((0.25, 0.5, 0.3), (0.05, 0.1, 0.1), yaw=np.pi / 2)  # the same box, turned
    np.testing.assert_array_equal(
        voxelize(Scene("turned", (turned,), (0, 1, 0, 1), enclose=False), grid), expected
    )


def test_reachable_voxels_hold_the_task_goals_and_no_boards(m1: World) -> None:
    occupied = voxelize(m1.scene)
    reachable = reachable_voxels(m1, samples=SMALL_REACH, seed=0, occupied=occupied)
    goals = [t.goal_ee for t in scenes.TASKS["m1"]]
    assert DEFAULT_GRID.lookup(reachable.astype(np.int8), goals).tolist() == [1] * 5
    assert 22_000 < reachable.sum() < 40_000  # measured 25,300 (40k samples), 34,900 (200k)
    # fresh samples mostly land in reachable voxels (measured 89 % at 40k samples)
    _, positions = end_effector_samples(m1, 2000, np.random.default_rng(1))
    inside = DEFAULT_GRID.inside(DEFAULT_GRID.cell_of(positions))
    assert DEFAULT_GRID.lookup(reachable.astype(np.int8), positions[inside]).mean() > 0.85
    # a voxel a board overlaps is reachable only where the end effector was seen in it
    _, seen = end_effector_samples(m1, SMALL_REACH, np.random.default_rng(0))
    hit = np.zeros(DEFAULT_GRID.shape, dtype=bool)
    cells = DEFAULT_GRID.cell_of(seen)
    hit[tuple(cells[DEFAULT_GRID.inside(cells)].T)] = True
    assert not (reachable & occupied & ~hit).any()


def test_drop_islands_keeps_large_components() -> None:
    mask = np.zeros((20, 20, 20), dtype=bool)
    mask[2:12, 2:12, 2:12] = True  # 1000 voxels
    mask[15, 15, 15] = True  # an island of 1
    kept = drop_islands(mask)
    assert kept.sum() == 1000 and not kept[15, 15, 15]


def test_enclosure_is_one_in_a_closed_box_and_zero_in_the_open() -> None:
    occupied = np.zeros((21, 21, 21), dtype=bool)
    occupied[5:16, 5:16, 5:16] = True
    occupied[7:14, 7:14, 7:14] = False  # a hollow box, walls 2 voxels thick
    e = enclosure(occupied)
    assert e[10, 10, 10] == 1.0
    assert e[0, 0, 0] == 0.0 or e[0, 0, 0] < 0.2
    assert 0.1 < e[2, 10, 10] < 0.5  # beside one wall


# -- labels and samples ----------------------------------------------------------------------------
def test_opening_label_marks_used_openings_only(m1_abstraction: WorkspaceAbstraction) -> None:
    a = m1_abstraction
    openings = scenes.openings("m1")
    counts = np.zeros(DEFAULT_GRID.shape, dtype=np.int32)
    c = DEFAULT_GRID.cell_of(openings[0].center)
    counts[c[0], c[1], c[2]] = 5  # only the first compartment is used by plans
    label = opening_label(openings, counts, 10, a.reachable, a.occupied)
    labelled = DEFAULT_GRID.lookup(label.astype(np.int8), [o.center for o in openings])
    assert labelled.tolist() == [1, 0, 0, 0, 0, 0]
    assert not (label & a.occupied).any()
    window = Opening("w", "window", (0.6, 0.0, 1.0), (0.02, 0.2, 0.15), (1.0, 0.0, 0.0), (1, 2))
    free = np.ones(DEFAULT_GRID.shape, dtype=bool)
    used = np.ones(DEFAULT_GRID.shape, dtype=np.int32)
    marked = opening_label([window], used, 1, free, ~free)
    # a thin window is extended along its axis, with hubs before and behind it
    probes = [(0.6, 0.0, 1.0), (0.52, 0.0, 1.0), (0.33, 0.0, 1.0), (0.87, 0.0, 1.0), (0.6, 0.5, 1)]
    assert DEFAULT_GRID.lookup(marked.astype(np.int8), probes).tolist() == [1, 1, 1, 1, 0]


def test_sample_round_trip_and_bad_files(m1: World, tmp_path: Path) -> None:
    arrays, meta = make_workspace_sample(
        m1, n_pairs=2, seed=3, openings=scenes.openings("m1"), time_limit_s=5.0
    )
    assert meta["n_paths"] + meta["n_failed"] == 2 and meta["n_paths"] >= 1
    assert arrays["counts"].max() <= meta["n_paths"]
    path = save_sample(tmp_path / "m1.npz", arrays, meta)
    sample = load_sample(path)
    assert [o.name for o in sample.opening_list()] == [o.name for o in scenes.openings("m1")]
    x, label, mask = sample.network_arrays()
    assert x.shape == (2, *DEFAULT_GRID.shape) and label.shape == mask.shape
    assert not (label & ~mask).any()
    (tmp_path / "bad.npz").write_bytes(b"not a sample")
    with pytest.raises(MapError, match="bad.npz"):
        load_sample(tmp_path / "bad.npz")


# -- the abstraction ------------------------------------------------------------------------------
def test_alpha_is_the_voxel_of_the_end_effector(m1_abstraction: WorkspaceAbstraction) -> None:
    a = m1_abstraction
    assert a.n_states >= 6  # the six compartments
    world = build_world(Fetch(), scenes.scene("m1"))
    qs, positions = end_effector_samples(world, 300, np.random.default_rng(2))
    cells = DEFAULT_GRID.cell_of(positions)
    inside = DEFAULT_GRID.inside(cells)
    partition = np.full(len(qs), -2)
    partition[inside] = a.labels[tuple(cells[inside].T)]
    states = a.alpha_many(qs)
    labelled = partition >= 0
    assert labelled.mean() > 0.8  # the rest: voxels the reach sampling (40k) did not hit
    np.testing.assert_array_equal(states[labelled], partition[labelled])
    assert (states[inside] >= 0).all()  # those take the nearest cell's state
    assert all(a.alpha(q) == s for q, s in zip(qs[:20], states[:20], strict=True))


def test_compartments_are_different_states(m1_abstraction: WorkspaceAbstraction) -> None:
    a = m1_abstraction
    for task in scenes.TASKS["m1"][1:]:  # compartment to compartment
        assert a.alpha(task.start) != a.alpha(task.goal)
    states = [a.state_at(o.center) for o in scenes.openings("m1")]
    assert len(set(states)) == 6
    for i, j in a.neighbours:
        assert a.are_neighbours(j, i) and j in a.neighbours_of(i)
        p = np.asarray(a.interface(i, j))
        assert a.state_at(p) in (i, j)


def test_abstraction_save_load(m1_abstraction: WorkspaceAbstraction, tmp_path: Path) -> None:
    path = m1_abstraction.save(tmp_path / "a.npz")
    loaded = WorkspaceAbstraction.load(path, Fetch(), "m1")
    np.testing.assert_array_equal(loaded.labels, m1_abstraction.labels)
    assert loaded.neighbours == m1_abstraction.neighbours
    assert loaded.alpha(NOMINAL_Q) == m1_abstraction.alpha(NOMINAL_Q)


# -- the predictor --------------------------------------------------------------------------------
def test_predictor_trains_resumes_and_round_trips(m1: World, tmp_path: Path) -> None:
    arrays, meta = make_workspace_sample(
        m1, n_pairs=2, seed=4, openings=scenes.openings("m1"), time_limit_s=5.0
    )
    sample = load_sample(save_sample(tmp_path / "data" / "m1.npz", arrays, meta))
    config = WorkspaceTrainConfig(base=2, depth=2, max_epochs=1, batch_size=1, threads=1)
    weights, history = train_workspace_predictor(
        [sample], [sample], tmp_path / "out", config=config
    )
    assert len(history) == 1 and weights.is_file()
    longer = WorkspaceTrainConfig(base=2, depth=2, max_epochs=2, batch_size=1, threads=1)
    _, history = train_workspace_predictor([sample], [sample], tmp_path / "out", config=longer)
    assert [r.epoch for r in history] == [1, 2]  # resumed from the checkpoint
    predictor = WorkspacePredictor.load(weights)
    probability = predictor.predict(sample.occupied, sample.reachable)
    assert probability.shape == DEFAULT_GRID.shape
    assert probability[~sample.reachable].max() == 0.0
    with pytest.raises(WeightsError, match="another configuration|this configuration"):
        other = WorkspaceTrainConfig(base=4, depth=2, max_epochs=3, batch_size=1, threads=1)
        train_workspace_predictor([sample], [sample], tmp_path / "out", config=other)
    with pytest.raises(WeightsError, match="differ"):
        predictor.predict(sample.occupied[:-1], sample.reachable[:-1])
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(WeightsError, match="junk.pt"):
        WorkspacePredictor.load(tmp_path / "junk.pt")
    WorkspacePredictor(UNet(in_channels=2, base=2, depth=1, dims=3)).save(tmp_path / "w.pt")
    assert WorkspacePredictor.load(tmp_path / "w.pt").grid == DEFAULT_GRID


# -- options in the configuration space -------------------------------------------------------------
# An option of M1 with a configuration-space guide (from shelf cell 1 to cell 3; the first six
# centroid options have none, and proving that takes 10-15 s each).
M1_OPTION = "c1-3"


@pytest.fixture(scope="module")
def m1_guide(m1: World, m1_abstraction: WorkspaceAbstraction) -> tuple[Option, Guide]:
    options = {o.id: o for o in centroid_options(m1_abstraction, 0.1)}
    option = options[M1_OPTION]
    guide = ArmGuidePlanner(m1_abstraction, m1).plan(option, seed=0)
    assert guide is not None
    return option, guide


def test_the_task_legs_and_a_thorough_search_get_their_own_check_budget(
    m1: World, m1_abstraction: WorkspaceAbstraction, m1_guide: tuple[Option, Guide]
) -> None:
    option, guide = m1_guide
    # With 50 checks per attempt the centroid option's guide is not found; the same endpoints as
    # the task's first leg get the task legs' budget and it is, as a thorough search does.
    planner = ArmGuidePlanner(m1_abstraction, m1, max_checks=50, task_checks=ARM_GUIDE_CHECKS)
    assert planner.plan(option, seed=0) is None
    leg = planner.plan(replace(option, kind="initial"), seed=0)
    assert leg is not None and leg.configurations is not None
    thorough = planner.plan(option, seed=0, thorough=True)
    assert thorough is not None and thorough.configurations is not None
    np.testing.assert_array_equal(thorough.configurations, leg.configurations)
    assert (
        ArmGuidePlanner(m1_abstraction, m1, max_checks=50, task_checks=50).plan(
            replace(option, kind="initial"), seed=0
        )
        is None
    )


def test_guide_keeps_the_end_effector_in_its_two_cells(
    m1: World, m1_abstraction: WorkspaceAbstraction, m1_guide: tuple[Option, Guide]
) -> None:
    a = m1_abstraction
    planner = ArmGuidePlanner(a, m1)
    option, guide = m1_guide
    assert guide.configurations is not None
    q = guide.configurations
    robot = m1.robot
    assert np.all(np.max(np.abs(np.diff(q, axis=0)), axis=1) <= 0.05 + 1e-9)
    assert set(a.alpha_many(q).tolist()) <= set(option.allowed)
    np.testing.assert_allclose(guide.points, [a.position(c) for c in q], atol=1e-9)
    assert np.linalg.norm(guide.points[0] - option.initiation.center) < 0.01  # IK tolerance 5 mm
    assert np.linalg.norm(guide.points[-1] - option.termination.center) < 0.01
    from sharp_mj.core.collision import CollisionChecker

    assert CollisionChecker(m1).free_mask(q).all()
    # the follower steps along the guide within the step bound
    u = follow_configuration_path(robot, q, q[0])
    assert np.all(np.abs(u) <= robot.step_bound + 1e-12) and np.linalg.norm(u) > 0
    assert planner.pin(NOMINAL_Q) == tuple(round(v, 4) for v in a.position(NOMINAL_Q))


def test_a_residual_option_episode_verifies_bit_exact(
    m1_abstraction: WorkspaceAbstraction, m1_guide: tuple[Option, Guide], tmp_path: Path
) -> None:
    """The recording holds the intended change the controller got (follower + correction),
    so ``sharp replay verify`` re-simulates an option's residual episodes exactly."""
    from sharp_mj import tasks
    from sharp_mj.options.pseudo_reward import PseudoReward
    from sharp_mj.options.task import make_option_environment
    from sharp_mj.replay import record_environment, verify_recording

    a = m1_abstraction
    option, guide = m1_guide
    base = tasks.load("fetch", "m1", task_kwargs={"task_id": 1, "seed": 0})
    env = make_option_environment(base, a, PseudoReward(option, guide), seed=5, residual=True)
    rng = np.random.default_rng(0)
    with record_environment(env, tmp_path, "arm", kind="evaluation", option_id=option.id):
        for _ in range(2):
            ts = env.reset()
            for _ in range(15):
                if ts.last():
                    break
                ts = env.step(rng.uniform(-1.0, 1.0, 8) * env.physics.robot.step_bound)
    report = verify_recording(tmp_path / "arm.mcap")
    assert report.passed and report.steps_checked >= 2, str(report.first_divergence)


def test_traffic_label_marks_busy_enclosed_voxels_only() -> None:
    from sharp_mj.abstraction.training.workspace_dataset import workspace_label

    occupied = np.zeros((30, 30, 30), dtype=bool)
    occupied[10:20, 10:20, 10] = occupied[10:20, 10:20, 16] = True  # two boards, a slot between
    reachable = ~occupied
    counts = np.zeros(occupied.shape, dtype=np.int32)
    counts[15, 15, 11:16] = 8  # plans through the slot
    counts[2, 2, 2:8] = 8  # and as many in the open
    label = workspace_label(counts, 10, occupied, reachable)
    assert label[15, 15, 13] and not label[2, 2, 5]
    assert not (label & occupied).any()
    with pytest.raises(ValueError, match="n_paths"):
        workspace_label(counts, 0, occupied, reachable)
