"""SAC's twin critics as one ensemble: every layer of all critics in one batched matrix product.

SB3's :class:`~stable_baselines3.common.policies.ContinuousCritic` runs ``n_critics`` separate
networks, so each critic evaluation is ``n_critics`` times as many small kernels; at the widths
option policies use ([64, 64]) the cost of a SAC update is the number of kernels, not their
arithmetic. :class:`EnsembleCritic` holds the same networks (one weight tensor per layer, stacked
over the critics, initialised as :class:`torch.nn.Linear` initialises each) and answers SB3's
critic interface (a tuple of ``n_critics`` Q-value columns), so the rest of SB3 works with it
unchanged. :class:`EnsemblePolicy` is SB3's ``MlpPolicy`` of SAC with it.

With ``layer_norm`` every hidden layer is normalised (with a learned scale and shift per critic)
before its activation, as RLPD's critics are (Ball et al. 2023): it bounds the critics' values
away from the data, which keeps several updates per environment step from diverging.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import SACPolicy
from torch import nn
from torch.nn import functional as F


class EnsembleCritic(BaseModel):
    """``n_critics`` Q-networks ``(observation, action) -> value`` evaluated together.

    Takes the arguments of SB3's ``ContinuousCritic``.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Space,
        action_space: gym.spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = True,
        layer_norm: bool = False,
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
        )
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        self.layer_norm = layer_norm
        self.activation = activation_fn()
        sizes = [features_dim + get_action_dim(action_space), *net_arch, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            weight = th.empty(n_critics, fan_in, fan_out)
            bias = th.empty(n_critics, 1, fan_out)
            for k in range(n_critics):  # nn.Linear's initialisation, per critic
                w = th.empty(fan_out, fan_in)
                nn.init.kaiming_uniform_(w, a=math.sqrt(5))
                weight[k] = w.T
                bound = 1.0 / math.sqrt(fan_in)
                nn.init.uniform_(bias[k], -bound, bound)
            self.weights.append(nn.Parameter(weight))
            self.biases.append(nn.Parameter(bias))
        # A scale and a shift per critic and hidden unit (none without layer_norm).
        self.norm_scales = nn.ParameterList()
        self.norm_shifts = nn.ParameterList()
        for width in net_arch if layer_norm else ():
            self.norm_scales.append(nn.Parameter(th.ones(n_critics, 1, width)))
            self.norm_shifts.append(nn.Parameter(th.zeros(n_critics, 1, width)))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_critics=self.n_critics, layer_norm=self.layer_norm)
        return data

    def values(self, obs: th.Tensor, actions: th.Tensor, *, detach: bool = False) -> th.Tensor:
        """All critics' values, shape ``(n_critics, batch, 1)``; with ``detach``, gradients reach
        the actions but not the critics (the actor's loss)."""
        with th.set_grad_enabled(not self.share_features_extractor and th.is_grad_enabled()):
            assert self.features_extractor is not None  # SB3 passes one to every critic
            features = self.extract_features(obs, self.features_extractor)
        x = th.cat([features, actions], dim=1).expand(self.n_critics, -1, -1)
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            if detach:
                weight, bias = weight.detach(), bias.detach()
            x = th.baddbmm(bias, x, weight)
            if i < last:
                if self.layer_norm:
                    scale, shift = self.norm_scales[i], self.norm_shifts[i]
                    if detach:
                        scale, shift = scale.detach(), shift.detach()
                    x = th.addcmul(shift, F.layer_norm(x, x.shape[-1:]), scale)
                x = self.activation(x)
        return x

    def forward(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        return tuple(self.values(obs, actions).unbind(0))

    def q1_forward(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        return self.values(obs, actions)[0]


class EnsemblePolicy(SACPolicy):
    """SAC's ``MlpPolicy`` with an :class:`EnsembleCritic`; ``critic_layer_norm`` (a policy
    keyword, saved with the model) normalises its hidden layers."""

    def __init__(self, *args: Any, critic_layer_norm: bool = False, **kwargs: Any) -> None:
        self.critic_layer_norm = critic_layer_norm  # read by make_critic, within __init__
        super().__init__(*args, **kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(critic_layer_norm=self.critic_layer_norm)
        return data

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> Any:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return EnsembleCritic(**critic_kwargs, layer_norm=self.critic_layer_norm).to(self.device)


__all__ = ["EnsembleCritic", "EnsemblePolicy"]
