"""The wall-clock budget of a solve, and the time it spends per stage."""

from __future__ import annotations

import time


class BudgetExceeded(Exception):
    """The wall-clock budget ran out."""


class Clock:
    """The wall-clock budget of a solve and the time spent per stage."""

    def __init__(self, budget_s: float | None) -> None:
        self.start = time.monotonic()
        self.deadline = None if budget_s is None else self.start + budget_s
        self.times: dict[str, float] = {}

    def timed(self, stage: str, start: float) -> None:
        """Add the time since ``start`` (a ``time.monotonic()`` value) to ``stage``."""
        self.times[stage] = self.times.get(stage, 0.0) + time.monotonic() - start

    def check(self) -> None:
        """Raise :class:`BudgetExceeded` once the budget is spent."""
        if self.deadline is not None and time.monotonic() >= self.deadline:
            raise BudgetExceeded


__all__ = ["BudgetExceeded", "Clock"]
