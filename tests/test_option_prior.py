"""The option prior: its robot-frame observation, and options starting from it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium.wrappers import RescaleAction
from stable_baselines3 import SAC

from sharp_mj import tasks
from sharp_mj.core.exceptions import SharpError
from sharp_mj.core.maps import OccupancyMap, save_map
from sharp_mj.learning.jobs import learn_planned_option, origin
from sharp_mj.learning.library import OptionLibrary
from sharp_mj.learning.policy import save_model
from sharp_mj.learning.pool import OptionMixture, OptionSpec
from sharp_mj.learning.prior import PRIOR_ROBOTS, load_prior, prior_path
from sharp_mj.learning.profile import profile
from sharp_mj.options.arm_observation import arm_observation_size
from sharp_mj.options.endpoints import Option, Region
from sharp_mj.options.follower import guide_follower_action
from sharp_mj.options.guide import Guide
from sharp_mj.options.local_observation import local_observation, local_observation_size
from sharp_mj.options.observation import intended_change
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.planning.solver import Solver, SolveSettings
from sharp_mj.robots_xml import get_robot
from sharp_mj.tasks.gym import SharpGymEnv
from tests.planner_maps import three_room_abstraction, three_room_map


class _Positions:
    """The part of an abstraction the follower needs: a configuration's position."""

    def position(self, q):
        return np.asarray(q, dtype=float)[:2]

    def alpha(self, q):
        return 0


def _scene(turn: bool, *, yaw_guide: bool = True):
    """A map with a wall stub, a bending guide, an option and a robot pose; ``turn`` rotates
    everything by 90 degrees about the origin and then shifts it by (3, -2) m."""
    grid = np.zeros((60, 80), dtype=bool)  # 8 x 6 m at 0.1 m
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[20:45, 38:41] = True
    origin = np.array([0.0, 0.0])
    shift = np.array([3.0, -2.0])
    angle = math.pi / 2 if turn else 0.0
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    if turn:
        # (x, y) -> (-y, x): row r, col c of the old grid lands at row c, col rows-1-r.
        grid = grid.T[:, ::-1]
        origin = np.array([-6.0, 0.0])
    occupancy = OccupancyMap(grid, 0.1, tuple(origin + (shift if turn else 0.0)), "stub")

    def move(p):
        p = np.asarray(p, dtype=float)
        return p @ rot.T + (shift if turn else 0.0)

    xs = np.linspace(0.0, 1.0, 41)
    base = np.stack([1.37 + 2.2 * xs, 1.13 + 2.9 * xs**2], axis=1)
    yaw = np.arctan2(np.gradient(base[:, 1]), np.gradient(base[:, 0]))
    points = move(base)
    configurations = np.column_stack([points, yaw + angle])
    guide = Guide("c0-1", points, 0.1, 0.0, configurations=configurations if yaw_guide else None)
    end = tuple(move([3.57, 4.03]).tolist())
    option = Option(
        "c0-1",
        "centroid",
        (0, 1),
        Region(tuple(move([1.37, 1.13]).tolist()), 0.5, (0,)),
        Region(end, 0.5, (1,)),
        (0, 1),
    )
    q = np.array([*move([2.013, 1.689]), 0.41 + angle])
    return occupancy, PseudoReward(option, guide), q


@pytest.mark.parametrize("robot_name", ["husky", "point"])
def test_local_observation_is_invariant_to_moving_map_guide_and_robot_together(
    robot_name: str,
) -> None:
    robot = get_robot(robot_name)
    observations = []
    for turn in (False, True):
        occupancy, reward, q = _scene(turn, yaw_guide=robot.dim == 3)
        q = q[: robot.dim]
        follower = guide_follower_action(robot, _Positions(), reward, q)
        observations.append(local_observation(robot, occupancy, reward, q, follower))
    assert observations[0].shape == (local_observation_size(robot),)
    np.testing.assert_allclose(observations[0], observations[1], atol=1e-9)
    # It is not blind: the range readings see the wall stub, and moving the robot changes it.
    occupancy, reward, q = _scene(False, yaw_guide=robot.dim == 3)
    q = q[: robot.dim]
    assert observations[0][18:26].min() < 1.0
    moved = q.copy()
    moved[0] += 0.3
    follower = guide_follower_action(robot, _Positions(), reward, moved)
    assert not np.allclose(
        local_observation(robot, occupancy, reward, moved, follower), observations[0]
    )


def test_a_local_action_is_given_in_the_robot_frame() -> None:
    robot = get_robot("husky")
    _, reward, q = _scene(False)
    u = intended_change(
        robot, _Positions(), reward, q, np.array([0.05, 0.0, 0.02]), residual=False, kind="local"
    )
    np.testing.assert_allclose(u, [0.05 * math.cos(q[2]), 0.05 * math.sin(q[2]), 0.02])
    paper = intended_change(
        robot, _Positions(), reward, q, np.array([0.05, 0.0, 0.02]), residual=False, kind="paper"
    )
    np.testing.assert_allclose(paper, [0.05, 0.0, 0.02])


def _prior(tmp_path: Path, base, reward, abstraction, *, bias: float) -> Path:
    """A prior with the local observation whose mean correction is ``bias`` everywhere (0: the
    guide follower itself)."""
    env = make_option_environment(
        base, abstraction, reward, seed=0, residual=True, observation="local"
    )
    model = SAC(
        "MlpPolicy",
        RescaleAction(SharpGymEnv(env), np.float64(-1.0), np.float64(1.0)),
        policy_kwargs={"net_arch": [16, 16]},
        buffer_size=5000,
        seed=0,
        device="cpu",
    )
    with torch.no_grad():
        model.actor.mu.weight.zero_()
        model.actor.mu.bias.fill_(bias)
    return save_model(model, tmp_path / f"prior_{bias}.zip")


@pytest.mark.timeout(600)
def test_options_start_from_the_prior_zero_shot_or_fine_tuned(tmp_path: Path) -> None:
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    abstraction = three_room_abstraction()
    kwargs = {"start": (1.5, 1.5), "goal": (6.5, 2.5), "seed": 1, "noise": 0.0}
    env = tasks.load("point", path, task_kwargs=kwargs)
    option = Option(
        "probe", "centroid", (0, 1), Region((1.5, 1.5), 0.5, (0,)), Region((6.0, 2.0), 0.5, (1,)),
        (0, 1),
    )  # fmt: skip
    guide = Guide("probe", np.array([[1.5, 1.5], [4.0, 2.0], [6.0, 2.0]]), 0.1, 0.0)
    reward = PseudoReward(option, guide)

    # A prior that is the follower itself, flawless here: the profile that evaluates the prior
    # first uses it zero-shot, the one that evaluates the follower first uses the follower.
    follower = _prior(tmp_path, env, reward, abstraction, bias=0.0)
    for name, expected in (("prior-zero-shot", "zero_shot"), ("prior", "follower")):
        settings = SolveSettings(
            library_dir=tmp_path / name, executions=5, profile=name, prior=follower
        )
        result = Solver(env, settings, abstraction=abstraction).solve()
        assert result.status == "solved", result.reason
        assert result.success_rate == 1.0
        learning = result.learning.values()
        assert learning and all(r["origin"] == expected and r["steps"] == 0 for r in learning)
        setting = Solver(env, settings).library_setting(abstraction)
        library = OptionLibrary(next((tmp_path / name).iterdir()), setting)
        assert {library[k].origin for k in result.options_learned} == {expected}

    # Where the prior falls short of the criterion (here one no policy meets), the option is
    # fine-tuned from it by SAC with the profile's stopping rule.
    prof = profile(
        "prior", threshold=1.01, eval_every=200, max_steps=400, warmup_steps=200, settle_steps=100
    )
    prior = load_prior(follower)
    before = {k: v.clone() for k, v in prior.policy.state_dict().items()}
    tuned = learn_planned_option(env, abstraction, reward, prof=prof, seed=3, initial_model=prior)
    assert tuned.steps == 400 and tuned.evaluations[0][0] == 0
    assert origin(tuned, from_prior=True, prof=prof) == "fine_tuned"
    after = tuned.model.policy.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)


def test_a_missing_or_damaged_prior_is_a_clear_error(tmp_path: Path) -> None:
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    env = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5)})
    with pytest.raises(SharpError, match="no option prior"):
        Solver(env, SolveSettings(profile="prior", prior=tmp_path / "none.zip"))
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(SharpError, match="not a readable option prior"):
        Solver(env, SolveSettings(profile="prior", prior=bad))


@pytest.mark.parametrize("robot_name", PRIOR_ROBOTS)
def test_every_shipped_prior_fits_its_robots_observation_and_action(robot_name: str) -> None:
    robot = get_robot(robot_name)
    model = load_prior(prior_path(robot_name))
    size = arm_observation_size(robot) if robot.kind == "arm" else local_observation_size(robot)
    assert model.observation_space.shape == (size,)
    assert model.action_space.shape == (robot.dim,)
    card = json.loads(prior_path(robot_name).with_suffix(".json").read_text())
    assert card["robot"] == robot_name and card["observation"] == "local"


def test_an_option_mixture_draws_options_and_has_their_spaces(tmp_path: Path) -> None:
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    abstraction = three_room_abstraction()
    base = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5)})
    specs = []
    for k, end in enumerate(((6.0, 2.0), (10.0, 2.0))):
        option = Option(
            f"o{k}", "centroid", (0, 1), Region((2.0, 2.0), 0.5, (0, 1, 2)),
            Region(end, 0.5, (1, 2)), (0, 1, 2),
        )  # fmt: skip
        guide = Guide(option.id, np.array([[2.0, 2.0], [4.0, 2.0], [*end]]), 0.1, 0.0)
        reward = PseudoReward(option, guide)

        def make(seed: int, reward: PseudoReward = reward) -> object:
            return make_option_environment(
                base, abstraction, reward, seed=seed, residual=True, observation="local"
            )

        specs.append(OptionSpec("three", option.id, guide.length, make))
    mixture = OptionMixture(specs, seed=0, weights=[0.0, 1.0])
    option_env = RescaleAction(SharpGymEnv(specs[0].make(0)), np.float64(-1.0), np.float64(1.0))
    # A prior trained on the mixture must fit every option environment (SB3 compares spaces).
    assert mixture.action_space == option_env.action_space
    assert mixture.observation_space == option_env.observation_space
    for _ in range(4):  # weight 0 for the first option: every episode is the second one
        obs, _ = mixture.reset()
        assert obs.shape == mixture.observation_space.shape
        assert mixture.active_option == "o1"
    uniform = OptionMixture(specs, seed=0)
    drawn = set()
    for _ in range(20):
        uniform.reset()
        drawn.add(uniform.active_option)
    assert drawn == {"o0", "o1"}
    with pytest.raises(ValueError, match="weights"):
        OptionMixture(specs, seed=0, weights=[0.0, 0.0])
