"""How reliable a plan's legs must be, and how reliable an evaluation shows one to be.

A composed policy of ``L`` legs (options, each with the handover into it) succeeds with about
the product of its legs' success, so a plan that should succeed with ``P`` asks each leg for
``P ** (1 / L)`` (:func:`leg_target`): 0.9 over 20 legs is 0.9947 per leg. An evaluation with
``k`` successes in ``n`` episodes leaves the posterior ``Beta(k + 1, n - k + 1)`` over the true
success under a uniform prior (:class:`SuccessEstimate`): 20 of 20 has mean 0.955 and a 5 %
quantile of 0.867, so it cannot tell 0.9 from 0.99; :func:`episodes_to_show` says how many
flawless episodes can. docs/planning.md derives the rules the solver applies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.stats import beta

from sharp_mj.core.exceptions import ArgumentError


@dataclass(frozen=True)
class SuccessEstimate:
    """What ``successes`` in ``episodes`` evaluation episodes say about the true success."""

    successes: int
    episodes: int

    def __post_init__(self) -> None:
        if not 0 <= self.successes <= self.episodes:
            raise ArgumentError(
                f"successes must lie in [0, episodes], got {self.successes} of {self.episodes}"
            )

    @classmethod
    def of_rate(cls, rate: float, episodes: int) -> SuccessEstimate:
        """The estimate of a success ``rate`` measured on ``episodes`` episodes."""
        return cls(min(episodes, max(0, round(rate * episodes))), episodes)

    @property
    def mean(self) -> float:
        """The posterior mean ``(k + 1) / (n + 2)``: the probability that the next episode
        succeeds, never 0 or 1 (so ``-ln`` of it is a finite failure cost)."""
        return (self.successes + 1) / (self.episodes + 2)

    def lower(self, confidence: float = 0.95) -> float:
        """The posterior quantile below which the true success lies with ``1 - confidence``."""
        return float(beta.ppf(1.0 - confidence, self.successes + 1, self.failures + 1))

    @property
    def failures(self) -> int:
        return self.episodes - self.successes


def leg_target(plan_success: float, legs: int) -> float:
    """The success each of ``legs`` legs needs for the plan to succeed with ``plan_success``."""
    if not 0.0 < plan_success < 1.0:
        raise ArgumentError(f"plan_success must lie in (0, 1), got {plan_success}")
    if legs < 1:
        raise ArgumentError(f"a plan has at least one leg, got {legs}")
    return float(plan_success ** (1.0 / legs))


def episodes_to_show(target: float) -> int:
    """The fewest flawless episodes whose estimate's mean reaches ``target``:
    ``(n + 1) / (n + 2) >= target``, i.e. ``n >= (2 target - 1) / (1 - target)``."""
    if not 0.0 < target < 1.0:
        raise ArgumentError(f"target must lie in (0, 1), got {target}")
    return max(0, math.ceil((2.0 * target - 1.0) / (1.0 - target) - 1e-9))


__all__ = ["SuccessEstimate", "episodes_to_show", "leg_target"]
