"""Recovery during execution: a drifting or stalled composed policy plans again over the library.

A real solve on the three-room map fills the library (left -> middle -> right); executions that
start in the middle room with a hand-made first stage that drives the robot back into the left
room (a drift) or stands still (no progress) must go on from where the robot is, with the
library's options, and reach the goal; without recovery the same episodes fail.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from sharp_mj import tasks
from sharp_mj.core.events import Recorder
from sharp_mj.core.maps import save_map
from sharp_mj.planning.composed_policy import ComposedPolicy, Stage, execute
from sharp_mj.planning.recovery import LibraryRecovery
from sharp_mj.planning.result import ExecutionResult
from sharp_mj.planning.solver import Solver, SolveSettings
from sharp_mj.replay.cli import describe
from sharp_mj.replay.mcap_sink import McapSink
from sharp_mj.replay.reader import read_recording
from sharp_mj.replay.rerun_sink import RerunSink
from tests.planner_maps import three_room_abstraction, three_room_map

GOAL = (11.0, 3.0)


class Constant:
    """A hand-made option policy: the same normalised action everywhere."""

    def __init__(self, action: tuple[float, float]) -> None:
        self.value = np.asarray(action, dtype=float)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        return self.value.copy(), None


@pytest.fixture(scope="module")
def solved(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A solve from the left room to the right one (no executions): its library and solver."""
    root = tmp_path_factory.mktemp("recovery")
    path = save_map(three_room_map(), root / "three.yaml")
    abstraction = three_room_abstraction()
    env = tasks.load("point", path, task_kwargs={"start": (1.5, 1.5), "goal": GOAL, "seed": 1})
    settings = SolveSettings(library_dir=root / "library", executions=0, seed=0)
    solver = Solver(env, settings, abstraction=abstraction)
    result = solver.solve()
    assert result.status == "solved", result.reason
    return {"path": path, "abstraction": abstraction, "solver": solver, "options": solver.options}


def _middle_start(solved: dict[str, Any], first: Constant) -> tuple[ComposedPolicy, Any]:
    """An execution from the middle room whose only stage acts with ``first`` on the option
    from the middle room to the right one."""
    abstraction = solved["abstraction"]
    env = tasks.load(
        "point", solved["path"], task_kwargs={"start": (6.0, 2.0), "goal": GOAL, "seed": 3}
    )
    middle, right = (abstraction.alpha([x, 2.0]) for x in (6.0, 10.0))
    option = next(o for o in solved["options"] if o.states == (middle, right))
    reward = (
        solved["solver"].refiner.stored_stage(option, solved["solver"].library[option.id]).reward
    )
    robot = env.physics.robot
    return ComposedPolicy([Stage(option, reward, first)], abstraction, robot), env


def _recovery(solved: dict[str, Any], limit: int = 3) -> LibraryRecovery:
    solver: Solver = solved["solver"]
    recovery = solver.recovery()
    recovery.limit = limit
    return recovery


def test_a_drift_plans_again_over_the_library_and_reaches_the_goal(solved) -> None:
    policy, env = _middle_start(solved, Constant((-1.0, 0.0)))
    without = execute(policy, env)
    assert without.status == "drift" and without.recoveries == ()

    env.task.set_next_episode(0)
    result = execute(policy, env, recovery=_recovery(solved))
    assert result.success, result
    (recovered,) = result.recoveries
    left = solved["abstraction"].alpha([2.0, 2.0])
    assert recovered.reason == "drift" and recovered.state == left
    assert recovered.step == without.steps  # where the execution without recovery ended
    plan = recovered.option_ids
    assert plan[0].startswith("recover[") and plan[-1].endswith(
        f"goal[{GOAL[0]:.2f},{GOAL[1]:.2f}]"
    )
    library = solved["solver"].library
    learned_between = [o for o in plan[1:-1]]
    assert len(learned_between) == 2 and all(library[o].status == "learned" for o in plan[1:-1])
    assert result.option_sequence[-len(plan) :] == plan


def test_an_option_without_progress_plans_again_after_its_step_limit(solved) -> None:
    policy, env = _middle_start(solved, Constant((0.0, 0.0)))
    without = execute(policy, env)
    assert without.status == "timeout"

    env.task.set_next_episode(0)
    result = execute(policy, env, recovery=_recovery(solved))
    assert result.success, result
    (recovered,) = result.recoveries
    assert recovered.reason == "no_progress"
    assert recovered.step == policy.plan[0].step_limit
    assert len(recovered.option_ids) == 3  # a leg to the option's start, the option, the last leg


def test_recoveries_are_bounded_per_execution(solved) -> None:
    """A recovery that hands back the drifting stage each time: the execution ends as a drift
    after ``limit`` recoveries."""
    policy, env = _middle_start(solved, Constant((-1.0, 0.0)))

    class Again:
        limit = 2

        def replan(self, q: Any) -> tuple[Stage, ...]:
            return policy.plan

    result = execute(policy, env, recovery=Again())
    assert result.status == "drift"
    assert [r.reason for r in result.recoveries] == ["drift", "drift"]
    assert policy.stages == policy.plan  # a new execution starts from the plan again
    execute(policy, env)
    assert policy.stages == policy.plan


def test_every_recovery_shows_in_the_recordings_and_replay_info(solved, tmp_path: Path) -> None:
    policy, env = _middle_start(solved, Constant((-1.0, 0.0)))
    recorder = Recorder([McapSink(tmp_path / "x.mcap"), RerunSink(tmp_path / "x.rrd", run_id="x")])
    env.set_recorder(recorder, kind="execution")
    result: ExecutionResult = execute(policy, env, recovery=_recovery(solved))
    recorder.close()
    assert result.success and len(result.recoveries) == 1

    rec = read_recording(tmp_path / "x.mcap")
    (episode,) = rec.episodes
    (read,) = episode.recoveries
    expected = result.recoveries[0]
    assert (read.step, read.reason, read.state, read.option_ids) == (
        expected.step,
        expected.reason,
        expected.state,
        expected.option_ids,
    )
    text = describe(rec)
    assert f"recovery after step {expected.step} (drift" in text
    assert "recoveries: 1 in 1 episodes" in text
    # The Rerun log of the episode: its start, its switches, the recovery, its end.
    rows = sum(
        chunk.num_rows
        for chunk in RrdReader(tmp_path / "x.rrd").stream().to_chunks()
        if chunk.entity_path == "/log/episodes/e0000" and "step" in chunk.timeline_names
    )
    assert rows == 2 + len(episode.switches) + 1


def _middle_to_right() -> tuple[Any, Any, np.ndarray, np.ndarray, int, int, int]:
    """The three-room abstraction, a start in the middle room, a goal in the right one, and
    the centroid plan between them: ``(abstraction, plan, start, goal, left, middle, right)``."""
    from sharp_mj.options.endpoints import centroid_options
    from sharp_mj.planning.high_level_plan import plan_options

    abstraction = three_room_abstraction()
    start, goal = np.array([6.0, 2.0]), np.array([10.0, 2.0])
    left, middle = abstraction.alpha(np.array([2.0, 2.0])), abstraction.alpha(start)
    right = abstraction.alpha(goal)
    assert len({left, middle, right}) == 3
    plan = plan_options(
        centroid_options(abstraction, 0.5),
        start_state=middle,
        goal_state=right,
        start_position=start,
        goal_position=goal,
        costs={},
        step_length=0.1,
    )
    assert plan is not None
    return abstraction, plan, start, goal, left, middle, right


@pytest.mark.parametrize("room", [False, True])
def test_a_cars_first_leg_may_turn_in_the_neighbours_of_its_start_state(room: bool) -> None:
    """A start in the middle room, a goal in the right one: the first leg may visit the left
    room only with ``turning_room`` (a car's turn to its first heading)."""
    from sharp_mj.planning.chain import TaskLegs, task_chain

    abstraction, plan, start, goal, left, middle, right = _middle_to_right()
    legs = TaskLegs(abstraction=abstraction, radius=0.5, goal_tolerance=0.3, turning_room=room)
    first = task_chain(legs, plan, start, middle, goal, right)[0]
    assert (left in first.allowed) is room
    assert middle in first.allowed


def test_an_interface_plan_from_the_goals_own_state_is_the_leg_to_the_goal() -> None:
    """A recovery whose robot drifted into the goal's state plans no option; with interface
    options that plan's one node is the state itself (not an interface pair)."""
    from sharp_mj.options.endpoints import interface_options
    from sharp_mj.planning.chain import TaskLegs, task_chain
    from sharp_mj.planning.high_level_plan import plan_options

    abstraction = three_room_abstraction()
    here, goal = np.array([9.0, 2.0]), np.array([10.0, 2.0])
    state = abstraction.alpha(goal)
    assert abstraction.alpha(here) == state
    plan = plan_options(
        interface_options(abstraction, 0.5),
        start_state=state,
        goal_state=state,
        start_position=here,
        goal_position=goal,
        costs={},
        step_length=0.1,
        interfaces=abstraction.interfaces,
    )
    assert plan is not None and plan.options == () and plan.nodes == (state,)
    legs = TaskLegs(abstraction=abstraction, radius=0.5, goal_tolerance=0.3, interface=True)
    chain = task_chain(legs, plan, here, state, goal, state)
    assert len(chain) == 1
    assert chain[0].termination.center == tuple(goal.tolist())
    assert chain[0].termination.radius == 0.3


def test_the_first_leg_may_visit_the_states_a_jittered_start_lies_in() -> None:
    """``start_room``: a start perturbed across a border is inside the first leg's states."""
    from sharp_mj.planning.chain import TaskLegs, task_chain

    abstraction, plan, start, goal, left, middle, right = _middle_to_right()
    legs = TaskLegs(abstraction=abstraction, radius=0.5, goal_tolerance=0.3)
    plain = task_chain(legs, plan, start, middle, goal, right)[0]
    jittered = task_chain(legs, plan, start, middle, goal, right, start_room=(left,))[0]
    assert left not in plain.allowed
    assert left in jittered.allowed and set(plain.allowed) <= set(jittered.allowed)
