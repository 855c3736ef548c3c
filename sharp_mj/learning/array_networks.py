"""An SB3 SAC actor and an ensemble critic as NumPy arrays: forward passes and their gradients.

The layers are float32 views of the torch parameters (:class:`ActorArrays`, :class:`CriticArrays`),
so that :mod:`sharp_mj.learning.array_sac` can compute a SAC update's losses and gradients with
NumPy and leave the model a torch model. Each backward function is the chain rule of its forward
pass written out (ReLU, layer norm, the tanh-squashed Gaussian of SB3's actor);
tests/test_array_sac.py checks them against torch's autograd.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN, Actor
from torch import nn

from sharp_mj.learning.ensemble_critic import EnsembleCritic

LN_EPS = 1e-5  # torch.nn.functional.layer_norm's default
SQUASH_EPS = 1e-6  # SB3's SquashedDiagGaussianDistribution
HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
Array = NDArray[np.float32]


def view(tensor: th.Tensor) -> Array:
    """A NumPy view of a CPU float32 tensor's memory (writes go to the tensor)."""
    return tensor.detach().numpy()


def grad_view(parameter: th.Tensor) -> Array:
    """A NumPy view of the parameter's gradient (allocated if it has none)."""
    if parameter.grad is None:
        parameter.grad = th.zeros_like(parameter)
    return parameter.grad.numpy()


@dataclass(frozen=True)
class ActorArrays:
    """An SB3 SAC actor's layers as arrays (torch's ``(out, in)`` weights): the hidden ReLU
    layers, then the mean and log-std heads."""

    hidden: tuple[tuple[Array, Array], ...]
    mean: tuple[Array, Array]
    log_std: tuple[Array, Array]

    @classmethod
    def of(cls, actor: Actor, take: Callable[[th.Tensor], Array] = view) -> ActorArrays:
        layers = list(actor.latent_pi)
        linear = [m for m in layers if isinstance(m, nn.Linear)]
        if not isinstance(actor.features_extractor, FlattenExtractor) or actor.use_sde:
            raise TypeError("array SAC updates need a flat observation and no gSDE")
        if any(not isinstance(m, nn.Linear | nn.ReLU) for m in layers):
            raise TypeError("array SAC updates need an actor of linear layers and ReLUs")
        if not isinstance(actor.mu, nn.Linear) or not isinstance(actor.log_std, nn.Linear):
            raise TypeError("array SAC updates need linear mean and log-std heads")
        return cls(
            tuple((take(m.weight), take(m.bias)) for m in linear),
            (take(actor.mu.weight), take(actor.mu.bias)),
            (take(actor.log_std.weight), take(actor.log_std.bias)),
        )

    def arrays(self) -> list[Array]:
        return [a for pair in (*self.hidden, self.mean, self.log_std) for a in pair]


@dataclass(frozen=True)
class CriticArrays:
    """An :class:`EnsembleCritic`'s stacked ``(critics, in, out)`` weights, ``(critics, 1, out)``
    biases and, with layer norm, the hidden layers' scales and shifts."""

    weights: tuple[Array, ...]
    biases: tuple[Array, ...]
    scales: tuple[Array, ...]
    shifts: tuple[Array, ...]

    @classmethod
    def of(cls, critic: EnsembleCritic, take: Callable[[th.Tensor], Array] = view) -> CriticArrays:
        if not isinstance(critic.activation, nn.ReLU):
            raise TypeError("array SAC updates need ReLU critics")
        if not isinstance(critic.features_extractor, FlattenExtractor):
            raise TypeError("array SAC updates need a flat observation")
        return cls(
            tuple(take(w) for w in critic.weights),
            tuple(take(b) for b in critic.biases),
            tuple(take(s) for s in critic.norm_scales),
            tuple(take(s) for s in critic.norm_shifts),
        )

    def arrays(self) -> list[Array]:
        return [*self.weights, *self.biases, *self.scales, *self.shifts]


@dataclass
class ActorPass:
    """What the backward pass needs of an actor pass over some rows."""

    inputs: list[Array]  # each hidden layer's input
    active: list[NDArray[np.bool_]]  # where each hidden layer's ReLU passes
    mean: Array
    log_std: Array
    in_range: NDArray[np.bool_]  # where the log-std was not clamped
    noise: Array
    actions: Array  # tanh of the Gaussian actions
    log_prob: Array  # (rows,)


def actor_forward(net: ActorArrays, obs: Array, noise: Array) -> ActorPass:
    """The actor's squashed Gaussian actions for ``noise`` and their log-probabilities."""
    h, inputs, active = obs, [], []
    for w, b in net.hidden:
        z = h @ w.T + b
        inputs.append(h)
        active.append(z > 0)
        h = np.maximum(z, 0)
    mean = h @ net.mean[0].T + net.mean[1]
    raw = h @ net.log_std[0].T + net.log_std[1]
    log_std = np.clip(raw, LOG_STD_MIN, LOG_STD_MAX)
    actions = np.tanh(mean + np.exp(log_std) * noise)
    gaussian = (-0.5 * noise * noise - log_std - HALF_LOG_2PI).sum(axis=1)
    log_prob = gaussian - np.log(1.0 - actions * actions + SQUASH_EPS).sum(axis=1)
    in_range = (raw > LOG_STD_MIN) & (raw < LOG_STD_MAX)
    inputs.append(h)
    return ActorPass(inputs, active, mean, log_std, in_range, noise, actions, log_prob)


def actor_backward(
    net: ActorArrays,
    grads: ActorArrays,
    p: ActorPass,
    rows: int,
    d_actions: Array,
    d_log_prob: Array,
    d_mean: Array | None = None,
) -> None:
    """Gradients of a loss of the first ``rows`` rows of pass ``p`` into ``grads``, from its
    gradients with respect to their actions, log-probabilities and (optionally) means."""
    a, noise, log_std = p.actions[:rows], p.noise[:rows], p.log_std[:rows]
    slope = 1.0 - a * a
    du = d_actions * slope + d_log_prob[:, None] * (2.0 * a * slope / (slope + SQUASH_EPS))
    dm = du if d_mean is None else du + d_mean
    ds = (du * np.exp(log_std) * noise - d_log_prob[:, None]) * p.in_range[:rows]
    h = p.inputs[-1][:rows]
    for (dw, db), g in ((grads.mean, dm), (grads.log_std, ds)):
        np.matmul(g.T, h, out=dw)
        np.sum(g, axis=0, out=db)
    dh = dm @ net.mean[0] + ds @ net.log_std[0]
    for i in reversed(range(len(net.hidden))):
        dz = dh * p.active[i][:rows]
        dw, db = grads.hidden[i]
        np.matmul(dz.T, p.inputs[i][:rows], out=dw)
        np.sum(dz, axis=0, out=db)
        if i:
            dh = dz @ net.hidden[i][0]


@dataclass
class CriticPass:
    """What the backward pass needs of an ensemble pass."""

    inputs: list[Array]  # each layer's input: (rows, in) for the first, (critics, rows, in) after
    normed: list[Array | None]
    inv_std: list[Array | None]
    active: list[NDArray[np.bool_]]
    values: Array  # (critics, rows, 1)


def critic_forward(net: CriticArrays, x: Array) -> CriticPass:
    """All critics' values of the rows ``x`` (observations and actions side by side)."""
    h: Array = x
    inputs: list[Array] = []
    normed: list[Array | None] = []
    inv_std: list[Array | None] = []
    active: list[NDArray[np.bool_]] = []
    last = len(net.weights) - 1
    for i, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        inputs.append(h)
        z = np.matmul(h, w) + b
        if i == last:
            return CriticPass(inputs, normed, inv_std, active, z)
        if net.scales:
            centred = z - z.mean(axis=-1, keepdims=True)
            inv = 1.0 / np.sqrt((centred * centred).mean(axis=-1, keepdims=True) + LN_EPS)
            y = centred * inv
            z = y * net.scales[i] + net.shifts[i]
            normed.append(y)
            inv_std.append(inv)
        else:
            normed.append(None)
            inv_std.append(None)
        active.append(z > 0)
        h = np.maximum(z, 0)
    raise ValueError("a critic needs at least one layer")


def critic_backward(
    net: CriticArrays, p: CriticPass, d_values: Array, grads: CriticArrays | None
) -> Array | None:
    """Backpropagate ``d_values`` (critics, rows, 1): weight gradients into ``grads`` (if any);
    without ``grads``, the gradient with respect to the inputs ``x`` (summed over critics)."""
    g = d_values
    for i in reversed(range(len(net.weights))):
        if i < len(net.weights) - 1:
            g = g * p.active[i]
            y, inv = p.normed[i], p.inv_std[i]
            if y is not None and inv is not None:
                if grads is not None:
                    np.sum(g * y, axis=1, keepdims=True, out=grads.scales[i])
                    np.sum(g, axis=1, keepdims=True, out=grads.shifts[i])
                dy = g * net.scales[i]
                g = inv * (
                    dy - dy.mean(axis=-1, keepdims=True) - y * (dy * y).mean(axis=-1, keepdims=True)
                )
        h = p.inputs[i]
        if grads is not None:
            np.matmul(np.swapaxes(h, -1, -2), g, out=grads.weights[i])
            np.sum(g, axis=1, keepdims=True, out=grads.biases[i])
            if i == 0:
                return None
        g = np.matmul(g, np.swapaxes(net.weights[i], -1, -2))
    return g.sum(axis=0)


def min_over_critics(values: Array) -> tuple[Array, NDArray[np.intp]]:
    """The lowest critic's value per row, and which critic it is."""
    which = values.argmin(axis=0)
    return np.take_along_axis(values, which[None], axis=0)[0], which


__all__ = [
    "ActorArrays",
    "ActorPass",
    "CriticArrays",
    "CriticPass",
    "actor_backward",
    "actor_forward",
    "critic_backward",
    "critic_forward",
    "grad_view",
    "min_over_critics",
    "view",
]
