"""Critics fitted before the actor moves: a policy's settling and a critic burn-in.

Fine-tuning a policy whose critics never saw its task (the guide follower's zero correction, a
residual policy accepted before any SAC step, one learned elsewhere) starts from critics that
rate every action alike; the actor's first updates then follow their noise and undo the policy
(residual RL's critic burn-in, Johannink et al. 2019). :func:`settle` fits the critics to the
replay buffer with the actor held; :func:`actor_held` holds the actor and the entropy
coefficient while SAC's own loop collects and trains (``LearningProfile.critic_burn_in``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from sharp_mj.learning.profile import SETTLE_CRITIC_STEPS

# A settled policy starts from a narrow exploration: SAC's initial entropy bonus (exploration
# noise of the whole action range) otherwise undoes the policy first.
SETTLE_LOG_STD = -1.5  # initial log standard deviation of the exploration (before the tanh)
SETTLE_ENT_COEF = 0.05  # initial entropy coefficient (SAC's automatic tuning goes on from it)


def quiet_logger() -> Logger:
    """An SB3 logger that writes nothing. ``SAC.learn`` without one of its own configures a
    logger that creates an empty log directory under the temporary directory on every call."""
    return Logger(folder=None, output_formats=[])


class _Held(torch.optim.Adam):
    """An optimizer that takes no step (SB3 still sets its learning rate)."""

    def step(self, closure: Any = None) -> None:  # type: ignore[override]
        return None


def holds_still(optimizer: torch.optim.Optimizer) -> bool:
    """Whether ``optimizer`` is one :func:`actor_held` put in place (its step changes nothing,
    so an update may skip the gradients it would apply)."""
    return isinstance(optimizer, _Held)


@contextmanager
def actor_held(model: SAC) -> Iterator[SAC]:
    """Within the block SAC's updates change the critics only: the actor's and the entropy
    coefficient's optimizers take no step (SB3's and ReferenceSAC's ``train``)."""
    actor_optimizer, ent_optimizer = model.actor.optimizer, model.ent_coef_optimizer
    model.actor.optimizer = _Held(model.actor.parameters())
    if ent_optimizer is not None and model.log_ent_coef is not None:
        model.ent_coef_optimizer = _Held([model.log_ent_coef])
    try:
        yield model
    finally:
        model.actor.optimizer, model.ent_coef_optimizer = actor_optimizer, ent_optimizer


def narrow_exploration(model: SAC) -> SAC:
    """Set the exploration to ``SETTLE_LOG_STD`` whatever the input, and the entropy coefficient
    to ``SETTLE_ENT_COEF``; the actor's mean stays. Returns ``model``."""
    with torch.no_grad():
        log_std = model.actor.log_std
        if isinstance(log_std, torch.nn.Linear):
            log_std.weight.zero_()
            log_std.bias.fill_(SETTLE_LOG_STD)
        if model.log_ent_coef is not None:
            model.log_ent_coef.fill_(math.log(SETTLE_ENT_COEF))
    return model


def settle(model: SAC, batch_size: int, steps: int = SETTLE_CRITIC_STEPS) -> None:
    """Narrow ``model``'s exploration and fit its critics to its replay buffer, actor held."""
    narrow_exploration(model)
    if steps <= 0 or model.replay_buffer is None or model.replay_buffer.size() == 0:
        return
    if not hasattr(model, "_logger"):  # set by ``learn``; training before it needs one
        model.set_logger(quiet_logger())
    with actor_held(model):
        model.train(steps, batch_size)
