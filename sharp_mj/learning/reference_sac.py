"""SAC that keeps its reference policy: a residual option policy's zero correction (the guide
follower) competes with the actor's action by the critics' value.

Fine-tuning from a reference policy with plain SAC lets untrained critics pull the actor away from
it before they know what it is worth; the option's evaluation then falls far below the follower it
started from (docs/option_learning.md). Following IBRL (Hu et al. 2023), :class:`ReferenceSAC`
chooses, per state, between the actor's action and the reference's by the lower of the twin
critics' values: when it acts (so exploration keeps the follower where the actor is not better),
in the TD target (the value of the better of the two next actions), and when the policy is used
(:meth:`select`, which :func:`~sharp_mj.learning.policy_action.deterministic_action` calls). The
actor's own update is SAC's, with an optional ``anchor`` toward the reference, as TD3+BC
(Fujimoto and Gu 2021) keeps an offline actor near its data: the squared distance of the actor's
mean action from the reference, weighted by ``anchor`` times the critics' mean magnitude, so that
the actor leaves the follower only where the critics' gradient outweighs it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

REFERENCE = "zero_correction"  # the reference action: a residual policy's zero correction


def min_q(critic: Any, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """The lower of the twin critics' values, one column."""
    return th.min(th.cat(critic(obs, actions), dim=1), dim=1, keepdim=True)[0]


def select_reference(critic: Any, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """Per row, ``actions`` (in the actor's [-1, 1] space) or the reference (zero) where
    ``critic`` rates the reference higher: :meth:`ReferenceSAC.select`, for a policy network
    without its algorithm (an evaluation worker's)."""
    reference = th.zeros_like(actions)
    better = min_q(critic, obs, actions) >= min_q(critic, obs, reference)
    return th.where(better, actions, reference)


class ReferenceSAC(SAC):
    """SAC with the reference action (a zero residual) chosen wherever the critics rate it
    higher than the actor's."""

    def __init__(self, *args: Any, anchor: float = 0.0, **kwargs: Any) -> None:
        self.anchor = float(anchor)  # before SAC's __init__, which sets the model up
        super().__init__(*args, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        self.reference = REFERENCE  # saved with the model: load_model builds this class again

    def _min_q(self, critic: Any, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return min_q(critic, obs, actions)

    def select(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Per row, ``actions`` (in the actor's [-1, 1] space) or the reference (zero) where the
        critics rate the reference higher."""
        return select_reference(self.critic, obs, actions)

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        action, buffer_action = super()._sample_action(learning_starts, action_noise, n_envs)
        if self.num_timesteps < learning_starts:
            return action, buffer_action
        assert self._last_obs is not None  # set by collect_rollouts before it samples
        with th.no_grad():
            obs, _ = self.policy.obs_to_tensor(self._last_obs)
            assert isinstance(obs, th.Tensor)  # option observations are flat boxes
            chosen = self.select(obs, th.as_tensor(buffer_action, dtype=th.float32)).cpu().numpy()
        return self.policy.unscale_action(chosen), chosen

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """SAC's updates, with the TD target's next value the better of the actor's soft value
        and the reference's value."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        assert self.replay_buffer is not None
        for step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            # SAC's action_log_prob, with the mean kept for the anchor (one actor pass).
            mean, log_std, dist_kwargs = self.actor.get_action_dist_params(data.observations)
            actions_pi, log_prob = self.actor.action_dist.log_prob_from_params(
                mean, log_std, **dist_kwargs
            )
            log_prob = log_prob.reshape(-1, 1)
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                self.ent_coef_optimizer.zero_grad()
                ent_loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor
            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
                soft = self._min_q(self.critic_target, data.next_observations, next_actions)
                soft = soft - ent_coef * next_log_prob.reshape(-1, 1)
                zero = th.zeros_like(next_actions)
                reference = self._min_q(self.critic_target, data.next_observations, zero)
                next_value = th.max(soft, reference)
                discounts = self.gamma if data.discounts is None else data.discounts
                target = data.rewards + (1 - data.dones) * discounts * next_value
            current = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target) for q in current)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()  # type: ignore[union-attr]
            self.critic.optimizer.step()
            q_pi = self._min_q(self.critic, data.observations, actions_pi)
            actor_loss = (ent_coef * log_prob - q_pi).mean()
            if self.anchor > 0.0:
                weight = self.anchor * q_pi.detach().abs().mean()
                actor_loss = actor_loss + weight * th.tanh(mean).pow(2).sum(dim=1).mean()
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()
            if step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._n_updates += gradient_steps


__all__ = ["REFERENCE", "ReferenceSAC", "min_q", "select_reference"]
