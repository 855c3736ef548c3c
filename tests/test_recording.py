"""Recording: MCAP and Rerun sinks, the run recorder, its off switch and its exit paths."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rerun.chunk import RrdReader

from sharp_mj import tasks
from sharp_mj.core.events import (
    AbstractionDescribed,
    EpisodeEnded,
    EpisodeStarted,
    Event,
    EventSink,
    GuideComputed,
    OptionSwitched,
    PlanComputed,
    Recorder,
    RunStarted,
    SceneDescribed,
    StepTaken,
)
from sharp_mj.core.exceptions import RecordingError
from sharp_mj.replay.mcap_sink import McapSink
from sharp_mj.replay.metadata import metadata_for, sha256_text
from sharp_mj.replay.reader import read_recording
from sharp_mj.replay.rerun_sink import RerunSink
from sharp_mj.replay.session import open_run_recorder, record_environment

TASK = {"start": (2, 5), "goal": (6, 5), "seed": 4}


class ListSink(EventSink):
    def __init__(self) -> None:
        self.events: list[Event] = []

    def handle(self, event: Event) -> None:
        self.events.append(event)


def _env(yaml: Path) -> tasks.SharpEnvironment:
    return tasks.load("point", yaml, task_kwargs=TASK)


def _drive(env: tasks.SharpEnvironment, episodes: int, steps: int, switch_at: int = 10) -> None:
    """Drive toward the door (+x) for a few episodes, switching option once per episode."""
    for _ in range(episodes):
        env.set_option("o1")  # before the reset: the episode starts with o1, no switch event
        env.reset()
        for i in range(steps):
            if i == switch_at:
                env.set_option("o2")
            if env.step(np.array([0.1, 0.02])).last():
                break


def _abstraction(env: tasks.SharpEnvironment) -> AbstractionDescribed:
    occ = env.physics.world.scene.occupancy
    assert occ is not None
    labels = np.where(occ.occupied, -1, 0).astype(np.int32)
    labels[:, 76:][~occ.occupied[:, 76:]] = 1
    return AbstractionDescribed(
        labels=labels,
        resolution=occ.resolution,
        origin=occ.origin,
        region_centroids=np.array([[7.5, 5.05]]),
        endpoints=np.array([[3.7, 5.0], [7.5, 5.05], [11.2, 5.0]]),
    )


GUIDES = {
    "o1": np.array([[2.0, 5.0], [4.0, 5.0], [7.5, 5.05]]),
    "o2": np.array([[7.5, 5.05], [9.0, 5.0], [11.0, 5.0]]),
}


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory, two_room_yaml: Path) -> dict[str, Any]:
    """Two evaluation episodes plus hand-emitted planner events, through both sinks."""
    out = tmp_path_factory.mktemp("rec")
    env = _env(two_room_yaml)
    listed = ListSink()
    recorder = Recorder([McapSink(out / "r.mcap"), RerunSink(out / "r.rrd", run_id="r"), listed])
    meta = metadata_for(env, planner="hand")
    recorder.emit(RunStarted("r", meta))
    recorder.emit(SceneDescribed(env.physics.world))
    recorder.emit(_abstraction(env))
    for option_id, points in GUIDES.items():
        recorder.emit(GuideComputed(option_id, points))
    recorder.emit(PlanComputed(("o1", "o2"), 12.5))
    env.set_recorder(recorder, kind="evaluation")
    _drive(env, 2, 80)
    recorder.close()
    return {"out": out, "events": listed.events, "env": env, "meta": meta}


def test_mcap_round_trip_values_equal(run: dict[str, Any]) -> None:
    rec = read_recording(run["out"] / "r.mcap")
    events = run["events"]
    assert rec.complete and rec.problem is None
    assert rec.run is not None and rec.run.run_id == "r"
    assert rec.run.metadata == json.loads(json.dumps(run["meta"]))
    starts = [e for e in events if isinstance(e, EpisodeStarted)]
    steps = [e for e in events if isinstance(e, StepTaken)]
    ends = [e for e in events if isinstance(e, EpisodeEnded)]
    switches = [e for e in events if isinstance(e, OptionSwitched)]
    assert [e.start.episode for e in rec.episodes] == [s.episode for s in starts] == [0, 1]
    assert [e.end for e in rec.episodes] == ends
    assert [w for e in rec.episodes for w in e.switches] == switches and len(switches) == 2
    read_steps = [s for e in rec.episodes for s in e.steps]
    assert len(read_steps) == len(steps) > 20
    for a, b in zip(read_steps, steps, strict=True):
        for name in ("action", "target", "qpos", "qvel", "configuration"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        for name in (
            "episode",
            "step",
            "sim_time",
            "reward",
            "done",
            "option_id",
            "distance_to_goal",
        ):
            assert getattr(a, name) == getattr(b, name), name
    for a, b in zip(rec.episodes, starts, strict=True):
        assert a.start.seeds == b.seeds and a.start.kind == "evaluation"
        assert np.array_equal(a.start.qpos, b.qpos) and a.start.environment == b.environment
    assert rec.plans == (PlanComputed(("o1", "o2"), 12.5),)
    assert [g.option_id for g in rec.guides] == ["o1", "o2"]
    assert all(np.array_equal(g.points, GUIDES[g.option_id]) for g in rec.guides)
    world = run["env"].physics.world
    assert rec.scene is not None and rec.scene.xml == world.to_xml()
    assert rec.scene.mjcf_sha256 == sha256_text(world.to_xml()) == rec.metadata["mjcf_sha256"]
    occ = world.scene.occupancy
    assert rec.scene.occupancy is not None and rec.scene.occupancy.sha256() == occ.sha256()
    assert rec.abstraction is not None
    assert np.array_equal(rec.abstraction.labels, _abstraction(run["env"]).labels)
    assert np.array_equal(rec.abstraction.endpoints, _abstraction(run["env"]).endpoints)
    counts = rec.message_counts
    assert counts["/robot/pose"] == counts["/tf"] == counts["/episode/step"] == len(steps)


def test_metadata_names_robot_map_seeds_noise_and_code(run: dict[str, Any]) -> None:
    meta, env = run["meta"], run["env"]
    assert meta["robot"] == "point" and meta["task_kwargs"]["seed"] == 4
    assert meta["map"]["sha256"] == env.physics.world.scene.occupancy.sha256()
    assert meta["seeds"]["root_seed"] == 4
    assert set(meta["seeds"]["layout"]["streams"]) == {
        "initial_state",
        "control_noise",
        "planner",
        "learning",
    }
    assert meta["noise"]["model"] == "truncated_gaussian" and meta["noise"]["delta"] == 0.5
    assert meta["code"]["sharp_mj"] and meta["planner"] == "hand"
    assert len(meta["mjcf_sha256"]) == len(meta["robot_mjcf_sha256"]) == 64


def _rrd_rows(path: Path) -> dict[str, Counter[str]]:
    """Rows per entity: on the ``step`` timeline, static, and on the ``plan`` timeline."""
    rows: dict[str, Counter[str]] = {"step": Counter(), "static": Counter(), "plan": Counter()}
    for chunk in RrdReader(path).stream().to_chunks():
        names = chunk.timeline_names
        kind = "step" if "step" in names else "plan" if "plan" in names else "static"
        rows[kind][chunk.entity_path] += chunk.num_rows
    return rows


def test_rrd_read_back_with_per_entity_row_counts(run: dict[str, Any]) -> None:
    path = run["out"] / "r.rrd"
    reader = RrdReader(path)
    (store,) = reader.recordings()
    assert store.application_id == "sharp-mj" and store.recording_id == f"r-{os.getpid()}"
    assert len(reader.blueprints()) == 1
    counts = _rrd_rows(path)
    rows, static = counts["step"], counts["static"]
    events = run["events"]
    for start in (e for e in events if isinstance(e, EpisodeStarted)):
        k = start.episode
        n = sum(isinstance(e, StepTaken) and e.episode == k for e in events)
        key = f"e{k:04d}"
        assert rows[f"/world/episodes/{key}/point"] == n + 1  # the start plus one per step
        assert rows[f"/world/episodes/{key}/target"] == n
        assert rows[f"/plots/reward/{key}"] == rows[f"/plots/distance_to_goal/{key}"] == n
        assert rows[f"/world/episodes/{key}/guide"] == 2  # the first option and one switch
        assert static[f"/world/episodes/{key}/path"] == static[f"/world/episodes/{key}/target"] == 1
    for entity in ("obstacles", "floor"):
        assert static[f"/world/map/{entity}"] == 1
    for entity in ("/world/abstraction/rbvd", "/map/rbvd", "/map/occupancy", "/run/metadata"):
        assert static[entity] == 1
    assert static["/world/guides/o1"] == static["/world/guides/o2"] == 1
    assert counts["plan"] == Counter({"/log/plans": 1})


def test_rrd_poses_match_the_recorded_states(run: dict[str, Any]) -> None:
    steps = [e for e in run["events"] if isinstance(e, StepTaken) and e.episode == 1]
    for chunk in RrdReader(run["out"] / "r.rrd").stream().to_chunks():
        if chunk.entity_path != "/world/episodes/e0001/point":
            continue
        batch = chunk.to_record_batch()
        order = np.argsort(batch.column("step").to_numpy())
        xyz = np.array(batch.column("Transform3D:translation").to_pylist())[order, 0]
        expected = np.array([s.qpos for s in steps])
        np.testing.assert_allclose(xyz[1:, :2], expected, rtol=1e-6)
        np.testing.assert_allclose(xyz[:, 2], 0.15, rtol=1e-6)
        return
    pytest.fail("no pose chunk for episode 1")


def test_off_switch_writes_nothing(tmp_path: Path, two_room_yaml: Path) -> None:
    env = _env(two_room_yaml)
    for options in ({"enabled": False}, {"rerun": False, "mcap": False}):
        recorder = record_environment(env, tmp_path / "off", "r", kind="evaluation", **options)
        assert not recorder.active and recorder.files == ()
        _drive(env, 2, 5)
        recorder.finish()
        assert not (tmp_path / "off").exists()


def test_training_episodes_are_sampled_into_the_file(tmp_path: Path, two_room_yaml: Path) -> None:
    env = _env(two_room_yaml)
    with record_environment(env, tmp_path, "t", kind="training", training_every=3, rerun=False):
        _drive(env, 7, 3)
    rec = read_recording(tmp_path / "t.mcap")
    assert [e.episode for e in rec.episodes] == [0, 3, 6]
    assert not (tmp_path / "t.rrd").exists()


def test_bad_arguments_are_refused(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="bad run id"):
        open_run_recorder(tmp_path, "../escape", {})
    with pytest.raises(RecordingError, match="JSON-serialisable"):
        open_run_recorder(tmp_path, "r", {"x": object()})
    (tmp_path / "dup.mcap").write_bytes(b"")
    with pytest.raises(RecordingError, match="exist already"):
        open_run_recorder(tmp_path, "dup", {})


def test_an_exception_finishes_both_files(tmp_path: Path, two_room_yaml: Path) -> None:
    env = _env(two_room_yaml)
    with (
        pytest.raises(ZeroDivisionError),
        record_environment(env, tmp_path, "x", kind="evaluation"),
    ):
        _drive(env, 1, 5)
        raise ZeroDivisionError("boom")
    rec = read_recording(tmp_path / "x.mcap")
    assert rec.complete and rec.run_end is not None
    assert rec.run_end.summary == {"status": "failed", "error": "ZeroDivisionError: boom"}
    assert RrdReader(tmp_path / "x.rrd").store() is not None  # footer written


class _Chained(Exception):
    pass


def test_sigint_finishes_files_then_chains_to_the_previous_handler(
    tmp_path: Path, two_room_yaml: Path
) -> None:
    def previous(signum: int, frame: object) -> None:
        raise _Chained(signum)

    original = signal.signal(signal.SIGINT, previous)
    try:
        env = _env(two_room_yaml)
        recorder = record_environment(env, tmp_path, "i", kind="evaluation")
        _drive(env, 1, 5)
        with pytest.raises(_Chained):
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is previous  # ours removed, theirs back
        assert not recorder.active
    finally:
        signal.signal(signal.SIGINT, original)
    rec = read_recording(tmp_path / "i.mcap")
    assert rec.complete and rec.run_end is not None
    assert rec.run_end.summary == {"status": "interrupted", "signal": "SIGINT"}


_CHILD = textwrap.dedent(
    """
    import os, signal, sys, time
    import numpy as np
    from sharp_mj import tasks
    from sharp_mj.replay import record_environment

    yaml, out, how = sys.argv[1:4]
    env = tasks.load("point", yaml, task_kwargs={"start": (2, 5), "goal": (6, 5), "seed": 4})
    recorder = record_environment(env, out, "child", kind="evaluation")
    for episode in range(3):
        env.reset()
        for i in range(60):
            if episode == 2 and i == 5:
                if how == "exit":
                    sys.exit(0)  # no finish(): the atexit hook must finish the files
                os.kill(os.getpid(), signal.SIGKILL if how == "kill" else signal.SIGTERM)
                time.sleep(10)
            if env.step(np.array([0.1, 0.0])).last():
                break
    """
)


def _child(tmp_path: Path, yaml: Path, how: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", _CHILD, str(yaml), str(tmp_path), how],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MUJOCO_GL": "disable"},
    )


def test_sigterm_finishes_files_and_ends_the_process(tmp_path: Path, two_room_yaml: Path) -> None:
    done = _child(tmp_path, two_room_yaml, "term")
    assert done.returncode == -signal.SIGTERM, done.stderr
    rec = read_recording(tmp_path / "child.mcap")
    assert rec.complete and rec.run_end is not None
    assert rec.run_end.summary == {"status": "interrupted", "signal": "SIGTERM"}
    assert [e.complete for e in rec.episodes] == [True, True, False]  # the cut-off episode kept
    (store,) = RrdReader(tmp_path / "child.rrd").recordings()
    assert store.recording_id.startswith("child-") and store.recording_id != f"child-{os.getpid()}"


def test_interpreter_exit_finishes_files(tmp_path: Path, two_room_yaml: Path) -> None:
    done = _child(tmp_path, two_room_yaml, "exit")
    assert done.returncode == 0, done.stderr
    rec = read_recording(tmp_path / "child.mcap")
    assert rec.complete and rec.run_end is not None and rec.run_end.summary == {"status": "exited"}
    assert RrdReader(tmp_path / "child.rrd").store() is not None


def test_a_sigkilled_writer_leaves_its_finished_episodes_readable(
    tmp_path: Path, two_room_yaml: Path
) -> None:
    done = _child(tmp_path, two_room_yaml, "kill")
    assert done.returncode == -signal.SIGKILL, done.stderr
    rec = read_recording(tmp_path / "child.mcap")
    assert not rec.complete and rec.problem is not None and "truncated" in rec.problem
    assert rec.run is not None and rec.scene is not None and rec.run_end is None
    finished = [e for e in rec.episodes if e.complete]
    assert [e.episode for e in finished] == [0, 1]
    assert all(e.end is not None and e.end.status == "reached_goal" for e in finished)


def test_episodes_reset_before_they_end_are_recorded_as_abandoned(
    tmp_path: Path, two_room_yaml: Path
) -> None:
    env = _env(two_room_yaml)
    with record_environment(env, tmp_path, "cut", kind="evaluation"):
        _drive(env, 20, 3)  # 3 steps never reach the goal: every episode is abandoned
    rec = read_recording(tmp_path / "cut.mcap")
    assert len(rec.episodes) == 20
    # A reset ends the running episode as abandoned; the last one is still running at the end.
    assert all(e.end is not None and e.end.status == "abandoned" for e in rec.episodes[:19])
    assert not rec.episodes[19].complete
    rows = _rrd_rows(tmp_path / "cut.rrd")["step"]
    assert all(rows[f"/world/episodes/e{k:04d}/point"] == 4 for k in range(20))


def test_an_arm_logs_every_link_pose_and_replays_bit_exact(tmp_path: Path) -> None:
    try:
        env = tasks.load("fetch", "m1", task_kwargs={"task_id": 0, "seed": 2})
    except (RecordingError, ValueError, ImportError) as exc:  # the arm is optional here
        pytest.skip(f"no fetch/m1 environment: {exc}")
    from sharp_mj.replay import verify_recording

    bound = env.physics.robot.step_bound
    with record_environment(env, tmp_path, "arm", kind="evaluation"):
        env.reset()
        for u in np.random.default_rng(5).uniform(-bound, bound, size=(12, bound.size)):
            if env.step(0.5 * u).last():
                break
    n = len(read_recording(tmp_path / "arm.mcap").episodes[0].steps)
    rows = _rrd_rows(tmp_path / "arm.rrd")["step"]
    model = env.physics.model
    links = [model.body(int(b)).name for b in env.physics.binding.body_ids]
    assert len(links) > 5
    assert all(rows[f"/world/episodes/e0000/{link}"] == n + 1 for link in links)
    assert verify_recording(tmp_path / "arm.mcap").passed


def test_the_same_run_gives_the_same_mcap_bytes(tmp_path: Path, two_room_yaml: Path) -> None:
    for folder in ("a", "b"):
        env = _env(two_room_yaml)
        with record_environment(env, tmp_path / folder, "d", kind="evaluation", rerun=False):
            _drive(env, 2, 30)
    assert (tmp_path / "a" / "d.mcap").read_bytes() == (tmp_path / "b" / "d.mcap").read_bytes()
