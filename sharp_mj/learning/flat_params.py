"""Parameters, gradients and Adam state in one contiguous buffer each, stepped with NumPy.

A SAC update of an option policy steps some twenty small tensors; with one NumPy or torch call
per tensor and operation, Adam's step and the Polyak average cost more than the update's
arithmetic. :class:`FlatParameters` moves a module's parameters (and their gradients) into one
flat float32 buffer, each parameter a view of its slice, so that torch keeps seeing the same
parameters (``load_state_dict`` and the optimizers copy into them in place) while
:func:`adam_step` and :func:`polyak` treat the whole set as one array. An optimizer's state is
moved the same way, in :class:`torch.optim.Adam`'s layout (``step``, ``exp_avg``,
``exp_avg_sq``), so checkpoints and SB3's learning-rate schedule work as with Adam; anything that
replaces a tensor (a loaded optimizer state) is noticed by :meth:`FlatParameters.intact` and
:meth:`FlatAdam.intact`, and the caller flattens again.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray

from sharp_mj.learning.batched_adam import BatchedAdam

Array = NDArray[np.float32]


def _flatten(tensors: Sequence[th.Tensor]) -> tuple[th.Tensor, list[th.Tensor]]:
    """One flat buffer holding ``tensors`` in order, and the views of it shaped like them."""
    flat = th.empty(sum(t.numel() for t in tensors), dtype=th.float32)
    views, offset = [], 0
    for t in tensors:
        view = flat[offset : offset + t.numel()].view_as(t)
        view.copy_(t.detach())
        views.append(view)
        offset += t.numel()
    return flat, views


class FlatParameters:
    """``params`` (float32, on the CPU) as views of one buffer and, with ``grads``, their
    gradients as views of another."""

    def __init__(self, params: Sequence[th.Tensor], *, grads: bool = True) -> None:
        if any(p.dtype != th.float32 or p.device.type != "cpu" for p in params):
            raise TypeError("flat parameters must be float32 CPU tensors")
        self.params = list(params)
        data, views = _flatten(self.params)
        for p, view in zip(self.params, views, strict=True):
            p.data = view
        self.data = data.numpy()
        self.grad: Array | None = None
        grad_pointers: list[int | None] = [None] * len(views)
        if grads:
            grad, grad_views = _flatten([th.zeros_like(p) for p in self.params])
            for p, grad_view in zip(self.params, grad_views, strict=True):
                p.grad = grad_view
            self.grad = grad.numpy()
            grad_pointers = [g.data_ptr() for g in grad_views]
        self._pointers = list(zip([v.data_ptr() for v in views], grad_pointers, strict=True))

    def intact(self) -> bool:
        """Whether every parameter (and gradient) is still its view of the buffers."""
        for p, (pointer, grad_pointer) in zip(self.params, self._pointers, strict=True):
            if p.data_ptr() != pointer:
                return False
            if grad_pointer is not None and (p.grad is None or p.grad.data_ptr() != grad_pointer):
                return False
        return True


class FlatAdam:
    """A :class:`BatchedAdam`'s state of the parameters ``flat`` (its only group) as flat
    buffers; every parameter keeps its own step count, all equal."""

    def __init__(self, optimizer: th.optim.Optimizer, flat: FlatParameters) -> None:
        if not isinstance(optimizer, BatchedAdam) or not optimizer.batchable():
            raise TypeError("flat Adam steps a BatchedAdam without weight decay or AMSGrad")
        if len(optimizer.param_groups) != 1 or {id(p) for p in optimizer.param_groups[0][
                "params"]} != {id(p) for p in flat.params}:  # fmt: skip
            raise ValueError("flat Adam needs an optimizer of exactly the flat parameters")
        self.optimizer, self.flat = optimizer, flat
        states = [optimizer.state[p] for p in flat.params]
        step = float(states[0]["step"]) if states[0] else 0.0
        if any(float(s["step"]) != step for s in states if s) or (any(states) and not all(states)):
            raise ValueError("flat Adam needs one step count for all parameters")
        zeros = [th.zeros_like(p) for p in flat.params]
        averages = [s["exp_avg"] if s else z for s, z in zip(states, zeros, strict=True)]
        squares = [s["exp_avg_sq"] if s else z for s, z in zip(states, zeros, strict=True)]
        exp_avg, avg_views = _flatten(averages)
        exp_avg_sq, sq_views = _flatten(squares)
        steps = [th.tensor(step) for _ in flat.params]
        for p, count, avg, sq in zip(flat.params, steps, avg_views, sq_views, strict=True):
            optimizer.state[p] = {"step": count, "exp_avg": avg, "exp_avg_sq": sq}
        self.count = step
        self.steps = [count.numpy() for count in steps]
        self.exp_avg, self.exp_avg_sq = exp_avg.numpy(), exp_avg_sq.numpy()
        self._tensors = [(id(c), a.data_ptr(), s.data_ptr())
                         for c, a, s in zip(steps, avg_views, sq_views, strict=True)]  # fmt: skip

    def intact(self, optimizer: th.optim.Optimizer) -> bool:
        """Whether ``optimizer`` is this one and its state still the flat buffers."""
        if optimizer is not self.optimizer:
            return False
        for p, (step, avg, sq) in zip(self.flat.params, self._tensors, strict=True):
            state: dict[str, Any] = optimizer.state.get(p, {})
            if not state or id(state["step"]) != step or state["exp_avg"].data_ptr() != avg:
                return False
            if state["exp_avg_sq"].data_ptr() != sq:
                return False
        return True

    def step_once(self) -> None:
        """One Adam step from the gradients in the flat buffer (torch's formula)."""
        group = self.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        self.count += 1.0
        t = self.count
        for count in self.steps:
            count += 1.0
        g, m, v = self.flat.grad, self.exp_avg, self.exp_avg_sq
        assert g is not None
        m += (1.0 - beta1) * (g - m)
        v *= beta2
        v += (1.0 - beta2) * g * g
        denominator = np.sqrt(v)
        denominator /= (1.0 - beta2**t) ** 0.5
        denominator += group["eps"]
        self.flat.data -= (float(group["lr"]) / (1.0 - beta1**t)) * m / denominator


def polyak(target: FlatParameters, source: FlatParameters, tau: float) -> None:
    """``target <- target + tau * (source - target)``, the whole buffer at once."""
    target.data += np.float32(tau) * (source.data - target.data)


__all__ = ["FlatAdam", "FlatParameters", "polyak"]
