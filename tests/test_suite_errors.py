"""Bad input to the suite gives a clear error naming the problem."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.core.exceptions import InvalidActionError, MapError, TaskError, UnknownNameError


def test_unknown_robot_lists_choices() -> None:
    with pytest.raises(UnknownNameError, match="'husky'") as info:
        tasks.load("huskie", "s1", task_kwargs={"task_id": 0})
    assert isinstance(info.value, ValueError)


def test_unknown_environment_lists_choices() -> None:
    with pytest.raises(UnknownNameError, match="'s1'"):
        tasks.load("point", "s9", task_kwargs={"task_id": 0})


def test_unknown_task_kwargs(two_room_yaml: Path) -> None:
    with pytest.raises(TaskError, match="unknown task_kwargs 'nois'; valid:"):
        tasks.load(
            "point", two_room_yaml, task_kwargs={"start": (2, 5), "goal": (12, 5), "nois": 1}
        )


def test_bad_task_id_lists_ids() -> None:
    with pytest.raises(TaskError, match="task ids: 0, 1, 2, 3, 4"):
        tasks.load("point", "s1", task_kwargs={"task_id": 7})


def test_user_map_needs_start_and_goal(two_room_yaml: Path) -> None:
    with pytest.raises(TaskError, match="needs start and goal"):
        tasks.load("point", two_room_yaml)


@pytest.mark.parametrize(
    ("start", "goal", "problem"),
    [
        ((7.5, 2.0), (12.0, 5.0), "start .* is in collision"),
        ((3.0, 5.0), (7.5, 8.0), "goal .* is in collision"),
        ((30.0, 5.0), (12.0, 5.0), "outside the map"),
        ((3.0,), (12.0, 5.0), "needs 2 values"),
        ((3.0, float("nan")), (12.0, 5.0), "finite"),
    ],
)
def test_bad_start_or_goal(two_room_yaml: Path, start, goal, problem: str) -> None:
    with pytest.raises(TaskError, match=problem):
        tasks.load("point", two_room_yaml, task_kwargs={"start": start, "goal": goal})


def test_missing_map_file(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="not found"):
        tasks.load(
            "point", tmp_path / "nowhere.yaml", task_kwargs={"start": (1, 1), "goal": (2, 2)}
        )


@pytest.mark.parametrize("action", [np.zeros(3), np.array([np.nan, 0.0]), np.array([np.inf, 0.0])])
def test_bad_actions(two_room_yaml: Path, action: np.ndarray) -> None:
    env = tasks.load("point", two_room_yaml, task_kwargs={"start": (2, 5), "goal": (12, 5)})
    env.reset()
    with pytest.raises(InvalidActionError):
        env.step(action)


def test_bad_noise_and_seed(two_room_yaml: Path) -> None:
    base = {"start": (2, 5), "goal": (12, 5)}
    with pytest.raises(TaskError, match="noise must be >= 0"):
        tasks.load("point", two_room_yaml, task_kwargs={**base, "noise": -1})
    with pytest.raises(TaskError, match="seed"):
        tasks.load("point", two_room_yaml, task_kwargs={**base, "seed": -3})
    with pytest.raises(UnknownNameError, match="uniform_ball"):
        tasks.load("point", two_room_yaml, task_kwargs={**base, "noise_model": "laplace"})


def test_robot_that_cannot_use_an_environment() -> None:
    with pytest.raises(TaskError, match="robots for it: fetch"):
        tasks.load("husky", "m1", task_kwargs={"task_id": 0})
