"""The deterministic action of an option policy without SB3's per-call overhead."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC

from sharp_mj.learning.policy import zero_correction
from sharp_mj.learning.policy_action import constant_action, deterministic_action


def test_the_action_is_sb3s_deterministic_prediction_bit_for_bit() -> None:
    env = gym.make("Pendulum-v1")  # actions in [-2, 2]: the unscaling is not the identity
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [32, 32]}, learning_starts=50,
                buffer_size=500, seed=0, device="cpu")  # fmt: skip
    model.learn(120)  # gradient steps leave the policy in training mode
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(200, 3)) * 3.0
    model.policy.set_training_mode(True)
    fast = [deterministic_action(model, o) for o in observations]
    assert not model.policy.training
    for o, a in zip(observations, fast, strict=True):
        expected, _ = model.predict(o, deterministic=True)
        assert a.shape == expected.shape == (1,)
        assert np.array_equal(a, expected)
    assert np.abs(np.concatenate(fast)).max() > 1.0  # unscaled to the action space


def test_any_other_policy_is_asked_through_its_predict() -> None:
    class Constant:
        def predict(self, observation: object, deterministic: bool = False) -> tuple:
            assert deterministic
            return [0.25, -0.5], None

    assert np.array_equal(deterministic_action(Constant(), np.zeros(3)), [0.25, -0.5])
    assert constant_action(Constant()) is None


def test_a_zeroed_output_layer_gives_the_same_action_without_the_network() -> None:
    env = gym.make("Pendulum-v1")
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    assert constant_action(model) is None  # a fresh actor depends on what it observes
    observations = np.random.default_rng(1).normal(size=(50, 3)) * 3.0
    for bias in (0.0, 0.4):
        with torch.no_grad():
            model.actor.mu.weight.zero_()
            model.actor.mu.bias.fill_(bias)
        constant = constant_action(model)
        assert constant is not None and constant.shape == (1,)
        for o in observations:
            expected, _ = model.predict(o, deterministic=True)
            assert np.array_equal(constant, expected)
            assert np.array_equal(deterministic_action(model, o), expected)
    assert constant_action(zero_correction(model)) == 0.0  # the guide follower: no correction
    with torch.no_grad():
        model.actor.mu.weight[0, 0] = 1e-3  # one update later it observes again
    assert constant_action(model) is None
