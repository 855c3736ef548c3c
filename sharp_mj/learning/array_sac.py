"""SAC updates in NumPy: the fused update's losses, differentiated by hand, on the model's own
parameters.

At the sizes of option policies ([64, 64], batch 128) a torch update costs its kernels' dispatch
more than their arithmetic, and under the portable numerics profile (docs/reproducibility.md)
torch's matrix products run through MKL's compatible branch, slower than NumPy's OpenBLAS for
the same products (docs/benchmarks.md). :func:`array_updates` computes
the losses of :func:`~sharp_mj.learning.fused_sac.fused_updates` (one actor pass over the
observations and next observations, the critics as one ensemble, the actor's loss against the
critics before this update's critic step) and their gradients with NumPy, on float32 views of
the torch parameters, writes the gradients into the parameters' ``.grad`` and steps the
optimizers that are not held with Adam's formula over flat buffers
(:mod:`sharp_mj.learning.flat_params`). The model stays an SB3 model: it acts, saves and loads
as before.

The one difference from the fused update is the exploration noise of the update's actions:
drawn from the model's own ``numpy.random.Generator`` (seeded with the model's seed), not from
torch's generator.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sharp_mj.learning.array_networks import (
    ActorArrays,
    Array,
    CriticArrays,
    actor_backward,
    actor_forward,
    critic_backward,
    critic_forward,
    grad_view,
    min_over_critics,
    view,
)
from sharp_mj.learning.critic_fit import holds_still
from sharp_mj.learning.ensemble_critic import EnsembleCritic, EnsemblePolicy
from sharp_mj.learning.flat_params import FlatAdam, FlatParameters, polyak
from sharp_mj.learning.fused_sac import FusedReferenceSAC, FusedSAC

UPDATE = "array"  # saved with a model: load_model builds the array class again


class ArrayUpdate:
    """One model's update arrays: its actor, critics, target critics and entropy coefficient
    as flat buffers (:class:`~sharp_mj.learning.flat_params.FlatParameters`), the layers as
    views of them, and the optimizers' flat Adam state. :meth:`of` keeps one per model."""

    def __init__(self, model: SAC, *, reference: bool, anchor: float = 0.0) -> None:
        critic, target_critic, actor = model.critic, model.critic_target, model.actor
        if not isinstance(critic, EnsembleCritic) or not isinstance(target_critic, EnsembleCritic):
            raise TypeError("array SAC updates need the ensemble critic of EnsemblePolicy")
        self.model, self.reference, self.anchor = model, reference, anchor
        self.flats = {
            "actor": FlatParameters(list(actor.parameters())),
            "critic": FlatParameters(list(critic.parameters())),
            "target": FlatParameters(list(target_critic.parameters()), grads=False),
        }
        self.ent_grad: Array | None = None
        if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
            self.flats["entropy"] = FlatParameters([model.log_ent_coef])
            self.ent_grad = self.flats["entropy"].grad
        self.actor, self.actor_grads = ActorArrays.of(actor), ActorArrays.of(actor, grad_view)
        self.critic, self.critic_grads = CriticArrays.of(critic), CriticArrays.of(critic, grad_view)
        self.target = CriticArrays.of(target_critic)
        self._adams: dict[str, FlatAdam] = {}

    @classmethod
    def of(cls, model: SAC, *, reference: bool, anchor: float = 0.0) -> ArrayUpdate:
        """The model's update arrays, made again where anything replaced a parameter."""
        update = getattr(model, "_array_update", None)
        if not (
            isinstance(update, cls)
            and update.model is model
            and (update.reference, update.anchor) == (reference, anchor)
            and all(flat.intact() for flat in update.flats.values())
        ):
            update = cls(model, reference=reference, anchor=anchor)
            model._array_update = update  # type: ignore[attr-defined]
        return update

    def step(self, tau: float | None) -> None:
        """One Adam step of every optimizer that is not held, from the gradients written;
        with ``tau``, the target critics' Polyak average after it."""
        model = self.model
        optimizers: dict[str, th.optim.Optimizer] = {
            "actor": model.actor.optimizer,
            "critic": model.critic.optimizer,
        }
        if "entropy" in self.flats and model.ent_coef_optimizer is not None:
            optimizers["entropy"] = model.ent_coef_optimizer
        for key, optimizer in optimizers.items():
            if holds_still(optimizer):
                continue
            adam = self._adams.get(key)
            if adam is None or not adam.intact(optimizer):
                adam = self._adams[key] = FlatAdam(optimizer, self.flats[key])
            adam.step_once()
        if tau is not None:
            polyak(self.flats["target"], self.flats["critic"], tau)

    @property
    def action_dim(self) -> int:
        return int(self.actor.mean[1].shape[0])

    def gradients(self, data: ReplayBufferSamples, noise: Array, *, actor: bool = True) -> None:
        """The fused update's gradients for the batch ``data`` and the exploration ``noise``
        (two rows per transition: its observation's, then its next observation's), into the
        parameters' ``.grad``; without ``actor``, the critics' alone."""
        model = self.model
        obs, next_obs = view(data.observations), view(data.next_observations)
        n, dim = obs.shape
        pi = actor_forward(self.actor, np.concatenate([obs, next_obs]), noise)
        log_prob = pi.log_prob[:n]
        if self.ent_grad is not None:
            assert model.log_ent_coef is not None and isinstance(model.target_entropy, float)
            ent_coef = math.exp(float(model.log_ent_coef.detach()))
            self.ent_grad[...] = -(log_prob + model.target_entropy).mean()
        else:
            ent_coef = float(model.ent_coef_tensor)
        next_actions = pi.actions[n:]
        target = critic_forward(self.target, np.concatenate([next_obs, next_actions], axis=1))
        next_value = min_over_critics(target.values)[0] - ent_coef * pi.log_prob[n:, None]
        if self.reference:
            zeros = np.zeros_like(next_actions)
            rated = critic_forward(self.target, np.concatenate([next_obs, zeros], axis=1))
            next_value = np.maximum(next_value, min_over_critics(rated.values)[0])
        discounts = model.gamma if data.discounts is None else view(data.discounts)
        td_target = view(data.rewards) + (1 - view(data.dones)) * discounts * next_value
        current = critic_forward(self.critic, np.concatenate([obs, view(data.actions)], axis=1))
        if actor:  # the actor's loss reads the critics before their step
            rated_pi = critic_forward(self.critic, np.concatenate([obs, pi.actions[:n]], axis=1))
            q_pi, which = min_over_critics(rated_pi.values)
        d_values = ((current.values - td_target) / n).astype(np.float32)
        critic_backward(self.critic, current, d_values, self.critic_grads)
        if not actor:
            return
        chosen = np.arange(rated_pi.values.shape[0])[:, None, None] == which[None]
        d_x = critic_backward(self.critic, rated_pi, chosen * np.float32(-1.0 / n), None)
        assert d_x is not None
        d_mean = None
        if self.anchor > 0.0:
            weight = self.anchor * float(np.abs(q_pi).mean())
            t = np.tanh(pi.mean[:n])
            d_mean = (weight / n) * 2.0 * t * (1.0 - t * t)
        d_log_prob = np.full(n, ent_coef / n, dtype=np.float32)
        actor_backward(self.actor, self.actor_grads, pi, n, d_x[:, dim:], d_log_prob, d_mean)


def array_updates(
    model: SAC, gradient_steps: int, batch_size: int, *, reference: bool, anchor: float = 0.0
) -> None:
    """``gradient_steps`` SAC updates of ``model`` (an :class:`EnsembleCritic` SAC), computed
    in NumPy; ``reference`` and ``anchor`` as in
    :func:`~sharp_mj.learning.fused_sac.fused_updates`."""
    update = ArrayUpdate.of(model, reference=reference, anchor=anchor)
    model.policy.set_training_mode(True)
    optimizers = [model.actor.optimizer, model.critic.optimizer]
    if model.ent_coef_optimizer is not None:
        optimizers.append(model.ent_coef_optimizer)
    model._update_learning_rate(optimizers)
    assert model.replay_buffer is not None
    rng = getattr(model, "_array_rng", None)
    if rng is None:
        rng = model._array_rng = np.random.default_rng(model.seed)  # type: ignore[attr-defined]
    actor_moves = not holds_still(model.actor.optimizer)
    for step in range(gradient_steps):
        data = model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)
        noise = rng.standard_normal((2 * len(data.rewards), update.action_dim), dtype=np.float32)
        update.gradients(data, noise, actor=actor_moves)
        update.step(model.tau if step % model.target_update_interval == 0 else None)
    model._n_updates += gradient_steps


class _ArrayUpdates:
    """What both array classes add to their fused class: the update's name, saved with the
    model, and the update's own state left out of the saved file."""

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": EnsemblePolicy}

    def _setup_model(self) -> None:
        super()._setup_model()  # type: ignore[misc]
        self.update = UPDATE

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_array_rng", "_array_update"]  # type: ignore[misc]


class ArraySAC(_ArrayUpdates, FusedSAC):
    """SB3's SAC with :func:`array_updates` and the ensemble critic."""

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        array_updates(self, gradient_steps, batch_size, reference=False)


class ArrayReferenceSAC(_ArrayUpdates, FusedReferenceSAC):
    """:class:`~sharp_mj.learning.reference_sac.ReferenceSAC` with :func:`array_updates`."""

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        array_updates(self, gradient_steps, batch_size, reference=True, anchor=self.anchor)


def array_class(reference: bool) -> type[SAC]:
    """The array SAC class, with or without the reference policy."""
    return ArrayReferenceSAC if reference else ArraySAC


__all__ = [
    "UPDATE",
    "ArrayReferenceSAC",
    "ArraySAC",
    "ArrayUpdate",
    "array_class",
    "array_updates",
]
