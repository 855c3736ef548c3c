"""Adam whose steps over several optimizers run as one set of multi-tensor kernels.

A SAC update steps three optimizers (actor, critics, entropy coefficient) over a few small
tensors each; at the sizes of option policies each ``Optimizer.step`` costs ~0.1 ms of Python
around a few microseconds of arithmetic. :func:`step_together` applies Adam's update (the formula
of :class:`torch.optim.Adam`'s multi-tensor implementation, without weight decay or AMSGrad) to
the parameters of all :class:`BatchedAdam` optimizers given, with seven ``torch._foreach_`` calls
in all; each optimizer keeps its own step count, learning rate and state in
:class:`torch.optim.Adam`'s layout, so checkpoints and SB3's learning-rate schedule work as
with Adam. Any other optimizer in the list takes its own step.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch as th


class BatchedAdam(th.optim.Adam):
    """:class:`torch.optim.Adam` that :func:`step_together` can step with others."""

    def batchable(self) -> bool:
        """Whether :func:`step_together` implements this optimizer's settings."""
        return all(
            not g["amsgrad"] and not g["maximize"] and g["weight_decay"] == 0.0
            for g in self.param_groups
        )


def step_together(optimizers: Sequence[th.optim.Optimizer]) -> None:
    """One Adam step of every optimizer in ``optimizers``, the batchable ones together."""
    params: list[th.Tensor] = []
    grads: list[th.Tensor] = []
    exp_avgs: list[th.Tensor] = []
    exp_avg_sqs: list[th.Tensor] = []
    steps: list[th.Tensor] = []
    beta1s: list[float] = []
    beta2s: list[float] = []
    lrs: list[float] = []
    epss: list[float] = []
    for optimizer in optimizers:
        if not isinstance(optimizer, BatchedAdam) or not optimizer.batchable():
            optimizer.step()
            continue
        for group in optimizer.param_groups:
            beta1, beta2 = group["betas"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                state: dict[str, Any] = optimizer.state[p]
                if not state:
                    state["step"] = th.tensor(0.0)
                    state["exp_avg"] = th.zeros_like(p, memory_format=th.preserve_format)
                    state["exp_avg_sq"] = th.zeros_like(p, memory_format=th.preserve_format)
                params.append(p)
                grads.append(p.grad)
                exp_avgs.append(state["exp_avg"])
                exp_avg_sqs.append(state["exp_avg_sq"])
                steps.append(state["step"])
                beta1s.append(beta1)
                beta2s.append(beta2)
                lrs.append(float(group["lr"]))
                epss.append(float(group["eps"]))
    if not params:
        return
    with th.no_grad():
        th._foreach_add_(steps, 1.0)
        counts = [float(s) for s in steps]
        th._foreach_lerp_(exp_avgs, grads, [1.0 - b for b in beta1s])
        th._foreach_mul_(exp_avg_sqs, beta2s)
        th._foreach_addcmul_(exp_avg_sqs, grads, grads, [1.0 - b for b in beta2s])
        step_sizes = [-(lr / (1.0 - b**t)) for lr, b, t in zip(lrs, beta1s, counts, strict=True)]
        root_corrections = [(1.0 - b**t) ** 0.5 for b, t in zip(beta2s, counts, strict=True)]
        denominators = th._foreach_sqrt(exp_avg_sqs)
        th._foreach_div_(denominators, root_corrections)
        th._foreach_add_(denominators, epss)
        th._foreach_addcdiv_(params, exp_avgs, denominators, step_sizes)


__all__ = ["BatchedAdam", "step_together"]
