"""The baselines: RRT-replan's plan-execute-replan loop and flat SAC's task, on real maps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.baselines.flat_sac import (
    GOAL_REWARD,
    STEP_REWARD,
    goal_observation,
    make_goal_environment,
)
from sharp_mj.baselines.methods import solve
from sharp_mj.baselines.rrt_replan import RRTReplan
from sharp_mj.cli.main import main
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.planning.solver import SolveSettings
from sharp_mj.tasks.reach import Status


def _shove(env: tasks.SharpEnvironment, distance: float) -> bool:
    """Move the robot ``distance`` [m] sideways to a free configuration in sight of where it was
    (clear all the way, so a follower can drive back along the shove); False if none."""
    checker = CollisionChecker(env.physics.world, margin=0.1)
    q = env.physics.configuration()
    for angle in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        moved = q.copy()
        moved[:2] += distance * np.array([np.cos(angle), np.sin(angle)])
        if all(checker.is_free(q + f * (moved - q)) for f in np.linspace(0.1, 1.0, 10)):
            env.physics.set_configuration(moved)
            return True
    return False


def test_rrt_replan_replans_after_a_forced_deviation() -> None:
    env = tasks.load("point", "s1", task_kwargs={"task_id": 0, "noise": 0.0, "seed": 3})
    shoved: list[int] = []

    def disturb(env: tasks.SharpEnvironment, step: int) -> None:
        # 0.7 m: beyond the 0.5 m deviation at which it replans, and within twice the 0.4 m
        # look-ahead, so the follower of the joined segments drives across the shove's gap.
        if step == 25 and not shoved and _shove(env, 0.7):
            shoved.append(step)

    rrt = RRTReplan(env, budget_s=60.0, executions=3, seed=0, disturb=disturb)
    result = rrt.solve()
    assert shoved == [25]
    assert result.status == "solved", result.reason
    assert "off the plan" in rrt.replans and rrt.plans >= 2
    assert result.learning["rrt-replan"]["replans"] == len(rrt.replans)
    # The solution followed the first plan up to the shove, then the plan from where the robot
    # was pushed; executed without replanning and without noise, it reaches the goal.
    assert result.success_rate == 1.0 and len(result.executions) == 3
    assert result.time_to_policy_s > 0 and result.mean_steps > 0


def test_the_papers_rrt_replan_hands_the_plan_to_the_controller_in_sequence() -> None:
    """Without noise the sequence reaches the goal; the tracker targets the plan's
    configurations in order, one per control step, whether the robot got there or not."""
    from sharp_mj.baselines.methods import solve
    from sharp_mj.baselines.rrt_replan import SequenceTracker

    env = tasks.load("point", "s1", task_kwargs={"task_id": 0, "noise": 0.0, "seed": 3})
    result = solve("rrt-replan-paper", env, SolveSettings(budget_s=60.0, executions=2))
    assert result.method == "rrt-replan-paper" and result.status == "solved", result.reason
    assert "rrt-replan-paper" in result.learning
    assert result.success_rate == 1.0
    robot = env.physics.robot
    bound = float(robot.step_bound[0])
    path = np.array([[0.0, 0.0], [bound, 0.0], [2 * bound, 0.0], [2 * bound, bound]])
    tracker = SequenceTracker(robot, path)
    assert np.allclose(tracker.action(np.array([0.0, 0.0])), [bound, 0.0])
    # The robot lagged half a step: the next configuration is the target all the same.
    assert np.allclose(tracker.action(np.array([0.5 * bound, 0.0])), [bound, 0.0])
    assert np.allclose(tracker.action(np.array([2 * bound, 0.0])), [0.0, bound])
    assert np.allclose(tracker.action(np.array([2 * bound, 0.5 * bound])), [0.0, 0.5 * bound])
    assert tracker.index == 3
    tracker.reset()
    assert tracker.index == 0


def test_rrt_replan_gives_timeout_when_the_budget_is_spent() -> None:
    env = tasks.load("husky", "s1", task_kwargs={"task_id": 0, "seed": 0})
    result = RRTReplan(env, budget_s=0.0, executions=1).solve()
    assert result.status == "timeout" and "budget" in result.reason
    assert result.executions == []


def test_rrt_replan_is_deterministic_for_a_seed() -> None:
    def run() -> tuple[float, list[int]]:
        env = tasks.load("point", "s1", task_kwargs={"task_id": 1, "seed": 5})
        result = RRTReplan(env, budget_s=60.0, executions=2, seed=4).solve()
        return result.success_rate, [e["steps"] for e in result.executions]

    assert run() == run()


def test_flat_sac_reward_cases() -> None:
    base = tasks.load("husky", "s1", task_kwargs={"task_id": 0, "seed": 0})
    env = make_goal_environment(base, seed=1)
    robot = env.physics.robot
    ts = env.reset()
    goal = np.asarray(base.task.goal.configuration)
    # The observation: configuration (yaw as cos, sin) and the vector to the goal.
    q = env.physics.configuration()
    expected = goal_observation(robot, q, q[:2], np.asarray(base.task.goal.position))
    np.testing.assert_allclose(ts.observation["observation"], expected)
    np.testing.assert_allclose(expected[-2:], goal[:2] - q[:2])
    assert expected.shape == (6,)  # x, y, cos, sin, dx, dy

    # An ordinary step costs one.
    ts = env.step(np.zeros(robot.dim))
    assert ts.reward == STEP_REWARD and not ts.last()

    # Reaching the goal pays the terminal reward and ends the episode.
    env.reset()
    env.physics.set_configuration(goal)
    ts = env.step(np.zeros(robot.dim))
    assert ts.reward == GOAL_REWARD and ts.last() and env.status is Status.REACHED_GOAL

    # A collision ends the episode as a failure.
    env.reset()
    wall = goal.copy()
    occ = base.physics.world.scene.occupancy
    assert occ is not None
    rows, cols = np.nonzero(occ.occupied)
    wall[:2] = occ.center_of(np.array([[rows[len(rows) // 2], cols[len(cols) // 2]]]))[0]
    env.physics.set_configuration(wall)
    ts = env.step(np.zeros(robot.dim))
    assert ts.last() and env.status is Status.COLLISION and ts.reward == STEP_REWARD


def test_flat_sac_reports_timeout_with_its_best_evaluation(tmp_path: Path) -> None:
    env = tasks.load("point", "s1", task_kwargs={"task_id": 0, "seed": 0})
    result = solve("sac", env, SolveSettings(budget_s=1.0, executions=2, library_dir=tmp_path))
    assert result.method == "sac" and result.status == "timeout"
    flat = result.learning["flat"]
    assert flat["stopped"] == "deadline" and flat["evaluations"]
    assert "best evaluation success" in result.reason


def test_solve_cli_runs_a_baseline_and_writes_the_common_json(tmp_path: Path) -> None:
    out = tmp_path / "rrt.json"
    code = main(
        [
            "solve",
            "--method",
            "rrt-replan",
            "--robot",
            "point",
            "--env",
            "s1",
            "--task",
            "2",
            "--budget",
            "60",
            "--executions",
            "3",
            "--json",
            str(out),
            "--record-dir",
            str(tmp_path / "rec"),
        ]
    )
    data = json.loads(out.read_text())
    assert code == 0 and data["status"] == "solved" and data["method"] == "rrt-replan"
    for key in ("success_rate", "executions", "mean_steps", "time_to_policy_s", "stage_times_s"):
        assert key in data
    assert len(data["executions"]) == 3
    assert list((tmp_path / "rec").glob("*.mcap"))


def test_solve_cli_rejects_an_unknown_method(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["solve", "--method", "dqn", "--env", "s1"])
    assert (
        "sharp, sharp-prior, sac, rrt-replan, rrt-replan-paper"
        in capsys.readouterr().err.replace("'", "")
    )
