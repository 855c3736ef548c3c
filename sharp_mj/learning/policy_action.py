"""The deterministic action of an option policy, at the cost of its network alone.

Evaluations, handover checks and executions ask an option policy for one action per control
step. ``SAC.predict`` converts and checks the observation and switches the policy to evaluation
mode on every call, walking every module of the actor and both critics; for the small networks
of the option policies that is more than the forward pass itself (docs/benchmarks.md).
:func:`deterministic_action` gives the same action, bit for bit (the
same float32 forward pass of the actor, the same unscaling), and switches the mode only when
training left it on. Any other policy is asked through its ``predict``.

An actor whose output layer has zero weights (a residual policy's zero correction: the guide
follower, see :func:`~sharp_mj.learning.policy.zero_correction`) gives the same action whatever
it observes; :func:`constant_action` tells so, with that action, at the cost of a check of the
layer (a policy being fine-tuned stops being constant with its first update), and a caller may
then skip computing the observation; so it may for a :class:`ConstantPolicy`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3 import SAC
from stable_baselines3.sac.policies import SACPolicy

from sharp_mj.learning.reference_sac import ReferenceSAC, select_reference


class Policy(Protocol):
    """What an option policy must offer (an SB3 model does)."""

    def predict(
        self, observation: NDArray[np.float64], deterministic: bool = ...
    ) -> tuple[Any, Any]: ...


@dataclass(frozen=True, eq=False)
class PolicyNetwork:
    """What acting needs of an SAC model, without its replay buffer and optimizers: the policy
    network, and whether the model chooses against the reference (:class:`ReferenceSAC`). An
    evaluation worker gets this (:func:`portable`) and acts as the model does, bit for bit."""

    policy: SACPolicy
    reference: bool


@dataclass(frozen=True, eq=False)
class ConstantPolicy:
    """A policy whose normalised action is ``action`` whatever it observes: as a residual
    policy, zeros are the guide follower itself (a leg the composed policy plans while it
    executes, which nothing learns)."""

    action: NDArray[np.float64]

    def predict(
        self, observation: NDArray[np.float64], deterministic: bool = True
    ) -> tuple[NDArray[np.float64], None]:
        return self.action.copy(), None


def portable(model: Any) -> Any:
    """What another process needs of ``model`` to act as it does."""
    if isinstance(model, SAC):
        return PolicyNetwork(model.policy, isinstance(model, ReferenceSAC))
    return model


def _network(policy: Any) -> tuple[SACPolicy, bool] | None:
    """The squashed SAC policy network of ``policy`` (an SAC model or a :class:`PolicyNetwork`)
    and whether it chooses against the reference, or ``None`` for any other policy."""
    if isinstance(policy, SAC):
        net, reference = policy.policy, isinstance(policy, ReferenceSAC)
    elif isinstance(policy, PolicyNetwork):
        net, reference = policy.policy, policy.reference
    else:
        return None
    return (net, reference) if net.squash_output else None


def constant_action(policy: Any) -> NDArray[np.float64] | None:
    """The deterministic action of ``policy`` if it does not depend on the observation (an SAC
    actor whose output layer has zero weights), else ``None``. The same action, bit for bit, as
    :func:`deterministic_action` gives for any (finite) observation."""
    if isinstance(policy, ConstantPolicy):
        return policy.action.copy()
    network = _network(policy)
    if network is None or network[0].actor.use_sde:
        return None
    net, reference = network
    mu = net.actor.mu
    if not isinstance(mu, torch.nn.Linear):
        return None
    with torch.no_grad():
        if mu.weight.any():
            return None
        mean = torch.zeros(mu.out_features) if mu.bias is None else mu.bias.detach().clone()
        if reference and mean.any():
            return None  # chosen against the reference by the critics, state by state
        action = torch.tanh(mean).cpu().numpy()
    return np.asarray(net.unscale_action(action.reshape(net.action_space.shape)))


def deterministic_action(policy: Any, observation: NDArray[np.float64]) -> NDArray[np.float64]:
    """``policy.predict(observation, deterministic=True)[0]`` for one (unbatched) observation."""
    network = _network(policy)
    if network is None:
        action, _ = policy.predict(observation, deterministic=True)
        return np.asarray(action)
    net, reference = network
    if net.training:
        net.set_training_mode(False)
    with torch.no_grad():
        x = torch.as_tensor(observation, dtype=torch.float32, device=net.device).reshape(1, -1)
        chosen = net.actor(x, deterministic=True)
        if reference:
            chosen = select_reference(net.critic, x, chosen)
        action = chosen.cpu().numpy()
    return np.asarray(net.unscale_action(action.reshape(net.action_space.shape)))
