"""Where a centroid plan begins and ends: the task's legs through a neighbouring state."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sharp_mj.options.endpoints import centroid_options
from sharp_mj.planning.high_level_plan import plan_options
from sharp_mj.planning.replanning import Replanning
from sharp_mj.planning.solver import SolveSettings
from tests.planner_maps import state_of_room, three_room_abstraction


@pytest.fixture(scope="module")
def abstraction():
    return three_room_abstraction()


def test_a_centroid_plan_may_begin_and_end_at_a_neighbouring_state(abstraction) -> None:
    from sharp_mj.planning.chain import TaskLegs, task_chain

    options = centroid_options(abstraction, 0.5)
    left, middle, right = (state_of_room(abstraction, x) for x in (2.0, 6.0, 10.0))
    start, goal = np.array([1.0, 2.0]), np.array([11.0, 2.0])
    kwargs = dict(
        start_state=left, goal_state=right, start_position=start, goal_position=goal,
        step_length=0.1, costs={},
    )  # fmt: skip
    paper = plan_options(options, **kwargs)
    assert (
        plan_options(options, first_states={left: 0.0}, last_states={right: 0.0}, **kwargs) == paper
    )
    # The first leg runs past the start's centroid to the middle room's: its Euclidean estimate
    # is the plan's cost beside the one option left.
    moved = plan_options(options, first_states={middle: None}, **kwargs)
    assert [o.states for o in moved.options] == [(middle, right)]
    assert moved.nodes == (middle, right)
    assert moved.cost == pytest.approx(
        np.linalg.norm(start - abstraction.centroids[middle]) / 0.1
        + paper.options[1].euclidean_cost / 0.1
    )
    both = plan_options(options, first_states={middle: None}, last_states={middle: None}, **kwargs)
    assert both.options == () and both.nodes == (middle,)
    onward = next(o.id for o in options if o.states == (middle, right))
    assert plan_options(options, first_states={middle: None}, excluded={onward}, **kwargs) is None
    # A learned leg costs what it measured: the start's own leg at 500 steps loses to the
    # estimated leg past it, at 5 it wins.
    for own, via in ((500.0, (middle, right)), (5.0, (left, middle))):
        chosen = plan_options(options, first_states={left: own, middle: None}, **kwargs)
        assert chosen.options[0].states == via
    # The chain's legs: to the middle centroid, through the start's state and the middle's.
    legs = TaskLegs(abstraction=abstraction, radius=0.5, goal_tolerance=0.2)
    chain = task_chain(legs, both, start, left, goal, right)
    assert [o.kind for o in chain] == ["initial", "final"]
    assert chain[0].termination.states == (middle,) and set(chain[0].allowed) == {left, middle}
    assert chain[1].initiation == chain[0].termination
    assert set(chain[1].allowed) == {middle, right}
    np.testing.assert_allclose(chain[0].termination.center, abstraction.centroids[middle])


def test_task_legs_are_named_by_every_coordinate_of_their_ends(abstraction) -> None:
    from sharp_mj.planning.chain import TaskLegs, first_leg_id, last_leg_id

    legs = TaskLegs(abstraction=abstraction, radius=0.5, goal_tolerance=0.2)
    # An arm's starts on two shelves share (x, y): their legs are two library entries.
    low, high = np.array([0.80, 0.22, 0.62]), np.array([0.80, 0.22, 0.93])
    assert first_leg_id(legs, low, 0) != first_leg_id(legs, high, 0)
    assert last_leg_id(legs, 0, low) != last_leg_id(legs, 0, high)
    assert first_leg_id(legs, np.array([1.0, 2.0]), 0).startswith("start[1.00,2.00]>0@")


def test_a_task_leg_that_cannot_be_refined_moves_the_plans_end_to_a_neighbour(
    tmp_path: Path,
) -> None:
    from functools import partial

    from sharp_mj.core.exceptions import ArgumentError
    from sharp_mj.options.endpoints import centroid_options
    from sharp_mj.planning.chain import TaskLegs, task_chain
    from sharp_mj.planning.high_level_plan import PlanEnds, plan_options
    from sharp_mj.planning.result import SolveResult

    abstraction = three_room_abstraction()
    options = centroid_options(abstraction, 0.5)
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    start, goal = np.array([1.0, 2.0]), np.array([11.0, 2.0])
    settings = SolveSettings(library_dir=tmp_path / "lib")
    ends = PlanEnds.of(left, right)
    rules = Replanning({}, settings, ends=ends, neighbours=abstraction.neighbours_of)
    legs = TaskLegs(abstraction=abstraction, radius=0.5, goal_tolerance=0.2)

    def plan_now():  # type: ignore[no-untyped-def]
        astar = partial(
            plan_options, options, start_state=left, goal_state=right, start_position=start,
            goal_position=goal, costs={}, step_length=0.1,
            first_states=dict.fromkeys(rules.ends.first), last_states=dict.fromkeys(rules.ends.last),
        )  # fmt: skip
        plan = rules.next_plan(astar)
        return plan, task_chain(legs, plan, start, left, goal, right)

    plan, chain = plan_now()
    result = SolveResult("running")
    # The leg to the start's own centroid fails: the next plan's first leg runs to the middle
    # room's, and no abstract option is left out for it.
    assert rules.leave_out(chain[0], plan, result) and not rules.excluded
    assert rules.ends.first == {middle}
    plan, chain = plan_now()
    assert [o.states for o in plan.options] == [(middle, right)]
    assert chain[0].termination.states == (middle,)
    # The last leg fails from the goal's centroid: it leaves from the middle room's.
    assert rules.leave_out(chain[-1], plan, result) and rules.ends.last == {middle}
    plan, chain = plan_now()
    assert plan.options == () and [o.kind for o in chain] == ["initial", "final"]
    # No state left for the first leg: no plan, and the reason names the leg.
    assert not rules.leave_out(chain[0], plan, result)
    assert result.status == "no_plan" and chain[0].id in result.reason
    # Without ends (interface plans) the plan's first option is left out, as before.
    old = Replanning({}, settings)
    paper = plan_options(options, start_state=left, goal_state=right, start_position=start,
                         goal_position=goal, costs={}, step_length=0.1)  # fmt: skip
    first = task_chain(legs, paper, start, left, goal, right)[0]
    assert old.leave_out(first, paper, SolveResult("running"))
    assert old.excluded == {paper.options[0].id}
    with pytest.raises(ArgumentError, match="neighbours"):
        Replanning({}, settings, ends=ends)


def test_a_task_leg_learned_below_its_target_lets_plans_begin_at_a_neighbour(
    tmp_path: Path,
) -> None:
    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import Option, Region
    from sharp_mj.planning.high_level_plan import PlanEnds
    from sharp_mj.planning.result import SolveResult

    abstraction = three_room_abstraction()
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    leg = Option("start[1.00,2.00]>0@1.95,1.95", "initial", (left,), Region((1.0, 2.0), 0.5, (left,)),
                 Region((1.95, 1.95), 0.5, (left,)), (left,))  # fmt: skip
    weak = LibraryEntry(leg.id, "learned", cost=30.0, success_rate=0.8, episodes=20)
    settings = SolveSettings(library_dir=tmp_path / "lib")
    rules = Replanning({leg.id: weak}, settings, ends=PlanEnds.of(left, right),
                       neighbours=abstraction.neighbours_of)  # fmt: skip
    learned = SolveResult("running", options_learned=[leg.id])
    assert rules.replan_after(leg, learned)
    assert rules.ends.first == {left, middle} and rules.ends.last == {right}
    assert not rules.replan_after(leg, learned)  # once
    # The leg to the middle room's centroid fails: that state is not offered again.
    from sharp_mj.planning.high_level_plan import HighLevelPlan

    to_middle = replace(leg, id="start[1.00,2.00]>1@5.95,1.95")
    assert rules.leave_out(to_middle, HighLevelPlan((), 0.0, (middle,)), learned)
    assert rules.ends.first == {left} and not rules._widen(True, "again")
    # Reused from an earlier solve, or measured at the target: the plan's ends stay.
    for library, result in (({leg.id: weak}, SolveResult("running")),
                            ({leg.id: replace(weak, success_rate=1.0)}, learned)):  # fmt: skip
        keep = Replanning(library, settings, ends=PlanEnds.of(left, right),
                          neighbours=abstraction.neighbours_of)  # fmt: skip
        assert not keep.replan_after(leg, result) and keep.ends == PlanEnds.of(left, right)
    # Flawless but short of a derived target for want of episodes: nothing to go around.
    derived = replace(settings, plan_success=0.95)
    flawless = {leg.id: replace(weak, success_rate=1.0, episodes=40)}
    short = Replanning(flawless, derived, ends=PlanEnds.of(left, right),
                       neighbours=abstraction.neighbours_of)  # fmt: skip
    assert not short.replan_after(leg, learned, legs=3) and short.ends == PlanEnds.of(left, right)
    # Start and goal in one state: the one leg between them stays the plan.
    alone = Replanning({leg.id: weak}, settings, ends=PlanEnds.of(left, left),
                       neighbours=abstraction.neighbours_of)  # fmt: skip
    assert not alone.replan_after(leg, learned) and alone.ends == PlanEnds.of(left, left)
    # Without ends (interface plans) a task leg never calls for a new plan.
    assert not Replanning({leg.id: weak}, settings).replan_after(leg, learned)
    # An option leaving the start's state that calls for a new plan widens the first states,
    # one entering the goal's state the last ones; one left out does too.
    from sharp_mj.options.endpoints import centroid_options

    options = {o.states: o for o in centroid_options(abstraction, 0.5)}
    out, into = options[(left, middle)], options[(middle, right)]
    library = {o.id: replace(weak, option_id=o.id) for o in (out, into)}
    rules = Replanning(library, settings, ends=PlanEnds.of(left, right),
                       neighbours=abstraction.neighbours_of)  # fmt: skip
    both = SolveResult("running", options_learned=[out.id, into.id])
    assert rules.replan_after(out, both) and rules.ends.first == {left, middle}
    assert rules.ends.last == {right}
    assert rules.replan_after(into, both) and rules.ends.last == {middle, right}
    rules = Replanning(library, settings, ends=PlanEnds.of(left, right),
                       neighbours=abstraction.neighbours_of)  # fmt: skip
    paper = _plan(options.values(), left, right)
    assert rules.leave_out(into, paper, both) and rules.ends.last == {middle, right}
    assert into.id in rules.excluded


def _plan(options, start: int, goal: int):  # type: ignore[no-untyped-def]
    from sharp_mj.planning.high_level_plan import plan_options

    return plan_options(list(options), start_state=start, goal_state=goal,
                        start_position=(1.0, 2.0), goal_position=(11.0, 2.0), costs={},
                        step_length=0.1)  # fmt: skip


def test_a_task_leg_short_of_its_target_once_ends_were_widened_still_calls_for_a_plan(
    tmp_path: Path,
) -> None:
    """The goal's end was widened by an option that fell short; the last leg learned then, or
    found short from its predecessor's arrivals, calls for a new plan though it widens nothing."""
    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import Option, Region, centroid_options
    from sharp_mj.planning.high_level_plan import PlanEnds
    from sharp_mj.planning.result import SolveResult

    abstraction = three_room_abstraction()
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    into = {o.states: o for o in centroid_options(abstraction, 0.5)}[(middle, right)]
    leg = Option("5@5.95,1.95>goal[11.00,2.00]", "final", (middle, right),
                 Region((5.95, 1.95), 0.5, (middle,)), Region((11.0, 2.0), 0.2, (right,)),
                 (middle, right))  # fmt: skip
    short = LibraryEntry(into.id, "learned", cost=30.0, success_rate=0.8, episodes=20)
    # The leg itself evaluated flawless; its handover check from ``into`` found 60 %.
    handed = LibraryEntry(
        leg.id, "learned", cost=30.0, success_rate=1.0, episodes=20,
        handovers={into.id: {"success_rate": 0.6, "episodes": 20, "arrivals": 20}},
    )  # fmt: skip
    settings = SolveSettings(library_dir=tmp_path / "lib")
    rules = Replanning({into.id: short, leg.id: handed}, settings, ends=PlanEnds.of(left, right),
                       neighbours=abstraction.neighbours_of)  # fmt: skip
    learned = SolveResult("running", options_learned=[into.id, leg.id])
    assert rules.replan_after(into, learned) and rules.ends.last == {middle, right}
    assert not rules._widen(False, "again")  # nothing left to add
    assert rules.replan_after(leg, learned) and rules.ends.last == {middle, right}
    assert not rules.replan_after(leg, learned)  # once
    # At the goal's own state alone the same leg stays the plan, as before.
    paper = Replanning({leg.id: handed}, settings, ends=PlanEnds(left, middle, frozenset({left}),
                       frozenset({middle})), neighbours=lambda s: ())  # fmt: skip
    assert not paper.replan_after(leg, learned)
