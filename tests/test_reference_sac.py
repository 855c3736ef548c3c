"""ReferenceSAC: the follower's zero correction chosen over the actor's action wherever the
critics rate it higher; saved and loaded as what it is; a bounded residual."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from sharp_mj import tasks
from sharp_mj.core.maps import save_map
from sharp_mj.learning.policy import load_model, option_gym, save_model, zero_correction
from sharp_mj.learning.policy_action import constant_action, deterministic_action
from sharp_mj.learning.profile import profile
from sharp_mj.learning.reference_sac import ReferenceSAC
from sharp_mj.options.endpoints import Option, Region
from sharp_mj.options.guide import Guide
from sharp_mj.options.observation import intended_change
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from tests.planner_maps import three_room_abstraction, three_room_map


def _option_env(tmp_path: Path, **kwargs):  # type: ignore[no-untyped-def]
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5)})
    option = Option(
        "probe", "centroid", (0, 1), Region((1.5, 1.5), 0.5, (0,)), Region((6.0, 2.0), 0.5, (1,)),
        (0, 1),
    )  # fmt: skip
    reward = PseudoReward(option, Guide("probe", np.array([[1.5, 1.5], [6.0, 2.0]]), 0.1, 0.0))
    abstraction = three_room_abstraction()
    env = make_option_environment(base, abstraction, reward, seed=1, residual=True, **kwargs)
    return base, abstraction, reward, env


def _model(env) -> ReferenceSAC:  # type: ignore[no-untyped-def]
    return ReferenceSAC(
        "MlpPolicy", option_gym(env), policy_kwargs={"net_arch": [16, 16]}, seed=0, device="cpu"
    )


def test_the_chosen_action_is_the_one_the_critics_rate_higher(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    model = _model(env)
    rng = np.random.default_rng(0)
    obs = torch.as_tensor(rng.normal(size=(256, env.observation_spec()["observation"].shape[0])),
                          dtype=torch.float32)  # fmt: skip
    actions = torch.as_tensor(rng.uniform(-1, 1, size=(256, 2)), dtype=torch.float32)
    with torch.no_grad():
        chosen = model.select(obs, actions)
        q_actor = torch.min(torch.cat(model.critic(obs, actions), dim=1), dim=1).values
        q_zero = torch.min(
            torch.cat(model.critic(obs, torch.zeros_like(actions)), dim=1), dim=1
        ).values
    kept = (chosen == actions).all(dim=1)
    zeroed = (chosen == 0).all(dim=1)
    assert bool((kept | zeroed).all())
    assert bool((q_actor[kept] >= q_zero[kept]).all()) and bool(
        (q_zero[~kept] > q_actor[~kept]).all()
    )
    assert 0 < int(kept.sum()) < 256  # an untrained critic prefers each in some states


def test_a_saved_reference_policy_loads_as_one_and_acts_the_same(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    model = _model(env)
    with torch.no_grad():
        model.actor.mu.bias.fill_(0.5)  # a correction away from the follower
    path = save_model(model, tmp_path / "policy.zip")
    loaded = load_model(path)
    assert isinstance(loaded, ReferenceSAC)
    assert constant_action(loaded) is None  # the choice depends on the state
    observation = env.reset().observation["observation"]
    np.testing.assert_array_equal(
        deterministic_action(loaded, observation), deterministic_action(model, observation)
    )
    zero_correction(loaded)  # the follower itself: the same action everywhere
    assert constant_action(loaded) is not None


def test_a_bounded_residual_scales_the_correction_of_the_follower(tmp_path: Path) -> None:
    base, abstraction, reward, env = _option_env(tmp_path, residual_scale=0.3)
    assert env.task.environment_kwargs()["residual_scale"] == 0.3
    robot = base.physics.robot
    q = np.array([1.5, 1.5])
    follower = intended_change(robot, abstraction, reward, q, np.zeros(2), residual=True)
    u = np.array([0.05, -0.05])
    full = intended_change(robot, abstraction, reward, q, u, residual=True)
    bounded = intended_change(robot, abstraction, reward, q, u, residual=True, scale=0.3)
    np.testing.assert_allclose(bounded - follower, 0.3 * (full - follower), atol=1e-12)
    assert profile("fast-reference").reference and profile("fast-reference").residual_scale == 0.3


def test_the_anchor_keeps_the_actor_at_the_follower_where_sac_moves_it(tmp_path: Path) -> None:
    """The same data and seed: SAC's own actor update moves the mean correction away from zero,
    the anchored one keeps it closer (and the anchor is saved with the model)."""
    _, _, _, env = _option_env(tmp_path)
    drift = {}
    for anchor in (0.0, 10.0):
        model = ReferenceSAC(
            "MlpPolicy", option_gym(env), policy_kwargs={"net_arch": [16, 16]}, seed=0,
            device="cpu", learning_starts=0, anchor=anchor,
        )  # fmt: skip
        zero_correction(model)
        model.learn(300)
        obs = torch.as_tensor(model.replay_buffer.observations[:300, 0])
        with torch.no_grad():
            mean, _, _ = model.actor.get_action_dist_params(obs)
        drift[anchor] = float(torch.tanh(mean).abs().mean())
        if anchor:
            assert load_model(save_model(model, tmp_path / "anchored.zip")).anchor == anchor
    assert drift[10.0] < 0.5 * drift[0.0], drift


def test_an_n_step_policy_loads_with_its_n_step_buffer_and_no_warning(tmp_path: Path) -> None:
    import warnings

    from stable_baselines3.common.buffers import NStepReplayBuffer

    _, _, _, env = _option_env(tmp_path)
    model = ReferenceSAC("MlpPolicy", option_gym(env), n_steps=10, seed=0, device="cpu")
    path = save_model(model, tmp_path / "nstep.zip")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3's "n_steps is ignored" would fail here
        loaded = load_model(path)
    assert isinstance(loaded.replay_buffer, NStepReplayBuffer)
    assert loaded.replay_buffer.n_steps == 10 and loaded.replay_buffer.gamma == model.gamma
