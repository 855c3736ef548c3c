"""SHARP end to end on a small map: real guides, real SAC, real noisy executions."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.core.maps import save_map
from sharp_mj.learning.library import OptionLibrary
from sharp_mj.planning.replanning import Replanning
from sharp_mj.planning.solver import Solver, SolveSettings
from tests.planner_maps import three_room_abstraction, three_room_map


@pytest.mark.timeout(900)
def test_point_robot_solves_a_two_room_task_and_reuses_options(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sharp_mj.planning import handover_checks

    collected: list[int] = []
    collect = handover_checks.arrival_states

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        states = collect(*args, **kwargs)
        collected.append(len(states))
        return states

    monkeypatch.setattr(handover_checks, "arrival_states", counted)
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    abstraction = three_room_abstraction()
    settings = SolveSettings(library_dir=tmp_path / "library", executions=20, seed=0)
    env = tasks.load(
        "point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5), "seed": 1}
    )
    result = Solver(env, settings, abstraction=abstraction).solve()
    assert result.status == "solved", result.reason
    assert len(result.options_in_plan) == 3  # pi_0, the option between the rooms, pi_{n+1}
    assert result.options_learned == result.options_in_plan and not result.options_reused
    assert len(result.executions) == 20
    assert result.success_rate >= 0.8, result.executions
    assert result.time_to_policy_s > 0 and set(result.stage_times_s) >= {
        "learning",
        "guides",
        "planning",
        "handover",
    }
    # Every option was checked from the states its predecessor hands over.
    plan = result.options_in_plan
    assert set(result.handovers) == {f"{a} > {b}" for a, b in zip(plan, plan[1:], strict=False)}
    assert all(h["arrivals"] > 0 for h in result.handovers.values())
    # Options learned in this solve hand over where their final evaluation ended: no
    # predecessor episodes were run again for the checks.
    assert collected == []

    # A second task in the same rooms reuses the abstract option and learns only its own legs.
    env2 = tasks.load(
        "point", path, task_kwargs={"start": (2.5, 2.8), "goal": (5.5, 1.2), "seed": 2}
    )
    again = Solver(env2, settings, abstraction=abstraction).solve()
    assert again.status == "solved"
    middle = [o for o in result.options_in_plan if o.startswith("c")]
    assert again.options_reused == middle
    # The reused option hands over to the last leg where its check from the new first leg
    # ended (the arrivals along the plan): no predecessor episodes were run again.
    assert collected == []
    assert again.handovers[f"{again.options_in_plan[1]} > {again.options_in_plan[2]}"]["arrivals"]
    library = next((tmp_path / "library").iterdir())
    assert set(middle) <= set(
        OptionLibrary(library, Solver(env2, settings).library_setting(abstraction))
    )


def test_unreachable_goal_gives_no_plan(tmp_path: Path) -> None:
    import numpy as np

    grid = three_room_map().occupied.copy()
    grid[:, 79:81] = True  # wall off the right room
    from sharp_mj.core.maps import OccupancyMap

    occ = OccupancyMap(grid, 0.1, (0.0, 0.0), "walled")
    path = save_map(occ, tmp_path / "walled.yaml")
    from sharp_mj.abstraction.planar import abstract_from_probability
    from sharp_mj.robots_xml import get_robot

    prob = np.zeros(occ.shape, dtype=np.float32)
    for cx in (20, 60, 100):
        prob[15:25, cx - 5 : cx + 5] = 1.0
    abstraction = abstract_from_probability(occ, prob, get_robot("point"), min_cells=4)
    env = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": (10.5, 2.0)})
    result = Solver(
        env, SolveSettings(library_dir=tmp_path / "lib"), abstraction=abstraction
    ).solve()
    assert result.status == "no_plan" and "no abstract path" in result.reason


def _three_room_refiner(tmp_path: Path, prof: Any) -> tuple[Any, OptionLibrary]:
    """An option refiner for the point robot on the three-room map (start (1.5, 1.5), goal
    (6.5, 2.5)) with an empty library, and that library."""
    from sharp_mj.core.events import NULL_RECORDER
    from sharp_mj.options.guide import PlanarGuidePlanner
    from sharp_mj.planning.clock import Clock
    from sharp_mj.planning.refinement import OptionRefiner

    abstraction = three_room_abstraction()
    env = tasks.load(
        "point", save_map(three_room_map(), tmp_path / "three.yaml"),
        task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5)},
    )  # fmt: skip
    library = OptionLibrary(tmp_path / "lib", {"test": 1})
    refiner = OptionRefiner(
        env=env, abstraction=abstraction, library=library,
        guides=PlanarGuidePlanner(abstraction, env.physics.robot), settings=SolveSettings(),
        prof=prof, clock=Clock(None), recorder=NULL_RECORDER, progress=print,
    )  # fmt: skip
    return refiner, library


def test_the_guides_of_a_plan_are_planned_before_any_option_is_learned(tmp_path: Path) -> None:
    from sharp_mj.learning.profile import profile
    from sharp_mj.options.endpoints import Option, Region
    from sharp_mj.planning.result import SolveResult

    refiner, library = _three_room_refiner(tmp_path, profile("fast"))
    into_room = Option("a", "centroid", (0, 1), Region((1.5, 1.5), 0.5, (0,)),
                       Region((6.0, 2.0), 0.5, (1,)), (0, 1))  # fmt: skip
    into_wall = Option("b", "centroid", (1, 2), Region((6.0, 2.0), 0.5, (1,)),
                       Region((7.95, 0.5), 0.05, (2,)), (1, 2))  # fmt: skip
    result = SolveResult(status="running")
    assert refiner.plan_guides([into_room, into_wall], result) == [into_wall]
    assert result.options_infeasible == ["b"] and library["b"].status == "infeasible"
    assert not result.options_learned and "a" not in library  # planned, not learned
    guide = refiner.guide(into_room, result)
    assert guide is not None and refiner.guide(into_room, result) is guide  # planned once
    assert refiner.plan_guides([into_room, into_wall], result) == []  # both known now


def test_with_no_plan_left_the_options_it_needs_are_searched_for_again_thoroughly(
    tmp_path: Path,
) -> None:
    """Options recorded infeasible after an ordinary guide search are searched for once more,
    with four times the validity checks per attempt, when no plan is left without them: those
    found leave the library and the excluded options; one not found is recorded as searched
    thoroughly and is not searched for again."""
    from functools import partial

    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.learning.profile import profile
    from sharp_mj.options.endpoints import Option, Region, centroid_options
    from sharp_mj.options.guide import PlanarGuidePlanner
    from sharp_mj.planning.high_level_plan import plan_options
    from sharp_mj.planning.result import SolveResult

    refiner, library = _three_room_refiner(tmp_path, profile("fast"))
    abstraction = refiner.abstraction
    # 20 validity checks per attempt find no guide out of the first room; 80 do.
    refiner.guides = PlanarGuidePlanner(abstraction, refiner.robot, max_checks=20)
    options = centroid_options(abstraction, 0.5)
    astar = partial(
        plan_options, options, start_state=0, goal_state=2, start_position=(1.5, 1.5),
        goal_position=(10.5, 2.0), costs={}, step_length=0.1,
    )  # fmt: skip
    plan = astar()
    assert plan is not None and len(plan.options) == 2
    result = SolveResult(status="running")
    needed = list(plan.options)
    assert refiner.plan_guides(needed, result) == needed[:1]
    excluded = {needed[0].id}
    assert astar(excluded=excluded) is None and not library[needed[0].id].thorough

    rules = Replanning(library, SolveSettings(library_dir=tmp_path / "s"))
    rules.excluded = excluded
    assert rules.search_again(astar, refiner, result)
    assert rules.excluded == set() and result.options_infeasible == []
    assert needed[0].id not in library  # learned as a new option from here
    assert refiner.plan_guides(needed, result) == []  # their guides are known

    # The search stops at an option that has no guide (the plan is lost): the next is left.
    into_wall = Option("b", "centroid", (1, 2), Region((6.0, 2.0), 0.5, (1,)),
                       Region((7.95, 0.5), 0.05, (2,)), (1, 2))  # fmt: skip
    other = replace(needed[1], id="c1-2 again")
    assert refiner.search_again([into_wall, other], result) == []
    assert library["b"].status == "infeasible" and library["b"].thorough
    assert "c1-2 again" not in library and result.options_infeasible == ["b"]
    assert OptionLibrary(library.root, {"test": 1})["b"].thorough  # kept in the manifest
    # An option searched thoroughly is not searched again: nothing changes, no plan.
    library.add(LibraryEntry(needed[0].id, "infeasible", thorough=True))
    rules.excluded = {needed[0].id}
    assert not rules.search_again(astar, refiner, result)
    assert rules.excluded == {needed[0].id}


def test_a_deferred_option_is_used_as_it_is_until_a_plan_keeps_it(tmp_path: Path) -> None:
    """An option whose start falls short of the criterion is recorded without SAC; a later
    request that keeps it learns it from the stored policy, and the library and the result
    then hold the learned one."""
    from sharp_mj.learning.profile import profile
    from sharp_mj.options.endpoints import Option, Region
    from sharp_mj.planning.result import SolveResult

    unreachable = profile(
        "fast", threshold=1.01, eval_episodes=2, eval_every=100, max_steps=200,
        warmup_steps=50, settle_steps=50, patience=None, give_up_after=None,
    )  # fmt: skip
    refiner, library = _three_room_refiner(tmp_path, unreachable)
    option = Option("a", "centroid", (0, 1), Region((1.5, 1.5), 0.5, (0,)),
                    Region((6.0, 2.0), 0.5, (1,)), (0, 1))  # fmt: skip
    result = SolveResult(status="running")
    assert refiner.stage(option, None, result, learn_deferred=False) is not None
    entry = library["a"]
    assert entry.deferred and entry.training_steps == 0 and entry.success_rate >= 0.5
    assert result.learning["a"]["stopped"] == "deferred"
    assert refiner.stage(option, None, result, learn_deferred=False) is not None
    assert library["a"] == entry  # used as it is
    assert refiner.stage(option, None, result, learn_deferred=True) is not None
    learned = library["a"]
    assert not learned.deferred and learned.training_steps == 200
    assert result.options_learned == ["a"] and result.learning["a"]["steps"] == 200
    assert result.learning["a"]["success_when_deferred"] == entry.success_rate


def _direct_solve(tmp_path: Path, goal: tuple[float, float]):  # type: ignore[no-untyped-def]
    """A point-robot solve on the three-room map from (1.5, 1.5) with the paper's direct actions
    (profile ``fast-direct``), 20 executions, no handover checks."""
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    settings = SolveSettings(
        library_dir=tmp_path / "library", executions=20, seed=0, profile="fast-direct",
        handover=False,
    )  # fmt: skip
    env = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": goal, "seed": 1})
    return Solver(env, settings, abstraction=three_room_abstraction()).solve()


def test_sac_learns_an_option_from_scratch_with_direct_actions(tmp_path: Path) -> None:
    """The paper's direct actions on a one-option plan: start and goal in one room, the option
    learned by SAC from nothing, its composed policy reliable."""
    result = _direct_solve(tmp_path, (2.5, 2.5))
    assert result.status == "solved", result.reason
    (option,) = result.options_in_plan
    assert result.learning[option]["steps"] > 0
    assert result.learning[option]["origin"] == "learned"
    assert result.success_rate >= 0.8, result.executions


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_sac_learns_the_options_from_scratch_with_direct_actions(tmp_path: Path) -> None:
    """The paper's direct actions (profile ``fast-direct``): every option of a three-option plan
    is learned by SAC (about 12k SAC steps, 5 minutes; the one-option test above covers it)."""
    result = _direct_solve(tmp_path, (6.5, 2.5))
    assert result.status == "solved", result.reason
    assert all(result.learning[o]["steps"] > 0 for o in result.options_in_plan)
    assert result.success_rate >= 0.8, result.executions


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--min-success", "1.5"], "--min-success must lie in"),
        (["--task", "1", "--start", "1,1"], "--start/--goal go with --map"),
        (["--recoveries", "-1"], "--recoveries must not be negative"),
    ],
)
def test_solve_cli_rejects_bad_options(extra: list[str], message: str, capsys) -> None:
    from sharp_mj.cli.main import main

    assert main(["solve", "--robot", "point", "--env", "s1", "--no-record", *extra]) == 2
    assert message in capsys.readouterr().err


def test_unreliable_options_cost_more_and_call_for_one_new_plan(tmp_path: Path) -> None:
    import math

    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import centroid_options
    from sharp_mj.planning.costs import planning_cost
    from sharp_mj.planning.result import SolveResult

    abstraction = three_room_abstraction()
    # 17 of 20 episodes: the posterior mean 18 / 22; 20 of 20: 21 / 22, cheaper with 100 of 100.
    weak = LibraryEntry("c0-1", "learned", cost=50.0, success_rate=0.85, episodes=20)
    sure = LibraryEntry("c1-2", "learned", cost=50.0, success_rate=1.0, episodes=20)
    surer = replace(sure, episodes=100)
    assert planning_cost(weak, 1000.0) == pytest.approx(50.0 - 1000.0 * math.log(18 / 22))
    assert planning_cost(sure, 1000.0) == pytest.approx(50.0 - 1000.0 * math.log(21 / 22))
    assert 50.0 < planning_cost(surer, 1000.0) < planning_cost(sure, 1000.0)
    assert planning_cost(weak, 0.0) == 50.0
    # An entry that does not record its episodes (an older library) is read as 20.
    assert planning_cost(replace(sure, episodes=0), 1000.0) == planning_cost(sure, 1000.0)

    option = centroid_options(abstraction, 0.5)[0]
    library = {option.id: weak}  # as if just learned at 85 %
    settings = SolveSettings(library_dir=tmp_path / "lib")
    rules, result = Replanning(library, settings), SolveResult(status="running")
    assert not rules.replan_after(option, result)  # reused, not learned now
    result.options_learned.append(option.id)
    assert rules.replan_after(option, result)
    assert not rules.replan_after(option, result)  # once per option
    # A handover measured lower makes the option less reliable, one measured higher does not.
    handed = LibraryEntry("c1-2", "learned", cost=50.0, success_rate=0.95, episodes=20,
                          handovers={"a": {"success_rate": 1.0, "episodes": 20},
                                     "b": {"success_rate": 0.8, "episodes": 20}})  # fmt: skip
    assert planning_cost(handed, 1000.0) == pytest.approx(50.0 - 1000.0 * math.log(17 / 22))
    library[option.id] = handed
    assert Replanning(library, settings).replan_after(option, result)
    library[option.id] = weak
    paper = Replanning(library, replace(settings, failure_cost=0.0))
    assert not paper.replan_after(option, SolveResult("running", options_learned=[option.id]))


def test_a_derived_leg_target_follows_the_plan_length(tmp_path: Path) -> None:
    """With ``plan_success``, an option that passes the fixed 90 % calls for a new plan in a
    plan long enough that its estimate falls short of the leg target, and not in a short one."""
    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import centroid_options
    from sharp_mj.planning.result import SolveResult

    option = centroid_options(three_room_abstraction(), 0.5)[0]
    good = LibraryEntry(option.id, "learned", cost=50.0, success_rate=0.95, episodes=100)
    learned = SolveResult("running", options_learned=[option.id])
    fixed = SolveSettings(library_dir=tmp_path / "lib")
    derived = replace(fixed, plan_success=0.9)
    assert not Replanning({option.id: good}, fixed).replan_after(option, learned, legs=20)
    # 96 of 102 is 0.941: above 0.9 ** (1 / 1), below 0.9 ** (1 / 20) = 0.995.
    assert not Replanning({option.id: good}, derived).replan_after(option, learned, legs=1)
    assert Replanning({option.id: good}, derived).replan_after(option, learned, legs=20)
    assert Replanning({option.id: good}, derived).derived_target(20) == pytest.approx(0.9**0.05)
    assert Replanning({option.id: good}, fixed).derived_target(20) is None


def test_an_unreliable_new_option_replans_before_its_handover_is_checked(tmp_path: Path) -> None:
    """An option just learned below 90 % calls for a new plan before any handover fine-tuning;
    where the next plan keeps it, its handover is checked then, and no second plan is asked."""
    from types import SimpleNamespace

    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import centroid_options
    from sharp_mj.planning.composed_policy import Stage
    from sharp_mj.planning.result import SolveResult

    abstraction = three_room_abstraction()
    first, option = centroid_options(abstraction, 0.5)[:2]
    library = {option.id: LibraryEntry(option.id, "learned", cost=50.0, success_rate=0.85)}
    settings = SolveSettings(library_dir=tmp_path / "lib")
    previous = Stage(first, None, None)  # type: ignore[arg-type]
    this = Stage(option, None, None)  # type: ignore[arg-type]
    checked: list[str] = []

    def handover(before: Stage, stage: Stage, *_: object, **__: object) -> Stage:
        checked.append(f"{before.option.id} -> {stage.option.id}")
        return stage

    learn_deferred: list[bool] = []

    def stage(*_: object, **kwargs: object) -> Stage:
        learn_deferred.append(bool(kwargs["learn_deferred"]))
        return this

    refiner = SimpleNamespace(stage=stage, handover=handover)
    rules, result = (
        Replanning(library, settings),
        SolveResult("running", options_learned=[option.id]),
    )
    start = np.zeros(2)
    assert rules.take(option, [previous], start, result, refiner) == (this, True)  # type: ignore[arg-type]
    assert checked == []  # no handover fine-tuning for an option the next plan may go around
    assert rules.take(option, [previous], start, result, refiner) == (this, False)  # type: ignore[arg-type]
    assert checked == [f"{first.id} -> {option.id}"]
    # A deferred option is used as it is until it has had its new plan, then learned; one
    # from an earlier solve is learned at once (the plan that keeps it knew its success).
    assert learn_deferred == [False, True]
    Replanning(library, settings).take(option, [previous], start, SolveResult("running"), refiner)  # type: ignore[arg-type]
    assert learn_deferred[-1] is True
    # A reliable option has its handover checked at once and asks for no new plan.
    library[option.id] = LibraryEntry(option.id, "learned", cost=50.0, success_rate=0.95)
    assert Replanning(library, settings).take(option, [previous], start, result, refiner) == (  # type: ignore[arg-type]
        this,
        False,
    )
    assert len(checked) == 3  # (the option from an earlier solve had its handover checked)


def test_options_learned_ahead_decide_the_next_plan_before_any_is_refined(tmp_path: Path) -> None:
    """After a plan's options are learned on workers, one below ``min_success`` is left out and
    one below 90 % asks for a new plan at once; reliable ones and reused ones change nothing."""
    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import centroid_options
    from sharp_mj.planning.high_level_plan import HighLevelPlan
    from sharp_mj.planning.result import SolveResult

    abstraction = three_room_abstraction()
    library: dict[str, LibraryEntry] = {}
    settings = SolveSettings(library_dir=tmp_path / "lib")
    options = centroid_options(abstraction, 0.5)[:3]
    plan = HighLevelPlan(tuple(options), 0.0)
    result = SolveResult("running", options_learned=[o.id for o in options])

    def learned(*successes: float) -> None:
        for o, p in zip(options, successes, strict=True):
            library[o.id] = LibraryEntry(o.id, "learned", cost=9.0, success_rate=p)

    learned(1.0, 0.95, 1.0)
    rules = Replanning(library, settings)
    assert rules.usable_after_learning(options, plan, result)
    learned(1.0, 0.3, 0.8)
    assert not rules.usable_after_learning(options, plan, result)
    assert rules.excluded == {options[1].id} and rules.replanned == {options[2].id}
    # A reused option (an earlier solve's) was planned with its measured cost already.
    reused = SolveResult("running", options_reused=[options[2].id])
    assert Replanning(library, settings).usable_after_learning(options[2:], plan, reused)


def test_unlearned_options_are_estimated_like_the_learned_ones(tmp_path: Path) -> None:
    """Scale: the median ratio of learned mean steps to estimate; offset: the mean failure cost
    of the learned options a plan may use (those at ``min_success`` or above)."""
    import math

    from sharp_mj.learning.library import LibraryEntry
    from sharp_mj.options.endpoints import centroid_options

    path = save_map(three_room_map(), tmp_path / "three.yaml")
    env = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5)})
    abstraction = three_room_abstraction()
    options = centroid_options(abstraction, 0.5)
    assert len(options) >= 4
    step = float(env.physics.robot.step_bound[0])
    learned = {
        o.id: LibraryEntry(
            o.id, "learned", cost=2.0 * o.euclidean_cost / step, success_rate=p, episodes=20
        )
        for o, p in zip(options, (1.0, 0.9, 0.8, 0.3), strict=False)
    }
    rules = Replanning({}, SolveSettings(library_dir=tmp_path / "lib"))
    scale, offset = rules.estimates(options, learned, step)
    assert scale == pytest.approx(2.0)
    # Posterior means (k + 1) / (n + 2) of 20, 18 and 16 successes in 20 episodes.
    means = (21 / 22, 19 / 22, 17 / 22)
    assert offset == pytest.approx(-1000.0 * sum(math.log(m) for m in means) / 3)
    few = dict(list(learned.items())[:2])
    assert rules.estimates(options, few, step) == (1.0, 0.0)
    paper = Replanning({}, SolveSettings(library_dir=tmp_path / "lib", calibrate_estimates=False))
    assert paper.estimates(options, learned, step) == (1.0, 0.0)
