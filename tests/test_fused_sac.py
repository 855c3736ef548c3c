"""The fused SAC update: ensemble critics equal SB3's separate ones, the batched Adam step equals
torch's Adam, the update learns, and a fused policy saves and loads as what it is."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import SAC

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.learning.array_sac import ArrayReferenceSAC
from sharp_mj.learning.batched_adam import BatchedAdam, step_together
from sharp_mj.learning.ensemble_critic import EnsembleCritic
from sharp_mj.learning.fused_sac import FusedReferenceSAC, FusedSAC
from sharp_mj.learning.policy import load_model, option_gym, quiet_logger, save_model
from sharp_mj.learning.policy_action import deterministic_action
from sharp_mj.learning.profile import profile
from tests.test_reference_sac import _option_env


def _copy_critic(source: torch.nn.Module, target: EnsembleCritic) -> None:
    """SB3 critic ``source``'s weights into the ensemble ``target``."""
    layers = [
        [m for m in q if isinstance(m, torch.nn.Linear)]
        for q in source.q_networks  # type: ignore[attr-defined]
    ]
    with torch.no_grad():
        for i, (weight, bias) in enumerate(zip(target.weights, target.biases, strict=True)):
            for k, q in enumerate(layers):
                weight[k] = q[i].weight.T
                bias[k, 0] = q[i].bias


def test_the_ensemble_critic_gives_sb3s_critic_values(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    gym_env = option_gym(env)
    sb3 = SAC("MlpPolicy", gym_env, policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    fused = FusedSAC("MlpPolicy", gym_env, policy_kwargs={"net_arch": [32, 32]}, seed=0)
    assert isinstance(fused.critic, EnsembleCritic) and isinstance(
        fused.actor.optimizer, BatchedAdam
    )
    _copy_critic(sb3.critic, fused.critic)
    rng = np.random.default_rng(0)
    obs = torch.as_tensor(rng.normal(size=(64, gym_env.observation_space.shape[0])),
                          dtype=torch.float32)  # fmt: skip
    actions = torch.as_tensor(rng.uniform(-1, 1, size=(64, 2)), dtype=torch.float32)
    with torch.no_grad():
        for a, b in zip(sb3.critic(obs, actions), fused.critic(obs, actions), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)


def test_the_batched_adam_step_is_torchs_adam_step() -> None:
    torch.manual_seed(0)
    shapes = [(5, 3), (3,), (1,)]
    ours = [torch.nn.Parameter(torch.randn(s)) for s in shapes]
    theirs = [torch.nn.Parameter(p.detach().clone()) for p in ours]
    # Two optimizers on our side (one stepped once more, as after a critic burn-in), like theirs.
    a, b = BatchedAdam(ours[:2], lr=3e-3), BatchedAdam(ours[2:], lr=1e-2)
    c, d = torch.optim.Adam(theirs[:2], lr=3e-3), torch.optim.Adam(theirs[2:], lr=1e-2)
    for step in range(6):
        grads = [torch.randn(s) for s in shapes]
        for p, q, g in zip(ours, theirs, grads, strict=True):
            p.grad, q.grad = g.clone(), g.clone()
        if step == 0:
            step_together([a])
            c.step()
        else:
            step_together([a, b])
            c.step()
            d.step()
    for p, q in zip(ours, theirs, strict=True):
        torch.testing.assert_close(p, q, rtol=1e-6, atol=1e-7)
    assert float(a.state[ours[0]]["step"]) == 6 and float(b.state[ours[2]]["step"]) == 5


@pytest.mark.parametrize(
    ("cls", "layer_norm"),
    [
        (FusedSAC, False),
        (FusedReferenceSAC, False),
        (FusedReferenceSAC, True),
        (ArrayReferenceSAC, False),
        (ArrayReferenceSAC, True),
    ],  # fmt: skip
)
def test_the_fused_update_fits_the_critics_to_terminal_rewards(
    tmp_path: Path, cls: type, layer_norm: bool
) -> None:
    """Every transition ends its episode with reward 1: each critic's value goes to 1 (with
    LayerNorm critics too, and with the NumPy update)."""
    _, _, _, env = _option_env(tmp_path)
    gym_env = option_gym(env)
    kwargs = {"net_arch": [32, 32], "critic_layer_norm": layer_norm}
    model = cls("MlpPolicy", gym_env, policy_kwargs=kwargs, seed=0,
                learning_rate=3e-3, batch_size=64)  # fmt: skip
    model.set_logger(quiet_logger())
    rng = np.random.default_rng(0)
    dim = gym_env.observation_space.shape[0]
    for _ in range(256):
        obs = rng.normal(size=(1, dim)).astype(np.float32)
        model.replay_buffer.add(obs, obs, rng.uniform(-1, 1, (1, 2)), np.ones(1), np.ones(1),
                                [{}])  # fmt: skip
    model.train(400, 64)
    data = model.replay_buffer.sample(256)
    with torch.no_grad():
        values = model.critic.values(data.observations, data.actions)
    assert values.shape == (2, 256, 1)
    assert float((values - 1.0).abs().mean()) < 0.05


def test_a_fused_policy_saves_and_loads_as_one(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    prof = profile("fast-fused")
    assert prof.update == "fused" and prof.reference
    model = FusedReferenceSAC(
        "MlpPolicy", option_gym(env), policy_kwargs={"net_arch": [16, 16]}, seed=0, anchor=0.2
    )
    with torch.no_grad():
        model.actor.mu.bias.fill_(0.5)
    loaded = load_model(save_model(model, tmp_path / "fused.zip"))
    assert type(loaded) is FusedReferenceSAC and loaded.anchor == 0.2
    assert isinstance(loaded.critic, EnsembleCritic)
    observation = env.reset().observation["observation"]
    np.testing.assert_array_equal(
        deterministic_action(loaded, observation), deterministic_action(model, observation)
    )
    loaded.set_logger(quiet_logger())
    empty = np.zeros((1, observation.size), np.float32)
    loaded.replay_buffer.add(empty, empty, np.zeros((1, 2)), np.zeros(1),
                             np.zeros(1), [{}])  # fmt: skip
    loaded.train(5, 1)  # the optimizers' state came back in the layout they step


def test_a_layer_norm_critic_is_each_critics_linear_layernorm_relu_stack(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    gym_env = option_gym(env)
    kwargs = {"net_arch": [32, 32], "critic_layer_norm": True}
    model = FusedSAC("MlpPolicy", gym_env, policy_kwargs=kwargs, seed=0)
    critic = model.critic
    assert isinstance(critic, EnsembleCritic) and critic.layer_norm
    with torch.no_grad():  # scales and shifts away from 1 and 0, so that they are exercised
        for scale, shift in zip(critic.norm_scales, critic.norm_shifts, strict=True):
            scale.uniform_(0.5, 1.5)
            shift.uniform_(-0.2, 0.2)
    rng = np.random.default_rng(1)
    obs = torch.as_tensor(rng.normal(size=(16, gym_env.observation_space.shape[0])),
                          dtype=torch.float32)  # fmt: skip
    actions = torch.as_tensor(rng.uniform(-1, 1, size=(16, 2)), dtype=torch.float32)
    with torch.no_grad():
        values = critic.values(obs, actions)
        for k in range(critic.n_critics):
            x = torch.cat([obs, actions], dim=1)
            for i in range(2):
                x = x @ critic.weights[i][k] + critic.biases[i][k]
                norm = torch.nn.LayerNorm(32)
                norm.weight.copy_(critic.norm_scales[i][k, 0])
                norm.bias.copy_(critic.norm_shifts[i][k, 0])
                x = torch.relu(norm(x))
            x = x @ critic.weights[2][k] + critic.biases[2][k]
            torch.testing.assert_close(values[k], x, rtol=1e-5, atol=1e-6)
    loaded = load_model(save_model(model, tmp_path / "ln.zip"))
    assert isinstance(loaded.critic, EnsembleCritic) and loaded.critic.layer_norm
    with torch.no_grad():
        torch.testing.assert_close(loaded.critic.values(obs, actions), values)


def test_layer_norm_critics_need_the_fused_update() -> None:
    assert profile("fast-fused", critic_layer_norm=True).critic_layer_norm
    with pytest.raises(ArgumentError, match="critic_layer_norm needs update='fused'"):
        profile("fast-nstep", critic_layer_norm=True)
