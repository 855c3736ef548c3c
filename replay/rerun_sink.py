"""The Rerun sink: a headless ``.rrd`` view of a run, written with the columnar API.

An episode's steps are buffered and sent as columns when the episode ends (a few milliseconds for
thousands of steps, against about 0.2 ms per row-wise call); what is logged where is described in
:mod:`sharp_mj.replay.rerun_logger`. Timelines are deterministic (the wall-clock ``log_time``
timeline is off), and the recording id is ``<run_id>-<pid>``, distinct per worker process.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

from sharp_mj.core.events import (
    AbstractionDescribed,
    EpisodeEnded,
    EpisodeStarted,
    Event,
    EventSink,
    GuideComputed,
    OptionSwitched,
    PlanComputed,
    RecoveryPlanned,
    RunEnded,
    RunStarted,
    SceneDescribed,
    StepTaken,
)
from sharp_mj.core.exceptions import RecordingError
from sharp_mj.replay.blueprint import make_blueprint
from sharp_mj.replay.model import SceneModel
from sharp_mj.replay.paths import APPLICATION_ID
from sharp_mj.replay.reader import EpisodeRecord
from sharp_mj.replay.rerun_logger import RerunLogger

MAX_OPEN_EPISODES = 16
"""Episodes left open (reset before they ended) beyond this many are sent as cut off."""
# An episode's start and, as they come, its steps, option switches and recoveries.
_OpenEpisode = tuple[EpisodeStarted, list[StepTaken], list[OptionSwitched], list[RecoveryPlanned]]


def open_stream(
    path: str | Path, *, recording_id: str, blueprint: rrb.Blueprint | None = None
) -> rr.RecordingStream:
    """A file-backed recording stream with deterministic timelines (no wall-clock timeline)."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    rr.set_log_time_enabled(False, recording=rec)
    rec.set_log_tick_enabled(False)
    try:
        rec.save(str(path), default_blueprint=blueprint)
    except Exception as exc:  # rerun raises plain errors for unwritable paths
        raise RecordingError(f"cannot create {path}: {exc}") from None
    return rec


def close_stream(rec: rr.RecordingStream) -> None:
    rec.flush()
    rec.disconnect()


class RerunSink(EventSink):
    """Writes the events of one run to a ``.rrd`` file.

    Args:
        path: The file to create.
        run_id: The run's id; the recording id is ``<run_id>-<pid>``, distinct per process.
        recording_id: Use this recording id instead.
    """

    def __init__(self, path: str | Path, *, run_id: str, recording_id: str | None = None) -> None:
        self.path = Path(path)
        self.recording_id = recording_id or f"{run_id}-{os.getpid()}"
        self._rec = open_stream(self.path, recording_id=self.recording_id)
        self._logger = RerunLogger(self._rec)
        self._blueprint_sent = False
        self._guides: dict[str, NDArray[np.float64]] = {}
        self._open: dict[int, _OpenEpisode] = {}
        self._closed = False

    def handle(self, event: Event) -> None:
        if self._closed:
            return
        if isinstance(event, StepTaken):
            if event.episode in self._open:
                self._open[event.episode][1].append(event)
        elif isinstance(event, EpisodeStarted):
            self._open[event.episode] = (event, [], [], [])
            if len(self._open) > MAX_OPEN_EPISODES:
                self._flush_episode(next(iter(self._open)), None)
        elif isinstance(event, OptionSwitched):
            if event.episode in self._open:
                self._open[event.episode][2].append(event)
        elif isinstance(event, RecoveryPlanned):
            if event.episode in self._open:
                self._open[event.episode][3].append(event)
        elif isinstance(event, EpisodeEnded):
            self._flush_episode(event.episode, event)
        elif isinstance(event, GuideComputed):
            self._guides[event.option_id] = np.asarray(event.points, dtype=float)
            self._logger.log_guide(event.option_id, self._guides[event.option_id])
        elif isinstance(event, PlanComputed):
            self._logger.log_plan(event)
        elif isinstance(event, RunStarted):
            self._logger.log_metadata(event.run_id, event.metadata)
        elif isinstance(event, SceneDescribed):
            scene = SceneModel.from_world(event.world)
            self._logger.log_scene(scene)
            if not self._blueprint_sent:
                self._send_blueprint(scene.bounds())
        elif isinstance(event, AbstractionDescribed):
            self._logger.log_abstraction(event)
        elif isinstance(event, RunEnded):
            self._logger.log_summary(event.summary)

    def _flush_episode(self, episode: int, end: EpisodeEnded | None) -> None:
        opened = self._open.pop(episode, None)
        if opened is None:
            return
        start, steps, switches, recoveries = opened
        self._logger.log_episode(
            EpisodeRecord(start, tuple(steps), tuple(switches), end, tuple(recoveries)),
            self._guides,
        )

    def _send_blueprint(self, bounds: tuple[float, float, float, float] | None) -> None:
        self._rec.send_blueprint(make_blueprint(bounds), make_active=True, make_default=True)
        self._blueprint_sent = True

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for episode in list(self._open):
            self._flush_episode(episode, None)
        if not self._blueprint_sent:
            self._send_blueprint(None)
        close_stream(self._rec)
