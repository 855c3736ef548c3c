"""What A* charges for an option (paper Sec. 3.3, with a failure cost and calibrated estimates).

The paper's A* costs a learned option its mean steps and an unlearned one the Euclidean distance
between its set centres in steps. Two things are added here:

- **A failure cost.** A learned option costs ``failure_cost * -ln(p)`` steps more
  (:func:`planning_cost`), ``p`` being the posterior mean success of the weakest of its own
  evaluation and those from its predecessors' arrivals (:func:`estimate`), so that a route
  through reliable options wins over a slightly shorter one through an unreliable option, and
  a plan's failure costs add up to ``failure_cost * -ln`` of its expected success. The mean
  carries the evaluation's uncertainty: 20 of 20 episodes cost 46 steps at a failure cost of
  1000, 100 of 100 cost 10 (:mod:`sharp_mj.planning.reliability`). One learned below its
  target (:data:`RELIABLE_SUCCESS`, or the plan's derived leg target) calls for a new plan
  (``Replanning.replan_after``).
- **Estimates on the learned options' scale.** An unlearned option costs its estimate times the
  median ratio of mean steps to estimate of the map's learned options, plus their mean failure
  cost (:func:`unlearned_estimate`): learned costs are about twice the estimate for the Husky,
  and an estimate carries no failure cost, so a new plan made with learned costs would go
  through options nobody has learned.

:func:`plan_avoiding` keeps an unreliable option that a plan went around out of later plans.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from sharp_mj.learning.library import RECORDED_EPISODES_DEFAULT, LibraryEntry
from sharp_mj.options.endpoints import Option
from sharp_mj.planning.high_level_plan import MIN_LEARNED_FOR_SCALE, HighLevelPlan, estimate_scale
from sharp_mj.planning.reliability import SuccessEstimate

RELIABLE_SUCCESS = 0.9  # an option learned below this triggers a new plan (failure_cost > 0)


def reliability(entry: LibraryEntry) -> float:
    """An option's measured success: the lowest of its own evaluation and its evaluations from
    the states predecessors hand over (not the highest: an option that is unreliable on its own
    fails in executions too; docs/planning.md)."""
    handed = [float(h.get("success_rate", 1.0)) for h in entry.handovers.values()]
    return min([entry.success_rate, *handed])


def estimate(entry: LibraryEntry) -> SuccessEstimate:
    """What an option's evaluations show of its success: the estimate with the lowest mean of
    its own evaluation and its evaluations from the states predecessors hand over."""
    estimates = [own_estimate(entry)]
    estimates += [
        SuccessEstimate.of_rate(
            float(h.get("success_rate", 1.0)), _episodes(int(h.get("episodes", 0)))
        )
        for h in entry.handovers.values()
        if h.get("arrivals", 1)  # a check without arrivals measured nothing
    ]
    return min(estimates, key=lambda e: e.mean)


def own_estimate(entry: LibraryEntry) -> SuccessEstimate:
    """What an option's own evaluation (from its initiation set) shows of its success."""
    return SuccessEstimate.of_rate(entry.success_rate, _episodes(entry.episodes))


def _episodes(recorded: int) -> int:
    return recorded if recorded > 0 else RECORDED_EPISODES_DEFAULT


def failure_penalty(entry: LibraryEntry, failure_cost: float) -> float:
    """The failure cost of a learned option: ``failure_cost * -ln`` of its estimate's mean."""
    return -failure_cost * math.log(estimate(entry).mean)


def planning_cost(entry: LibraryEntry, failure_cost: float) -> float:
    """A* cost of a learned option: mean steps, plus the failure cost of its reliability."""
    return entry.cost + failure_penalty(entry, failure_cost)


def unlearned_estimate(
    options: Sequence[Option],
    learned: Mapping[str, LibraryEntry],
    step_length: float,
    *,
    failure_cost: float,
    min_success: float,
) -> tuple[float, float]:
    """``estimate_scale`` and ``estimate_offset`` for
    :func:`~sharp_mj.planning.high_level_plan.plan_options` from the ``learned`` options: the median
    ratio of their mean steps to their estimate, and their mean failure cost over those a plan
    may use (success at ``min_success`` or above); 1 and 0 with fewer than
    :data:`~sharp_mj.planning.high_level_plan.MIN_LEARNED_FOR_SCALE` of them. Without them the
    unlearned options look cheaper than the learned ones, and a new plan goes through options
    nobody has learned (docs/planning.md).
    """
    scale = estimate_scale(options, {k: e.cost for k, e in learned.items()}, step_length)
    usable = [
        failure_penalty(e, failure_cost) for e in learned.values() if e.success_rate >= min_success
    ]
    if len(usable) < MIN_LEARNED_FOR_SCALE:
        return scale, 0.0
    return scale, float(np.mean(usable))


def plan_avoiding(
    astar: Callable[..., HighLevelPlan | None],
    excluded: set[str],
    avoided: set[str],
    replanned: set[str],
) -> HighLevelPlan | None:
    """``astar(excluded=...)`` without the ``avoided`` options where a plan exists without
    them, else with them; adds to ``avoided`` the options of ``replanned`` (options learned
    below :data:`RELIABLE_SUCCESS` that called for a new plan) that the plan goes around.

    An unreliable option that a plan went around so stays out of the task's later plans while
    there is a way without it: as the detour's options are learned and charged their own
    failure costs, the plan would otherwise go back to it (docs/planning.md).
    """
    plan = astar(excluded=excluded | avoided) if avoided else None
    if plan is None:
        plan = astar(excluded=excluded)
    if plan is not None:
        avoided |= replanned - {o.id for o in plan.options}
    return plan
