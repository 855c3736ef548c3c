"""The dense pseudo-reward of an option (paper App. C, Def. 9).

``R(x) = r_t`` if ``x`` is in the termination set; ``r_p`` if ``x`` is in an abstract state the
option may not visit (a drift, which also ends the episode); otherwise
``-(d(x, n(x)) + d(n(x), p_n))`` with ``n(x)`` the guide point nearest to ``x`` and ``p_n`` the
guide's last point. Distances are Euclidean in the abstraction's position space, as written in the
paper. The named variant ``"arc_length"`` replaces ``d(n(x), p_n)`` by the remaining arc length of
the guide after ``n(x)``, which does not reward cutting across a winding guide. The variant
``"potential"`` pays the *change* of the arc-length term between consecutive states (potential-based
shaping, Ng et al. 1999: it leaves the optimal policies of the sparse task unchanged), so that a
step toward the termination set earns a positive reward and ending an episode early by drifting
never pays; the environment computes it from consecutive states (:meth:`PseudoReward.potential`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import UnknownNameError
from sharp_mj.options.endpoints import Option
from sharp_mj.options.guide import Guide

REWARD_VARIANTS = ("paper", "arc_length", "potential")
TERMINATION_REWARD = 1000.0  # r_t, the paper's value (Sec. 4)
DRIFT_PENALTY = -100.0  # r_p, the paper's value (Sec. 4)


class RewardEvent(enum.Enum):
    """What the reward case says about the state."""

    PROGRESS = "progress"
    TERMINATED = "terminated"
    DRIFTED = "drifted"


@dataclass(frozen=True, eq=False)
class PseudoReward:
    """Def. 9 for one option and its guide.

    Attributes:
        option: The option.
        guide: Its guide.
        variant: ``"paper"`` or ``"arc_length"``.
        r_t: Reward on reaching the termination set.
        r_p: Reward on drifting into another abstract state.
    """

    option: Option
    guide: Guide
    variant: str = "paper"
    r_t: float = TERMINATION_REWARD
    r_p: float = DRIFT_PENALTY

    def __post_init__(self) -> None:
        if self.variant not in REWARD_VARIANTS:
            raise UnknownNameError("pseudo-reward variant", self.variant, REWARD_VARIANTS)
        points = self.guide.points
        segment = np.linalg.norm(np.diff(points, axis=0), axis=1)
        remaining = np.concatenate([np.cumsum(segment[::-1])[::-1], [0.0]])
        to_end = np.linalg.norm(points - points[-1], axis=1)
        use_arc = self.variant in ("arc_length", "potential")
        object.__setattr__(self, "_to_go", remaining if use_arc else to_end)

    def nearest(self, position: ArrayLike) -> int:
        """Index of ``n(x)``, the guide point nearest to ``position``."""
        p = np.asarray(position, dtype=float)[: self.guide.points.shape[1]]
        d = self.guide.points - p
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def progress_term(self, position: ArrayLike) -> float:
        """``-(d(x, n(x)) + d(n(x), p_n))`` (or the arc-length form)."""
        p = np.asarray(position, dtype=float)[: self.guide.points.shape[1]]
        k = self.nearest(p)
        to_go: NDArray[np.float64] = self._to_go  # type: ignore[attr-defined]
        return -float(np.linalg.norm(p - self.guide.points[k]) + to_go[k])

    def potential(self, position: ArrayLike) -> float:
        """The shaping potential of the ``"potential"`` variant (the arc-length term)."""
        return self.progress_term(position)

    def __call__(self, position: ArrayLike, state: int) -> tuple[float, RewardEvent]:
        """Reward and event for a robot at ``position`` in abstract state ``state``."""
        if self.option.termination.contains(position, state):
            return self.r_t, RewardEvent.TERMINATED
        if state not in self.option.allowed:
            return self.r_p, RewardEvent.DRIFTED
        return self.progress_term(position), RewardEvent.PROGRESS
