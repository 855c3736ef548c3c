"""The arm's option prior: its observation (invariant to turning scene, option and arm together)
and its pool of generated scenes' options."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sharp_mj.abstraction.workspace import VoxelGrid
from sharp_mj.environments.scene_parts import SHOULDER_X
from sharp_mj.environments.scenegen import training_seeds
from sharp_mj.learning.policy import evaluate, learn_option
from sharp_mj.learning.pool import Follower, option_pool
from sharp_mj.learning.prior import PRIOR_SCENE_SET
from sharp_mj.learning.profile import profile
from sharp_mj.options.arm_guide import ARM_RESIDUAL_SCALE
from sharp_mj.options.arm_observation import (
    ARM_CLEARANCE_RANGE,
    arm_local_observation,
    arm_observation_size,
    clearance,
)
from sharp_mj.options.endpoints import Option, Region
from sharp_mj.options.follower import guide_follower_action
from sharp_mj.options.guide import Guide
from sharp_mj.options.observation import intended_change
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.robots_xml import get_robot
from sharp_mj.robots_xml.fetch import NOMINAL_Q

ROBOT = get_robot("fetch")
PAN = ROBOT.dof_names.index("shoulder_pan")
# A square grid centred on the shoulder-pan axis: a quarter turn about the axis maps voxels onto
# voxels (np.rot90 of the occupancy).
GRID = VoxelGrid((SHOULDER_X - 1.0, -1.0, 0.0), 0.05, (40, 40, 42))


class _Voxels:
    """The part of a workspace abstraction the observation needs: occupancy and the end
    effector's position (the Fetch's forward kinematics)."""

    def __init__(self, occupied: np.ndarray) -> None:
        self.grid = GRID
        self.occupied = occupied
        self._binding = ROBOT.bind(mujoco.MjModel.from_xml_path(str(ROBOT.xml_path())))

    def position(self, q):
        return self._binding.end_effector_at(q)

    def alpha(self, q):
        return 0


def _option(voxels: _Voxels, turn: float):
    """A bending guide from the nominal pose, its option, and a configuration beside the guide;
    ``turn`` adds that angle to every shoulder-pan angle."""
    q0 = np.array(NOMINAL_Q)
    knee = q0 + np.array([0.05, 0.3, -0.2, 0.1, -0.4, 0.0, 0.2, 0.1])
    end = knee + np.array([0.0, 0.2, 0.3, 0.0, 0.1, 0.2, -0.1, 0.0])
    path = np.concatenate([np.linspace(q0, knee, 12), np.linspace(knee, end, 10)[1:]])
    path[:, PAN] += turn
    points = np.array([voxels.position(q) for q in path])
    start, end_region = Region(tuple(points[0]), 0.1, (0,)), Region(tuple(points[-1]), 0.1, (0,))
    option = Option("c0-1", "centroid", (0, 1), start, end_region, (0,))
    guide = Guide("c0-1", points, 0.05, 0.0, configurations=path)
    q = q0 + np.array([0.01, 0.05, -0.04, 0.02, -0.03, 0.01, 0.02, 0.0])
    q[PAN] += turn
    return PseudoReward(option, guide, variant="potential"), q


def _occupied(ee: np.ndarray) -> np.ndarray:
    occupied = np.zeros(GRID.shape, dtype=bool)
    cell = GRID.cell_of(ee.reshape(1, 3))[0]
    occupied[cell[0] + 2, cell[1] + 1, cell[2] - 1] = True  # one voxel beside the end effector
    return occupied


def test_the_arm_observation_is_invariant_to_turning_scene_option_and_arm_together() -> None:
    plain = _Voxels(np.zeros(GRID.shape, dtype=bool))
    reward, q = _option(plain, 0.0)
    occupied = _occupied(plain.position(q))
    observations = []
    for quarter in (0, 1):
        voxels = _Voxels(np.rot90(occupied, k=quarter, axes=(0, 1)).copy())
        reward, q = _option(voxels, quarter * math.pi / 2)
        follower = guide_follower_action(ROBOT, voxels, reward, q)
        observations.append(arm_local_observation(ROBOT, voxels, reward, q, follower))
    assert observations[0].shape == (arm_observation_size(ROBOT),)
    np.testing.assert_allclose(observations[0], observations[1], atol=1e-9)
    # Not blind: the clearance sees the voxel, and moving the arm changes the observation.
    distance = observations[0][-12]
    assert 0.0 < distance < ARM_CLEARANCE_RANGE
    voxels = _Voxels(occupied)
    reward, q = _option(voxels, 0.0)
    moved = q + 0.1
    follower = guide_follower_action(ROBOT, voxels, reward, moved)
    assert not np.allclose(
        arm_local_observation(ROBOT, voxels, reward, moved, follower), observations[0]
    )


def test_clearance_is_the_distance_to_the_nearest_occupied_voxel() -> None:
    occupied = np.zeros(GRID.shape, dtype=bool)
    point = np.array([0.4, 0.1, 0.8])
    distance, away = clearance(GRID, occupied, point)  # nothing occupied
    assert distance == ARM_CLEARANCE_RANGE and not away.any()
    cell = GRID.cell_of(point.reshape(1, 3))[0]
    occupied = np.zeros(GRID.shape, dtype=bool)  # the first one is read-only now
    occupied[cell[0] + 3, cell[1], cell[2]] = True
    obstacle = GRID.center_of((cell + [3, 0, 0]).reshape(1, 3))[0]
    distance, away = clearance(GRID, occupied, point)
    expected = np.linalg.norm(point - obstacle)
    assert math.isclose(distance, expected - 0.025, abs_tol=1e-12)
    np.testing.assert_allclose(away, (point - obstacle) / expected)
    distance, away = clearance(GRID, occupied, point - [0.5, 0.0, 0.0])
    assert distance == ARM_CLEARANCE_RANGE and not away.any()


def test_an_arm_residual_correction_is_a_joint_change_for_either_observation() -> None:
    voxels = _Voxels(np.zeros(GRID.shape, dtype=bool))
    reward, q = _option(voxels, 0.3)
    u = 0.5 * ROBOT.step_bound
    follower = guide_follower_action(ROBOT, voxels, reward, q)
    expected = ROBOT.clip_action(follower + ARM_RESIDUAL_SCALE * u)
    for kind in ("paper", "local"):
        change = intended_change(ROBOT, voxels, reward, q, u, residual=True, kind=kind)
        np.testing.assert_allclose(change, expected)


@pytest.mark.timeout(300)
def test_an_arm_pool_holds_generated_scenes_options_with_the_arm_observation(
    tmp_path: Path,
) -> None:
    seed = training_seeds(1, seed=PRIOR_SCENE_SET)[0]
    specs = option_pool("fetch", [seed], data_dir=tmp_path, progress=lambda message: None)
    assert specs and all(s.map_name == f"scene_{seed}" for s in specs)
    env = specs[0].make(0)
    assert env.task.observation == "local" and env.task.residual
    ts = env.reset()
    assert ts.observation["observation"].shape == (arm_observation_size(ROBOT),)
    follower = evaluate(Follower(ROBOT.dim), env, 3)
    assert follower.episodes == 3
    # An arm's SAC runs from any start: the hopeless bar (here above every success) is the
    # mobile bases' (M1's options start at 0 % and are learned).
    small = dict(
        eval_episodes=2, eval_every=100, max_steps=100, warmup_steps=50, threshold=1.01,
        settle_steps=20, hopeless_below=1.01,
    )  # fmt: skip
    learned = learn_option(specs[0].make(1), env, profile("fast", **small), seed=0)
    assert learned.steps == 100
    # The guides are kept: a second pool plans none and gives the same guides.
    again = option_pool("fetch", [seed], data_dir=tmp_path, progress=lambda message: None)
    assert [s.option_id for s in again] == [s.option_id for s in specs]
    np.testing.assert_array_equal(
        again[0].make(0).task.pseudo_reward.guide.configurations,
        env.task.pseudo_reward.guide.configurations,
    )
