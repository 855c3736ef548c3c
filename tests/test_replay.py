"""Replay tooling: info, verify (bit-exact re-simulation), to-rrd, frames, and bad input."""

from __future__ import annotations

import json
import shutil
from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer
from rerun.chunk import RrdReader

from sharp_mj import tasks
from sharp_mj.cli.main import main
from sharp_mj.core.exceptions import RecordingError
from sharp_mj.replay import read_recording, record_environment, verify_recording
from sharp_mj.replay.frames import render_frames

TASK = {"start": (2, 5), "goal": (10, 5), "seed": 11}


def _record(env: tasks.SharpEnvironment, out: Path, run_id: str, episodes: int = 3) -> Path:
    """Drive through the door with a varying action; option o1, then o2 after 15 steps."""
    rng = np.random.default_rng(3)
    with record_environment(env, out, run_id, kind="evaluation", option_id="o1"):
        for _ in range(episodes):
            env.set_option("o1")
            env.reset()
            for i in range(150):
                if i == 15:
                    env.set_option("o2")
                y = 5.0 - env.physics.configuration()[1]
                action = np.array([0.1, np.clip(y, -0.1, 0.1)]) + rng.normal(0, 0.01, 2)
                if env.step(action).last():
                    break
    return out / f"{run_id}.mcap"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory, two_room_yaml: Path) -> Path:
    env = tasks.load("point", two_room_yaml, task_kwargs=TASK)
    return _record(env, tmp_path_factory.mktemp("replay"), "run")


def _rewrite(src: Path, dst: Path, edit: Callable[[str, dict], dict]) -> Path:
    """A copy of ``src`` with every JSON message passed through ``edit(topic, payload)``."""
    with open(src, "rb") as f, open(dst, "wb") as g:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        writer = Writer(g)
        writer.start()
        schemas = {
            i: writer.register_schema(s.name, s.encoding, s.data)
            for i, s in summary.schemas.items()
        }
        channels = {
            i: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id])
            for i, c in summary.channels.items()
        }
        for m in reader.iter_metadata():
            writer.add_metadata(m.name, m.metadata)
        for a in reader.iter_attachments():
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        for _, channel, msg in reader.iter_messages(log_time_order=False):
            data = msg.data
            if channel.message_encoding == "json":
                data = json.dumps(edit(channel.topic, json.loads(data))).encode()
            writer.add_message(channels[channel.id], msg.log_time, data, msg.publish_time)
        writer.finish()
    return dst


def _edit_step(episode: int, step: int, field: str, delta: float) -> Callable[[str, dict], dict]:
    """Add ``delta`` to the y component of ``field`` (x of the action is clipped at its bound)."""

    def edit(topic: str, p: dict) -> dict:
        if topic == "/episode/step" and p["episode"] == episode and p["step"] == step:
            p[field] = [p[field][0], p[field][1] + delta, *p[field][2:]]
        return p

    return edit


def test_verify_passes_bit_exact_on_a_recorded_rollout(recorded: Path) -> None:
    report = verify_recording(recorded)
    assert report.passed, report.first_divergence
    assert [e.episode for e in report.episodes] == [0, 1, 2]
    assert report.steps_checked == read_recording(recorded).steps > 60
    assert all(e.steps_checked == e.steps_recorded for e in report.episodes)


@pytest.mark.parametrize(
    ("step", "field", "reported"), [(7, "action", "target"), (4, "qpos", "qpos")]
)
def test_verify_reports_the_first_divergence(
    recorded: Path, tmp_path: Path, step: int, field: str, reported: str
) -> None:
    altered = _rewrite(recorded, tmp_path / "altered.mcap", _edit_step(1, step, field, 0.013))
    report = verify_recording(altered)
    assert not report.passed
    assert [e.passed for e in report.episodes] == [True, False, True]
    div = report.first_divergence
    assert div is not None and (div.episode, div.step, div.field) == (1, step, reported)
    assert div.max_error > 0 and "episode 1 step" in str(div)
    assert main(["replay", "verify", str(altered), "--episode", "1"]) == 1
    assert main(["replay", "verify", str(altered), "--episode", "0"]) == 0


def test_verify_uses_the_stored_map_when_the_map_file_is_gone(
    tmp_path: Path, two_room_yaml: Path
) -> None:
    maps = tmp_path / "maps"
    maps.mkdir()
    for f in two_room_yaml.parent.iterdir():
        shutil.copy(f, maps / f.name)
    env = tasks.load("point", maps / two_room_yaml.name, task_kwargs=TASK)
    path = _record(env, tmp_path, "moved", episodes=1)
    shutil.rmtree(maps)
    report = verify_recording(path)
    assert report.passed and any("missing" in n for n in report.notes)


def test_info_lists_episodes_outcomes_and_options(
    recorded: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", "info", str(recorded)]) == 0
    out = capsys.readouterr().out
    assert "(complete)" in out and "robot:    point" in out
    assert "truncated_gaussian, delta 0.5" in out and "root 11" in out
    assert "episodes: 3 (3 complete; 3 evaluation)" in out
    assert out.count("reached_goal") == 3 and "options:  o1, o2" in out


def _rows(path: Path) -> Counter[str]:
    rows: Counter[str] = Counter()
    for chunk in RrdReader(path).stream().to_chunks():
        rows[chunk.entity_path] += chunk.num_rows
    return rows


def test_to_rrd_matches_the_live_rerun_file(recorded: Path, tmp_path: Path) -> None:
    out = tmp_path / "conv.rrd"
    assert main(["replay", "to-rrd", str(recorded), "-o", str(out)]) == 0
    reader = RrdReader(out)
    assert reader.recordings()[0].recording_id == "run-replay" and len(reader.blueprints()) == 1
    live, converted = _rows(recorded.with_suffix(".rrd")), _rows(out)
    live.pop("/__properties"), converted.pop("/__properties")
    assert converted == live
    assert (
        converted["/world/episodes/e0002/point"]
        == read_recording(recorded).episodes[2].end.steps + 1
    )  # type: ignore[union-attr]


def test_frames_renders_pngs_and_an_mp4_offscreen(recorded: Path, tmp_path: Path) -> None:
    try:
        result = render_frames(recorded, tmp_path, episode=2, width=96, height=64, every=10)
    except RecordingError as exc:
        pytest.skip(f"no offscreen OpenGL here: {exc}")
    import imageio.v3 as iio

    n = read_recording(recorded).episodes[2].end.steps  # type: ignore[union-attr]
    assert len(result.frames) == len(range(0, n + 1, 10))
    image = iio.imread(result.frames[-1])
    assert image.shape == (64, 96, 3) and image.std() > 5
    assert result.video is not None  # imageio-ffmpeg is a dependency
    video = iio.imread(result.video)  # every frame, read back by ffmpeg
    assert video.shape == (len(result.frames), 64, 96, 3)


def _expect_error(argv: list[str], capsys: pytest.CaptureFixture[str], text: str) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and text in captured.err
    assert captured.err.count("\n") == 1
    return captured.out


def test_bad_files_give_one_clear_line_and_exit_2(
    recorded: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "text.mcap").write_text("not a recording\n")
    (tmp_path / "empty.mcap").write_bytes(b"")
    for name, text in (("text.mcap", "not an MCAP file"), ("empty.mcap", "is empty")):
        for command in ("info", "verify"):
            _expect_error(["replay", command, str(tmp_path / name)], capsys, text)
    _expect_error(["replay", "info", str(tmp_path / "absent.mcap")], capsys, "cannot open")
    _expect_error(["replay", "verify", str(recorded), "--episode", "9"], capsys, "no episode 9")
    data = recorded.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])
    out = _expect_error(["replay", "info", str(tmp_path / "cut.mcap")], capsys, "truncated")
    assert "episodes:" in out and "reached_goal" in out  # what is readable is still listed


def test_a_corrupted_chunk_is_reported_and_earlier_data_kept(
    recorded: Path, tmp_path: Path
) -> None:
    with open(recorded, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    last = max(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)  # holds the run end
    data = bytearray(recorded.read_bytes())
    at = last.chunk_start_offset + last.chunk_length // 2
    data[at : at + 16] = bytes(b ^ 0xFF for b in data[at : at + 16])
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    rec = read_recording(tmp_path / "bad.mcap")
    assert not rec.complete and rec.problem is not None and rec.problem.startswith("corrupted")
    assert rec.run is not None and rec.run_end is None
    assert [e.complete for e in rec.episodes] == [True, True, True]
