"""Reliability targets derived from a plan's length, and what an evaluation shows of them."""

from __future__ import annotations

from pathlib import Path

import pytest
from scipy.stats import beta

from sharp_mj import tasks
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.maps import save_map
from sharp_mj.planning.reliability import SuccessEstimate, episodes_to_show, leg_target
from sharp_mj.planning.solver import Solver, SolveSettings
from tests.planner_maps import three_room_abstraction, three_room_map


def test_a_flawless_evaluation_of_20_episodes_cannot_tell_85_from_99_percent() -> None:
    flawless = SuccessEstimate(20, 20)
    assert flawless.mean == pytest.approx(21 / 22)
    assert flawless.lower(0.95) == pytest.approx(0.05 ** (1 / 21))  # Beta(21, 1)'s 5 % quantile
    assert flawless.lower(0.95) < 0.87
    some = SuccessEstimate.of_rate(0.85, 20)
    assert (some.successes, some.failures) == (17, 3)
    assert some.lower(0.9) == pytest.approx(beta.ppf(0.1, 18, 4))
    with pytest.raises(ArgumentError, match="successes must lie"):
        SuccessEstimate(21, 20)


def test_leg_targets_and_the_episodes_that_show_them() -> None:
    assert leg_target(0.9, 1) == pytest.approx(0.9)
    assert leg_target(0.9, 20) == pytest.approx(0.99475, abs=1e-5)
    assert leg_target(0.9, 20) ** 20 == pytest.approx(0.9)
    for target in (0.9, 0.95, 0.99, leg_target(0.9, 20)):
        n = episodes_to_show(target)
        assert SuccessEstimate(n, n).mean >= target > SuccessEstimate(n - 1, n - 1).mean
    assert episodes_to_show(0.995) == 198
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ArgumentError):
            leg_target(bad, 3)
    with pytest.raises(ArgumentError, match="at least one leg"):
        leg_target(0.9, 0)
    with pytest.raises(ArgumentError, match="plan_success"):
        SolveSettings(plan_success=1.0)


def test_a_solve_with_a_plan_success_extends_flawless_evaluations(tmp_path: Path) -> None:
    """The three-room task with ``plan_success``: every option the plan takes at 100 % on its
    evaluation is evaluated again until its estimate can show the leg target, up to the cap."""
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    settings = SolveSettings(
        library_dir=tmp_path / "library",
        executions=0,
        seed=0,
        plan_success=0.95,
        max_evaluation_episodes=40,
    )
    env = tasks.load(
        "point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5), "seed": 1}
    )
    solver = Solver(env, settings, abstraction=three_room_abstraction())
    result = solver.solve()
    assert result.status == "solved", result.reason
    target = leg_target(0.95, len(result.options_in_plan))  # 0.983: 57 flawless episodes
    assert episodes_to_show(target) > 40
    entries = [solver.library[k] for k in result.options_in_plan]
    assert all(e.episodes >= 20 for e in entries)
    flawless = [e for e in entries if e.success_rate == 1.0]
    assert flawless, [(e.option_id, e.success_rate) for e in entries]
    assert all(e.episodes == 40 for e in flawless)
    assert "evaluation" in result.stage_times_s
    # The same task again from the same library: nothing left to evaluate further.
    second = Solver(env, settings, abstraction=three_room_abstraction())
    again = second.solve()
    assert again.status == "solved" and not again.options_learned
    assert "evaluation" not in again.stage_times_s
    assert [second.library[k].episodes for k in result.options_in_plan] == [
        e.episodes for e in entries
    ]
