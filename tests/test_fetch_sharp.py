"""SHARP end to end on the Fetch arm: a manipulation task of M1 solved through the workspace
abstraction, with options in the 8-D configuration space, and its composed policy executed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.abstraction.training.workspace_dataset import opening_label
from sharp_mj.abstraction.workspace import DEFAULT_GRID, reachable_voxels, voxelize
from sharp_mj.abstraction.workspace_abstraction import WorkspaceAbstraction, abstract_workspace
from sharp_mj.baselines.rrt_replan import RRTReplan
from sharp_mj.environments import scenes
from sharp_mj.planning.solver import Solver, SolveSettings
from sharp_mj.robots_xml.fetch import Fetch
from sharp_mj.tasks.environment import SharpEnvironment


def _m1_abstraction(env: SharpEnvironment) -> WorkspaceAbstraction:
    """M1's workspace abstraction from the scene's known openings (no predictor)."""
    world = env.physics.world
    occupied = voxelize(world.scene)
    reachable = reachable_voxels(world, samples=40_000, seed=0, occupied=occupied)
    used = np.ones(DEFAULT_GRID.shape, dtype=np.int32)
    label = opening_label(scenes.openings("m1"), used, 1, reachable, occupied)
    return abstract_workspace(Fetch(), "m1", occupied, reachable, label.astype(np.float32))


@pytest.mark.timeout(900)
def test_sharp_solves_a_shelf_to_shelf_task(tmp_path: Path) -> None:
    """Shelf 0 left to shelf 1 right (task 1) under light noise: a plan through the workspace
    abstraction's cells, options in the 8-D configuration space, and a composed policy that
    reaches the goal. Which plan the guide searches lead to, and whether the follower alone
    meets the criterion on its options, differs with the floating point of the machine
    (docs/reproducibility.md); nothing here depends on it."""
    env = tasks.load("fetch", "m1", task_kwargs={"task_id": 1, "seed": 0, "noise": 0.05})
    abstraction = _m1_abstraction(env)
    # The budget leaves room for a loaded CI machine.
    settings = SolveSettings(budget_s=600.0, executions=10, library_dir=tmp_path / "library")
    result = Solver(env, settings, abstraction=abstraction).solve()
    assert result.status == "solved", result.reason
    assert result.success_rate >= 0.8, result.executions
    # pi_0 to a cell's centroid, the options between cells (none where the first leg may end at
    # a neighbour of the start's cell), pi_n+1 from a cell's centroid: never one leg from start
    # to goal, since they lie in different cells.
    first, *_, last = result.options_in_plan
    assert ">goal[" not in first and last.endswith("]") and ">goal[" in last
    start, goal = scenes.TASKS["m1"][1].start, scenes.TASKS["m1"][1].goal
    assert abstraction.alpha(start) != abstraction.alpha(goal)
    reached = [e for e in result.executions if e["status"] == "reached_goal"]
    assert reached and all(e["steps"] < 300 for e in reached)


@pytest.mark.timeout(900)
def test_sac_learns_an_arm_option_the_follower_cannot_do_inside_a_solve(tmp_path: Path) -> None:
    """Beside the cabinet to shelf 0 left (task 0) with guides planned without clearance
    (``epsilon=0``): a guide that touches the boards makes the noisy guide follower collide in
    part of its episodes, so on any machine the plan holds an option below the criterion, which
    SAC must learn. Which guide touches the boards follows from the solve's seed and the leg's
    name (measured with seed 1: the follower 35 %, 100 % after 4,000 SAC steps; with seed 2 the
    guide keeps clear and the follower meets the criterion)."""
    env = tasks.load("fetch", "m1", task_kwargs={"task_id": 0, "seed": 0, "noise": 0.05})
    settings = SolveSettings(
        budget_s=600.0, executions=10, epsilon=0.0, library_dir=tmp_path / "library", seed=1
    )
    solver = Solver(env, settings, abstraction=_m1_abstraction(env))
    assert solver.settings.profile == "fast"  # the arm's default
    result = solver.solve()
    assert result.status == "solved", result.reason
    criterion = solver.profile.threshold
    learned = {
        option: record
        for option, record in result.learning.items()
        if record["evaluations"][0][1] < criterion
    }
    assert learned, result.learning  # a follower below the criterion
    for option, record in learned.items():
        (_, start), *_ = record["evaluations"]
        assert record["steps"] > 0, (option, record)  # learning ran SAC on the arm ...
        assert record["success_rate"] > start, (option, record)  # ... and raised its success
    assert result.success_rate >= 0.8, result.executions


def test_rrt_replan_plans_in_the_joint_space() -> None:
    """Task 0 of M1 (beside the cabinet to shelf 0 left), measured: solved in 10-20 s alone.

    The budget only stops a run that would never end: a wall-clock budget near the measured time
    fails under two busy test workers, so it is set far above it.
    """
    env = tasks.load("fetch", "m1", task_kwargs={"task_id": 0, "seed": 0})
    result = RRTReplan(env, budget_s=600.0, executions=5, seed=0).solve()
    assert result.status == "solved", result.reason
    assert result.learning["rrt-replan"]["plans"] >= 1
    assert 0.0 <= result.success_rate <= 1.0 and len(result.executions) == 5
