"""The gymnasium view of a task: what Stable-Baselines3 expects, the same seeds as dm_control."""

from __future__ import annotations

import warnings

import numpy as np
from stable_baselines3.common.env_checker import check_env

import sharp_mj


def test_sb3_check_env_passes_without_a_warning() -> None:
    env = sharp_mj.make_gym_env("husky", "s1", task_kwargs={"task_id": 0})
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 warns about asymmetric or float64 action spaces
        check_env(env)
    assert env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)


def test_unit_actions_span_the_step_bounds_and_seeds_repeat() -> None:
    env = sharp_mj.make_gym_env("point", "s1", task_kwargs={"task_id": 0, "noise": 0.0})
    bound = env.sharp_env.physics.robot.step_bound
    env.reset(seed=3)
    env.step(np.ones(2, dtype=np.float32))
    assert np.allclose(env.sharp_env.task.intended_change, bound)

    def rollout() -> list[float]:
        obs, _ = env.reset(seed=11)
        rewards = [float(obs.sum())]
        for _ in range(5):
            obs, reward, *_ = env.step(np.full(2, 0.5, dtype=np.float32))
            rewards.append(float(reward))
        return rewards

    assert rollout() == rollout()
    raw = sharp_mj.make_gym_env("point", "s1", task_kwargs={"task_id": 0}, unit_actions=False)
    assert np.allclose(raw.action_space.high, bound)
