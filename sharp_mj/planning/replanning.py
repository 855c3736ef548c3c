"""When Algorithm 1 plans again, and around what: the replanning rules of a solve, in one object.

A solve plans with A* over the options not excluded, refines the plan option by option, and plans
again when an option cannot be refined (no guide, or learned below ``min_success``: it is left
out) or when one is learned below its target (a new plan with its measured cost, once per
option): :data:`~sharp_mj.planning.costs.RELIABLE_SUCCESS`, or with ``plan_success`` the plan's
leg target (:func:`~sharp_mj.planning.reliability.leg_target`). :class:`Replanning` holds what
those rules have decided so far in the solve: the options excluded, those that called for a new
plan, and those of them a plan went around (which stay avoided while there is a way without
them).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Protocol

import numpy as np

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.learning.library import LibraryEntry
from sharp_mj.options.endpoints import Option
from sharp_mj.planning.composed_policy import Stage
from sharp_mj.planning.costs import (
    RELIABLE_SUCCESS,
    estimate,
    plan_avoiding,
    reliability,
    unlearned_estimate,
)
from sharp_mj.planning.high_level_plan import HighLevelPlan, PlanEnds
from sharp_mj.planning.reliability import leg_target
from sharp_mj.planning.result import SolveResult
from sharp_mj.planning.settings import SolveSettings

Progress = Callable[[str], None]
AStar = Callable[..., HighLevelPlan | None]  # ``astar(excluded=...)``


class Refiner(Protocol):
    """What the rules ask of the refinement of a plan
    (:class:`~sharp_mj.planning.refinement.OptionRefiner`)."""

    def stage(
        self,
        option: Option,
        start_q: np.ndarray | None,
        result: SolveResult,
        *,
        learn_deferred: bool = ...,
        target: float | None = ...,
    ) -> Stage | None: ...

    def handover(
        self,
        previous: Stage,
        stage: Stage,
        start_q: np.ndarray,
        result: SolveResult,
        *,
        target: float | None = ...,
        upstream: Stage | None = ...,
    ) -> Stage | None: ...

    def evaluate_further(self, stage: Stage, start_q: np.ndarray | None, target: float) -> None: ...

    def search_again(self, options: list[Option], result: SolveResult) -> list[str]: ...


class Replanning:
    """The replanning rules of one solve.

    Args:
        library: The options learned or found infeasible so far (read, never written).
        settings: The solve's settings (``min_success``, ``failure_cost``, ``handover``,
            ``calibrate_estimates``).
        progress: Called with one-line progress messages.
        ends: Where centroid plans begin and end (``None``: interface plans, whose task legs
            are not moved).
        neighbours: The neighbours of an abstract state (needed with ``ends``).

    Attributes:
        excluded: Options no plan may use: infeasible, or learned below ``min_success``, or
            blocking a task's own leg that cannot be refined.
        replanned: Options that called for a new plan with their measured cost.
        avoided: Those of them a plan went around.
        ends: Where the next centroid plan may begin and end.
    """

    def __init__(
        self,
        library: Mapping[str, LibraryEntry],
        settings: SolveSettings,
        *,
        progress: Progress | None = None,
        ends: PlanEnds | None = None,
        neighbours: Callable[[int], tuple[int, ...]] | None = None,
    ) -> None:
        if ends is not None and neighbours is None:
            raise ArgumentError("Replanning: ends need the neighbours of the abstract states")
        self.library = library
        self.settings = settings
        self.progress = progress or (lambda message: None)
        self.ends = ends
        self._neighbours = neighbours
        self._dropped: dict[bool, set[int]] = {True: set(), False: set()}  # by ``initial``
        self.excluded = {
            k
            for k, e in library.items()
            if e.status == "infeasible" or e.success_rate < settings.min_success
        }
        self.replanned: set[str] = set()
        self.avoided: set[str] = set()

    def estimates(
        self, options: list[Option], learned: Mapping[str, LibraryEntry], step: float
    ) -> tuple[float, float]:
        """A*'s scale and offset for options not learned yet (1 and 0: the paper's)."""
        if not self.settings.calibrate_estimates:
            return 1.0, 0.0
        return unlearned_estimate(
            options,
            learned,
            step,
            failure_cost=self.settings.failure_cost,
            min_success=self.settings.min_success,
        )

    def next_plan(self, astar: AStar) -> HighLevelPlan | None:
        """The best plan without the excluded options, and without the avoided ones where
        there is one."""
        return plan_avoiding(astar, self.excluded, self.avoided, self.replanned)

    def search_again(self, astar: AStar, refiner: Refiner, result: SolveResult) -> bool:
        """With no plan left over the feasible options: search thoroughly for the guides of the
        options, infeasible after an ordinary search, that the best plan with them takes;
        ``False`` where there are none (nothing changed). Those found leave ``excluded``; one not
        found so is not searched again (docs/planning.md). The task's own first and last legs
        are not searched again: a planar one's failure leaves out its neighbouring option, which
        is not infeasible (an arm's legs are always searched thoroughly)."""
        again = {
            k
            for k in self.excluded
            if (e := self.library.get(k)) is not None
            and e.status == "infeasible"
            and not e.thorough
        }
        plan = astar(excluded=self.excluded - again) if again else None
        if plan is None:
            return False
        options = [o for o in plan.options if o.id in again]
        self.excluded -= set(refiner.search_again(options, result))
        return True

    def take(
        self,
        option: Option,
        stages: list[Stage],
        start_q: np.ndarray,
        result: SolveResult,
        refiner: Refiner,
        *,
        legs: int = 1,
    ) -> tuple[Stage | None, bool]:
        """The stage of ``option`` after ``stages`` in a plan of ``legs`` legs (``None``: it
        cannot be refined), and whether its measured reliability calls for a new plan first.

        An option learned below :data:`RELIABLE_SUCCESS` calls for the new plan before its
        handover is checked: fine-tuning the pair is wasted where the new plan goes around the
        option (docs/planning.md). Where the new plan keeps the option, the handover is checked
        then.
        """
        # A deferred option is learned once it has had its new plan, or when a plan made with
        # its measured success (an earlier solve's) keeps it.
        learn_deferred = option.id in self.replanned or option.id not in result.options_learned
        derived = self.derived_target(legs)
        own_start = start_q if option.kind == "initial" else None
        stage = refiner.stage(
            option, own_start, result, learn_deferred=learn_deferred, target=derived
        )
        if stage is None:
            return None, False
        if derived is not None:
            refiner.evaluate_further(stage, own_start, derived)
        if self.replan_after(option, result, legs=legs):
            return stage, True
        if stages and self.settings.handover:
            upstream = stages[-2] if len(stages) > 1 else None
            stage = refiner.handover(
                stages[-1], stage, start_q, result, target=derived, upstream=upstream
            )
        return stage, stage is not None and self.replan_after(option, result, legs=legs)

    def derived_target(self, legs: int) -> float | None:
        """The success each leg of a plan of ``legs`` legs is held to with ``plan_success``
        (``None`` without it)."""
        if self.settings.plan_success is None:
            return None
        return leg_target(self.settings.plan_success, legs)

    def usable_after_learning(
        self, chain: list[Option], plan: HighLevelPlan, result: SolveResult
    ) -> bool:
        """Whether ``chain`` stands after its options were learned ahead: ``False`` where one of
        them came out below ``min_success`` (left out) or below :data:`RELIABLE_SUCCESS` (a new
        plan with its measured cost, as :meth:`replan_after` asks for one learned in turn)."""
        usable = True
        for option in chain:
            entry = self.library.get(option.id)
            if entry is None or entry.status != "learned" or option.id in result.options_reused:
                continue
            if entry.success_rate < self.settings.min_success:
                self.progress(
                    f"  {option.id}: success below {self.settings.min_success:.0%}; "
                    "replanning without it"
                )
                if not self.leave_out(option, plan, result):
                    return False  # (result: no_plan)
                usable = False
            elif self.replan_after(option, result, legs=len(chain)):
                usable = False
        return usable

    def replan_after(self, option: Option, result: SolveResult, *, legs: int = 1) -> bool:
        """Whether ``option``, just learned below its target in a plan of ``legs`` legs
        (:data:`RELIABLE_SUCCESS` by its lowest evaluation; with ``plan_success`` the leg
        target by its estimate's mean), calls for a new plan with its measured cost (once per
        option). A task leg of a centroid plan calls for one where plans may begin (end) at
        another state than its own (:meth:`_other_ends`), and so does an option leaving the
        start's state (entering the goal's) that calls for one itself; not where every
        evaluation was flawless (short of a derived target for want of episodes)."""
        task_leg = option.kind in ("initial", "final")
        if (
            self.settings.failure_cost <= 0
            or (task_leg and self.ends is None)
            or option.id in self.replanned
            or option.id not in result.options_learned
        ):
            return False
        entry = self.library[option.id]
        derived = self.derived_target(legs)
        shown = reliability(entry) if derived is None else estimate(entry).mean
        target = RELIABLE_SUCCESS if derived is None else derived
        # Flawless, and short of the target only for want of episodes: nothing to go around.
        flawless = reliability(entry) >= 1.0
        initial = option.kind == "initial"
        if shown >= target or (task_leg and (flawless or not self._other_ends(initial, option.id))):
            return False
        if not (task_leg or flawless):
            self._widen_around(option)
        self.replanned.add(option.id)
        self.progress(
            f"  {option.id}: {shown:.1%} reliable (target {target:.1%}); "
            "planning again with its measured cost"
        )
        return True

    def leave_out(self, option: Option, plan: HighLevelPlan, result: SolveResult) -> bool:
        """Exclude what ``option``, which cannot be refined, blocks from the next plans; when
        nothing can be left out, mark ``result`` ``no_plan`` and return ``False``.

        A task leg of a centroid plan moves its end instead (:class:`PlanEnds`): every plan
        from the start's state shares the leg to its centroid, so leaving out the plan's first
        option would only try the same leg again with another."""
        if option.kind in ("initial", "final"):
            moved = self._move_end(option, plan, result)
            if moved is not None:
                return moved
        self._widen_around(option)
        blocked = blocked_by(option, plan)
        if blocked is None:
            result.status = "no_plan"
            result.reason = f"the task-specific option {option.id} cannot be refined"
            return False
        self.excluded.add(blocked)
        return True

    def _widen(self, initial: bool, cause: str) -> bool:
        """Let plans also begin (``initial``) at the neighbours of the start's state, or end at
        those of the goal's, each leg at its cost (measured, or estimated) beside the others:
        the start's (goal's) centroid may be a poor place to pass, when the leg to it or the
        options from it fall short; ``False`` where that adds no state, or where start and goal
        share a state (the one leg from start to goal costs nothing to A*, so no plan through a
        neighbour would be taken)."""
        if self.ends is None or self.ends.start == self.ends.goal:
            return False
        states, own = self._end(initial)
        wider = states | self._neighbours_of(own, initial)
        if wider == states:
            return False
        self._set_end(initial, wider)
        where = ", ".join(str(s) for s in sorted(wider - states))
        self.progress(
            f"  {cause}: plans may now also {'begin' if initial else 'end'} at the centroid of "
            f"state {where}"
        )
        return True

    def _other_ends(self, initial: bool, cause: str) -> bool:
        """Whether plans may begin (``initial``) or end at more than one state: widened now
        (:meth:`_widen`), or before ``cause`` fell short. Where an earlier option widened the
        ends, a leg that falls short later, or once its handover is checked, would otherwise
        stay in every plan while another end is at hand (docs/planning.md)."""
        if self._widen(initial, cause):
            return True
        assert self.ends is not None  # replan_after asks only where plans have ends
        return self.ends.start != self.ends.goal and len(self._end(initial)[0]) > 1

    def _end(self, initial: bool) -> tuple[frozenset[int], int]:
        """The states plans may begin (``initial``) or end at, and the start's (goal's) own."""
        assert self.ends is not None
        if initial:
            return self.ends.first, self.ends.start
        return self.ends.last, self.ends.goal

    def _set_end(self, initial: bool, states: frozenset[int]) -> None:
        assert self.ends is not None
        if initial:
            self.ends = replace(self.ends, first=states)
        else:
            self.ends = replace(self.ends, last=states)

    def _neighbours_of(self, own: int, initial: bool) -> frozenset[int]:
        """The neighbours of ``own`` whose task leg has not failed."""
        assert self._neighbours is not None  # given with ends (__init__)
        return frozenset(self._neighbours(own)) - self._dropped[initial]

    def _widen_around(self, option: Option) -> None:
        """:meth:`_widen` for a centroid option that leaves the start's state or enters the
        goal's and falls short."""
        if self.ends is None or option.kind != "centroid":
            return
        if option.states[0] == self.ends.start:
            self._widen(True, option.id)
        if option.states[-1] == self.ends.goal:
            self._widen(False, option.id)

    def _move_end(self, option: Option, plan: HighLevelPlan, result: SolveResult) -> bool | None:
        """For ``option``, a task leg of a centroid plan that cannot be refined: no plan ends at
        its state any more, and where that was the start's (goal's) own state, the leg may run
        to (from) the centroid of any of its neighbours instead; ``False`` (``no_plan``) when
        no state is left; ``None`` where ends do not apply."""
        if self.ends is None or not plan.nodes:
            return None
        initial = option.kind == "initial"
        node = plan.nodes[0] if initial else plan.nodes[-1]
        current, own = self._end(initial)
        if not isinstance(node, int | np.integer) or int(node) not in current:
            return None
        node = int(node)
        self._dropped[initial].add(node)
        states = current - {node}
        if node == own:
            states |= self._neighbours_of(own, initial)
        leg = "first" if initial else "last"
        if not states:
            result.status = "no_plan"
            result.reason = (
                f"the task-specific option {option.id} cannot be refined, nor the {leg} leg "
                "through any state next to it"
            )
            return False
        self._set_end(initial, states)
        where = ", ".join(str(s) for s in sorted(states))
        self.progress(
            f"  {option.id} cannot be refined; the {leg} leg may now run "
            f"{'to' if initial else 'from'} the centroid of state {where}"
        )
        return True


def blocked_by(option: Option, plan: HighLevelPlan) -> str | None:
    """The abstract option to leave out when ``option`` cannot be refined: the option itself,
    or for ``pi_0`` / ``pi_{n+1}`` the plan's first / last option (there is then another way
    into or out of the abstract path); ``None`` when nothing can be left out."""
    if option.kind == "initial":
        return plan.options[0].id if plan.options else None
    if option.kind == "final":
        return plan.options[-1].id if plan.options else None
    return option.id


__all__ = ["Refiner", "Replanning", "blocked_by"]
