"""The NumPy SAC update: its gradients are torch autograd's of the fused update's losses (that
it fits the critics is tested with the fused update's), and an array policy saves and loads as
what it is."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import SAC
from torch.distributions import Normal

from sharp_mj.learning.array_sac import ArrayReferenceSAC, ArraySAC, ArrayUpdate
from sharp_mj.learning.batched_adam import BatchedAdam
from sharp_mj.learning.critic_fit import actor_held
from sharp_mj.learning.ensemble_critic import EnsembleCritic
from sharp_mj.learning.flat_params import FlatAdam, FlatParameters
from sharp_mj.learning.policy import load_model, option_gym, quiet_logger, save_model
from sharp_mj.learning.policy_action import deterministic_action
from sharp_mj.learning.profile import profile
from tests.test_reference_sac import _option_env


def _filled(model: SAC, transitions: int, *, terminal: float = 0.3) -> SAC:
    """``model`` with a replay buffer of random transitions (a share of them terminal)."""
    model.set_logger(quiet_logger())
    rng = np.random.default_rng(3)
    dim = model.observation_space.shape[0]  # type: ignore[index]
    for _ in range(transitions):
        obs = rng.normal(size=(1, dim)).astype(np.float32)
        nxt = rng.normal(size=(1, dim)).astype(np.float32)
        model.replay_buffer.add(obs, nxt, rng.uniform(-1, 1, (1, 2)), rng.normal(size=1),  # type: ignore[union-attr]
                                (rng.random(1) < terminal).astype(float), [{}])  # fmt: skip
    return model


def _fused_loss(model: SAC, data: object, noise: torch.Tensor, *, reference: bool,
                anchor: float) -> torch.Tensor:  # fmt: skip
    """The losses of ``fused_updates`` for the batch ``data``, with the exploration ``noise``
    given (torch's autograd differentiates this)."""
    actor, critic, target = model.actor, model.critic, model.critic_target
    obs, next_obs = data.observations, data.next_observations  # type: ignore[attr-defined]
    n = obs.shape[0]
    mean, log_std, _ = actor.get_action_dist_params(torch.cat([obs, next_obs]))
    gaussian = mean + log_std.exp() * noise
    actions = torch.tanh(gaussian)
    log_probs = Normal(mean, log_std.exp()).log_prob(gaussian).sum(dim=1)
    log_probs = log_probs - torch.log(1 - actions**2 + 1e-6).sum(dim=1)
    log_prob = log_probs[:n].reshape(-1, 1)
    ent_coef = torch.exp(model.log_ent_coef.detach())
    loss = -(model.log_ent_coef * (log_prob + model.target_entropy).detach()).mean()
    with torch.no_grad():
        next_value = target.values(next_obs, actions[n:]).amin(dim=0)
        next_value = next_value - ent_coef * log_probs[n:].reshape(-1, 1)
        if reference:
            zero = target.values(next_obs, torch.zeros_like(actions[n:])).amin(dim=0)
            next_value = torch.max(next_value, zero)
        discounts = model.gamma if data.discounts is None else data.discounts  # type: ignore[attr-defined]
        td = data.rewards + (1 - data.dones) * discounts * next_value  # type: ignore[attr-defined]
    current = critic.values(obs, data.actions)  # type: ignore[attr-defined]
    loss = loss + 0.5 * (current - td).pow(2).mean(dim=(1, 2)).sum()
    q_pi = critic.values(obs, actions[:n], detach=True).amin(dim=0)
    loss = loss + (ent_coef * log_prob - q_pi).mean()
    if anchor > 0.0:
        loss = (
            loss + anchor * q_pi.detach().abs().mean() * torch.tanh(mean[:n]).pow(2).sum(1).mean()
        )
    return loss


@pytest.mark.parametrize(
    ("cls", "layer_norm", "anchor"),
    [(ArraySAC, False, 0.0), (ArrayReferenceSAC, True, 0.0), (ArrayReferenceSAC, False, 0.4)],
)
def test_the_gradients_are_autograds_of_the_fused_losses(
    tmp_path: Path, cls: type, layer_norm: bool, anchor: float
) -> None:
    _, _, _, env = _option_env(tmp_path)
    kwargs = {"net_arch": [32, 32], "critic_layer_norm": layer_norm}
    extra = {"anchor": anchor} if anchor else {}
    model = _filled(cls("MlpPolicy", option_gym(env), policy_kwargs=kwargs, seed=0, **extra), 200)
    with torch.no_grad():  # away from the initial values, so that every term is exercised
        model.log_ent_coef.fill_(-1.0)
        model.actor.log_std.bias.uniform_(-1.0, 0.5)
        for scale, shift in zip(model.critic.norm_scales, model.critic.norm_shifts, strict=True):
            scale.uniform_(0.5, 1.5)
            shift.uniform_(-0.2, 0.2)
        for p, q in zip(model.critic_target.parameters(), model.critic.parameters(), strict=True):
            p.copy_(q + 0.05 * torch.randn_like(q))
    data = model.replay_buffer.sample(64)
    noise = np.random.default_rng(5).standard_normal((128, 2)).astype(np.float32)
    reference = cls is ArrayReferenceSAC
    ArrayUpdate(model, reference=reference, anchor=anchor).gradients(data, noise)
    params = [*model.actor.parameters(), *model.critic.parameters(), model.log_ent_coef]
    ours = [p.grad.clone() for p in params]
    for p in params:
        p.grad = None
    _fused_loss(model, data, torch.as_tensor(noise), reference=reference, anchor=anchor).backward()
    for p, g in zip(params, ours, strict=True):
        torch.testing.assert_close(g, p.grad, rtol=2e-4, atol=2e-6)


def test_an_update_with_the_actor_held_changes_the_critics_only(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    model = _filled(ArrayReferenceSAC("MlpPolicy", option_gym(env), policy_kwargs={
        "net_arch": [16, 16]}, seed=0), 100)  # fmt: skip
    actor = [p.detach().clone() for p in model.actor.parameters()]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    with actor_held(model):
        model.train(3, 32)
    assert all(torch.equal(a, p) for a, p in zip(actor, model.actor.parameters(), strict=True))
    assert not any(
        torch.equal(c, p) for c, p in zip(critic, model.critic.parameters(), strict=True)
    )


def test_an_array_policy_saves_and_loads_as_one(tmp_path: Path) -> None:
    _, _, _, env = _option_env(tmp_path)
    prof = profile("fast-ln-array")
    assert prof.update == "array" and prof.reference
    model = ArrayReferenceSAC(
        "MlpPolicy", option_gym(env), policy_kwargs={"net_arch": [16, 16]}, seed=0, anchor=0.2
    )
    _filled(model, 10).train(2, 4)
    loaded = load_model(save_model(model, tmp_path / "array.zip"))
    assert type(loaded) is ArrayReferenceSAC and loaded.anchor == 0.2
    assert isinstance(loaded.critic, EnsembleCritic)
    observation = env.reset().observation["observation"]
    np.testing.assert_array_equal(
        deterministic_action(loaded, observation), deterministic_action(model, observation)
    )
    _filled(loaded, 10).train(2, 4)  # the optimizers' state came back in the layout they step


def test_the_flat_adam_step_is_torchs_adam_step() -> None:
    """Over flat buffers, from the state torch's Adam left (as after a loaded checkpoint)."""
    torch.manual_seed(0)
    shapes = [(5, 3), (3,), (2, 1, 4)]
    ours = [torch.nn.Parameter(torch.randn(s)) for s in shapes]
    theirs = [torch.nn.Parameter(p.detach().clone()) for p in ours]
    mine, reference = BatchedAdam(ours, lr=3e-3), torch.optim.Adam(theirs, lr=3e-3)
    for _ in range(2):
        for p, q in zip(ours, theirs, strict=True):
            p.grad = torch.randn(p.shape)
            q.grad = p.grad.clone()
        mine.step()
        reference.step()
    flat = FlatParameters(ours)
    adam = FlatAdam(mine, flat)
    for _ in range(4):
        for p, q in zip(ours, theirs, strict=True):
            p.grad.copy_(torch.randn(p.shape))  # type: ignore[union-attr]
            q.grad = p.grad.clone()  # type: ignore[union-attr]
        adam.step_once()
        reference.step()
    for p, q in zip(ours, theirs, strict=True):
        torch.testing.assert_close(p, q, rtol=1e-6, atol=1e-7)
    assert flat.intact() and adam.intact(mine)
    assert all(float(mine.state[p]["step"]) == 6 for p in ours)
    mine.load_state_dict(copy.deepcopy(mine.state_dict()))  # a loaded state: new tensors
    assert not adam.intact(mine)
