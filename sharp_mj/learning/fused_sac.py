"""SAC updates with a third of the kernels: one actor pass, ensemble critics, one backward pass.

At the network sizes of option policies ([64, 64], batch 128) an SB3 SAC update costs what its
~100 small kernels and their Python dispatch cost, not their arithmetic. :func:`fused_updates`
computes the same losses as SB3's ``SAC.train`` (and :class:`ReferenceSAC`'s TD target and
anchor) with fewer of them:

* one actor pass over the observations and the next observations together;
* the critics as one :class:`~sharp_mj.learning.ensemble_critic.EnsembleCritic` (both critics in
  each batched matrix product);
* the entropy, critic and actor losses summed and differentiated in one backward pass: the
  actor's loss reads the critics through detached weights, so its gradient reaches the actor
  alone, and the entropy loss reads a detached log-probability, as in SAC;
* one Adam step of all three optimizers (:mod:`sharp_mj.learning.batched_adam`) and one
  multi-tensor Polyak average of the target critics.

The one change to the algorithm: the actor's loss is taken against the critics before this
update's critic step (as in the original SAC implementation, where all losses are computed in
one pass), where SB3 steps the critics first. docs/option_learning.md has the measured effect on
the hard-option benchmark.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.policies import BasePolicy

from sharp_mj.learning.batched_adam import BatchedAdam, step_together
from sharp_mj.learning.ensemble_critic import EnsembleCritic, EnsemblePolicy
from sharp_mj.learning.reference_sac import ReferenceSAC

UPDATE = "fused"  # saved with a model: load_model builds the fused class again


def fused_updates(
    model: SAC, gradient_steps: int, batch_size: int, *, reference: bool, anchor: float = 0.0
) -> None:
    """``gradient_steps`` SAC updates of ``model`` (an :class:`EnsembleCritic` SAC); with
    ``reference``, :class:`ReferenceSAC`'s TD target (the better of the actor's soft value and
    the zero correction's value) and its ``anchor`` toward the zero correction."""
    critic, target_critic, actor = model.critic, model.critic_target, model.actor
    if not isinstance(critic, EnsembleCritic) or not isinstance(target_critic, EnsembleCritic):
        raise TypeError("fused SAC updates need the ensemble critic of EnsemblePolicy")
    model.policy.set_training_mode(True)
    optimizers = [actor.optimizer, critic.optimizer]
    if model.ent_coef_optimizer is not None:
        optimizers.append(model.ent_coef_optimizer)
    model._update_learning_rate(optimizers)
    assert model.replay_buffer is not None
    params: list[th.Tensor] = list(critic.parameters())
    targets: list[th.Tensor] = list(target_critic.parameters())
    log_ent_coef = model.log_ent_coef if model.ent_coef_optimizer is not None else None
    for step in range(gradient_steps):
        data = model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)
        obs, next_obs = data.observations, data.next_observations
        n = obs.shape[0]
        mean, log_std, kwargs = actor.get_action_dist_params(th.cat([obs, next_obs]))
        actions, log_probs = actor.action_dist.log_prob_from_params(mean, log_std, **kwargs)
        actions_pi, log_prob = actions[:n], log_probs[:n].reshape(-1, 1)
        if log_ent_coef is not None:
            ent_coef = th.exp(log_ent_coef.detach())
            assert isinstance(model.target_entropy, float)
            loss = -(log_ent_coef * (log_prob + model.target_entropy).detach()).mean()
        else:
            ent_coef, loss = model.ent_coef_tensor, th.zeros(())
        with th.no_grad():
            next_actions = actions[n:]
            soft_values = target_critic.values(next_obs, next_actions).amin(dim=0)
            next_value = soft_values - ent_coef * log_probs[n:].reshape(-1, 1)
            if reference:
                zero = target_critic.values(next_obs, th.zeros_like(next_actions)).amin(dim=0)
                next_value = th.max(next_value, zero)
            discounts = model.gamma if data.discounts is None else data.discounts
            td_target = data.rewards + (1 - data.dones) * discounts * next_value
        current = critic.values(obs, data.actions)
        loss = loss + 0.5 * (current - td_target).pow(2).mean(dim=(1, 2)).sum()
        q_pi = critic.values(obs, actions_pi, detach=True).amin(dim=0)
        loss = loss + (ent_coef * log_prob - q_pi).mean()
        if anchor > 0.0:
            weight = anchor * q_pi.detach().abs().mean()
            loss = loss + weight * th.tanh(mean[:n]).pow(2).sum(dim=1).mean()
        for optimizer in optimizers:
            optimizer.zero_grad(set_to_none=True)
        loss.backward()
        step_together(optimizers)
        if step % model.target_update_interval == 0:
            with th.no_grad():
                th._foreach_lerp_(targets, params, model.tau)
    model._n_updates += gradient_steps


def _setup_fused(model: SAC, setup: Callable[[], None]) -> None:
    """The model's ``setup`` with :class:`BatchedAdam` for the actor, the critics and the
    entropy coefficient."""
    model.policy_kwargs.setdefault("optimizer_class", BatchedAdam)
    setup()
    if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
        model.ent_coef_optimizer = BatchedAdam([model.log_ent_coef], lr=model.lr_schedule(1))
    model.update = UPDATE  # type: ignore[attr-defined]


class FusedSAC(SAC):
    """SB3's SAC with :func:`fused_updates` and the ensemble critic."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": EnsemblePolicy}

    def _setup_model(self) -> None:
        _setup_fused(self, super()._setup_model)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        fused_updates(self, gradient_steps, batch_size, reference=False)


class FusedReferenceSAC(ReferenceSAC):
    """:class:`ReferenceSAC` with :func:`fused_updates` and the ensemble critic."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": EnsemblePolicy}

    def _setup_model(self) -> None:
        _setup_fused(self, super()._setup_model)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        fused_updates(self, gradient_steps, batch_size, reference=True, anchor=self.anchor)


def fused_class(reference: bool) -> type[SAC]:
    """The fused SAC class, with or without the reference policy."""
    return FusedReferenceSAC if reference else FusedSAC


__all__ = ["UPDATE", "FusedReferenceSAC", "FusedSAC", "fused_class", "fused_updates"]
