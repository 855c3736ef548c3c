"""The recorder's sampling rules and the events an environment emits."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sharp_mj import tasks
from sharp_mj.core.events import EpisodeEnded, EpisodeStarted, Event, EventSink, Recorder, StepTaken


class ListSink(EventSink):
    def __init__(self) -> None:
        self.events: list[Event] = []
        self.closed = 0

    def handle(self, event: Event) -> None:
        self.events.append(event)

    def close(self) -> None:
        self.closed += 1


def _episodes(env: tasks.SharpEnvironment, n: int, steps: int) -> None:
    for _ in range(n):
        env.reset()
        for _ in range(steps):
            if env.step(np.array([0.1, 0.0])).last():
                break


def _env(path: Path) -> tasks.SharpEnvironment:
    return tasks.load("point", path, task_kwargs={"start": (2, 5), "goal": (6, 5), "seed": 4})


def test_evaluation_episodes_are_recorded_in_full(two_room_yaml: Path) -> None:
    sink = ListSink()
    env = _env(two_room_yaml)
    env.set_recorder(Recorder([sink]), kind="evaluation", option_id="o1")
    _episodes(env, 2, 100)
    starts = [e for e in sink.events if isinstance(e, EpisodeStarted)]
    ends = [e for e in sink.events if isinstance(e, EpisodeEnded)]
    steps = [e for e in sink.events if isinstance(e, StepTaken)]
    assert [s.episode for s in starts] == [0, 1] and len(ends) == 2
    assert all(e.status == "reached_goal" for e in ends)
    assert len(steps) == sum(e.steps for e in ends)
    assert steps[0].option_id == "o1" and steps[-1].done
    assert starts[1].seeds.episode == 1 and starts[0].environment["robot"] == "point"
    np.testing.assert_allclose(
        steps[0].target - starts[0].configuration, [0.1, 0.0], atol=0.05 + 1e-9
    )


def test_training_episodes_are_sampled(two_room_yaml: Path) -> None:
    sink = ListSink()
    env = _env(two_room_yaml)
    env.set_recorder(Recorder([sink], training_every=3), kind="training")
    _episodes(env, 7, 3)
    recorded = [e.episode for e in sink.events if isinstance(e, EpisodeStarted)]
    assert recorded == [0, 3, 6]
    sink_all = ListSink()
    env.set_recorder(Recorder([sink_all], training_every=3, record_all=True), kind="training")
    _episodes(env, 4, 2)
    assert len([e for e in sink_all.events if isinstance(e, EpisodeStarted)]) == 4


def test_off_switch_records_nothing(two_room_yaml: Path) -> None:
    sink = ListSink()
    recorder = Recorder([sink], enabled=False)
    env = _env(two_room_yaml)
    env.set_recorder(recorder, kind="evaluation")
    _episodes(env, 2, 5)
    recorder.close()
    assert sink.events == [] and sink.closed == 0


def test_close_is_idempotent() -> None:
    sink = ListSink()
    recorder = Recorder([sink])
    with recorder:
        pass
    recorder.close()
    assert sink.closed == 1 and not recorder.active


def test_a_reset_mid_episode_ends_the_recorded_episode(two_room_yaml: Path) -> None:
    sink = ListSink()
    env = _env(two_room_yaml)
    env.set_recorder(Recorder([sink]), kind="evaluation")
    env.reset()
    env.step(np.array([0.1, 0.0]))
    env.reset()
    ends = [e for e in sink.events if isinstance(e, EpisodeEnded)]
    assert len(ends) == 1 and ends[0].status == "abandoned" and ends[0].steps == 1
