"""Reading a recording back: every readable event of an MCAP file, complete or not.

:func:`read_recording` streams the file with a non-seeking reader, so a file whose writer was
killed (no footer, a half-written chunk at the end) still yields every record before the damage;
:attr:`Recording.complete` and :attr:`Recording.problem` say what was wrong. A file that is not
MCAP at all, or holds no sharp-mj run, raises :class:`~sharp_mj.core.exceptions.RecordingError`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.records import Attachment, Channel, DataEnd, Footer, Message, Metadata
from mcap.stream_reader import StreamReader

from sharp_mj.core.events import (
    AbstractionDescribed,
    EpisodeEnded,
    EpisodeStarted,
    GuideComputed,
    OptionSwitched,
    PlanComputed,
    RecoveryPlanned,
    RunEnded,
    RunStarted,
    StepTaken,
)
from sharp_mj.core.exceptions import RecordingError
from sharp_mj.core.maps import OccupancyMap
from sharp_mj.replay import codec, foxglove
from sharp_mj.replay.paths import METADATA_NAME, WORLD_XML, Topics

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """One recorded episode.

    Attributes:
        start: How it started (seeds, environment, initial state).
        steps: Its steps, in order.
        switches: Its option switches.
        recoveries: Where its composed policy planned again.
        end: How it ended; ``None`` if the recording stops inside the episode.
    """

    start: EpisodeStarted
    steps: tuple[StepTaken, ...]
    switches: tuple[OptionSwitched, ...] = ()
    end: EpisodeEnded | None = None
    recoveries: tuple[RecoveryPlanned, ...] = ()

    @property
    def episode(self) -> int:
        return self.start.episode

    @property
    def complete(self) -> bool:
        return self.end is not None

    @property
    def options(self) -> tuple[str, ...]:
        """The options active during the episode, in order of first use."""
        seen: dict[str, None] = {}
        if self.start.option_id is not None:
            seen[self.start.option_id] = None
        for s in self.steps:
            if s.option_id is not None:
                seen.setdefault(s.option_id, None)
        return tuple(seen)


@dataclass(frozen=True, eq=False)
class SceneRecord:
    """The static scene of a run: the compiled world and, for navigation, the map."""

    name: str
    robot: str
    bounds: tuple[float, float, float, float]
    mjcf_sha256: str | None
    xml: str | None = None
    occupancy: OccupancyMap | None = None


@dataclass(frozen=True, eq=False)
class Recording:
    """Everything readable in one MCAP file.

    Attributes:
        path: The file.
        run: The run's id and metadata (``None`` if the metadata record is missing).
        scene: The static scene, if it was described.
        abstraction: The abstraction, if it was described.
        episodes: The recorded episodes, in file order.
        plans: High-level plans, in order.
        guides: Option guides, in order.
        run_end: The run's end, ``None`` if the run did not finish.
        complete: Whether the file was finished properly (MCAP footer present, nothing damaged).
        problem: What is wrong with the file, if anything.
        message_counts: Messages read per topic.
    """

    path: Path
    run: RunStarted | None
    scene: SceneRecord | None
    abstraction: AbstractionDescribed | None
    episodes: tuple[EpisodeRecord, ...]
    plans: tuple[PlanComputed, ...]
    guides: tuple[GuideComputed, ...]
    run_end: RunEnded | None
    complete: bool
    problem: str | None
    message_counts: Mapping[str, int] = field(default_factory=dict)

    @property
    def metadata(self) -> Mapping[str, Any]:
        return self.run.metadata if self.run is not None else {}

    @property
    def steps(self) -> int:
        return sum(len(e.steps) for e in self.episodes)

    def episode(self, index: int) -> EpisodeRecord:
        """The episode with run index ``index``."""
        for e in self.episodes:
            if e.episode == index:
                return e
        listed = ", ".join(str(e.episode) for e in self.episodes) or "none"
        raise RecordingError(f"{self.path}: no episode {index}; recorded episodes: {listed}")


class _Builder:
    """Collects decoded records while the file is streamed."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.channels: dict[int, Channel] = {}
        self.run: RunStarted | None = None
        self.scene: dict[str, Any] | None = None
        self.xml: str | None = None
        self.occupancy: OccupancyMap | None = None
        self.abstraction: dict[str, Any] | None = None
        self.labels: np.ndarray | None = None
        self.starts: dict[int, EpisodeStarted] = {}
        self.steps: dict[int, list[StepTaken]] = {}
        self.switches: dict[int, list[OptionSwitched]] = {}
        self.recoveries: dict[int, list[RecoveryPlanned]] = {}
        self.ends: dict[int, EpisodeEnded] = {}
        self.plans: list[PlanComputed] = []
        self.guides: list[GuideComputed] = []
        self.run_end: RunEnded | None = None
        self.footer = False
        self.data_end = False
        self.counts: dict[str, int] = {}

    def add(self, record: object) -> None:
        if isinstance(record, Message):
            self._message(record)
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata) and record.name == METADATA_NAME:
            try:
                metadata = json.loads(record.metadata["json"])
                self.run = RunStarted(record.metadata.get("run_id", ""), metadata)
            except (KeyError, ValueError) as exc:
                raise RecordingError(f"the run metadata record is unreadable ({exc})") from None
        elif isinstance(record, Attachment) and record.name == WORLD_XML:
            self.xml = record.data.decode()
        elif isinstance(record, DataEnd):
            self.data_end = True
        elif isinstance(record, Footer):
            self.footer = True

    def _message(self, m: Message) -> None:
        channel = self.channels.get(m.channel_id)
        if channel is None:
            raise RecordingError(f"a message refers to the unknown channel {m.channel_id}")
        topic = channel.topic
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if channel.message_encoding == "json":
            try:
                payload = json.loads(m.data)
            except ValueError as exc:
                raise RecordingError(f"a {topic} message is not valid JSON ({exc})") from None
            self._json(topic, payload)
        elif topic == Topics.MAP:
            values, res, origin = foxglove.grid_values(foxglove.Grid.FromString(m.data))
            name = self.scene["name"] if self.scene else ""
            self.occupancy = OccupancyMap(
                np.asarray(values, dtype=np.int64) >= 50, res, origin, name
            )
        elif topic == Topics.LABELS:
            self.labels, _, _ = foxglove.grid_values(foxglove.Grid.FromString(m.data))

    def _json(self, topic: str, p: Any) -> None:
        if topic == Topics.STEP:
            step = codec.decode_step(p)
            self.steps.setdefault(step.episode, []).append(step)
        elif topic == Topics.EPISODE_START:
            start = codec.decode_start(p)
            self.starts[start.episode] = start
        elif topic == Topics.EPISODE_END:
            end = codec.decode_end(p)
            self.ends[end.episode] = end
        elif topic == Topics.OPTION:
            switch = codec.decode_switch(p)
            self.switches.setdefault(switch.episode, []).append(switch)
        elif topic == Topics.RECOVERY:
            recovery = codec.decode_recovery(p)
            self.recoveries.setdefault(recovery.episode, []).append(recovery)
        elif topic == Topics.PLAN:
            self.plans.append(codec.decode_plan(p))
        elif topic == Topics.GUIDE:
            self.guides.append(codec.decode_guide(p))
        elif topic == Topics.SCENE:
            self.scene = dict(p)
        elif topic == Topics.ABSTRACTION:
            self.abstraction = dict(p)
        elif topic == Topics.RUN_END:
            self.run_end = codec.decode_run_end(p)

    def build(self, problem: str | None) -> Recording:
        complete = problem is None and self.footer
        if problem is None and not self.footer:
            problem = "truncated: the file ends before the MCAP footer (the writer did not finish)"
        episodes = tuple(
            EpisodeRecord(
                start,
                tuple(self.steps.get(k, ())),
                tuple(self.switches.get(k, ())),
                self.ends.get(k),
                tuple(self.recoveries.get(k, ())),
            )
            for k, start in self.starts.items()
        )
        scene = None
        if self.scene is not None:
            s = self.scene
            occupancy = self.occupancy.with_name(s.get("name", "")) if self.occupancy else None
            scene = SceneRecord(
                str(s.get("name", "")),
                str(s.get("robot", "")),
                tuple(float(v) for v in s.get("bounds", (0, 0, 0, 0))),  # type: ignore[arg-type]
                s.get("mjcf_sha256"),
                self.xml,
                occupancy,
            )
        return Recording(
            path=self.path,
            run=self.run,
            scene=scene,
            abstraction=self._abstraction(),
            episodes=episodes,
            plans=tuple(self.plans),
            guides=tuple(self.guides),
            run_end=self.run_end,
            complete=complete,
            problem=problem,
            message_counts=dict(self.counts),
        )

    def _abstraction(self) -> AbstractionDescribed | None:
        a = self.abstraction
        if a is None or self.labels is None:
            return None
        return AbstractionDescribed(
            labels=self.labels.astype(np.int32),
            resolution=float(a["resolution"]),
            origin=(float(a["origin"][0]), float(a["origin"][1])),
            region_centroids=np.asarray(a["region_centroids"], dtype=float).reshape(-1, 2),
            endpoints=np.asarray(a["endpoints"], dtype=float).reshape(-1, 2),
        )


def read_recording(path: str | Path) -> Recording:
    """Read every readable record of the MCAP file ``path``.

    Raises:
        RecordingError: if the file is missing, is not an MCAP file, or holds no sharp-mj run.
    """
    path = Path(path)
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise RecordingError(f"cannot open {path}: {exc.strerror}") from None
    with f:
        magic = f.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            what = "is empty" if not magic else "does not start with the MCAP magic bytes"
            raise RecordingError(f"{path} is not an MCAP file (it {what})")
        f.seek(0)
        builder = _Builder(path)
        problem: str | None = None
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                builder.add(record)
        except EndOfFile:
            problem = "truncated: the file ends in the middle of a record (the writer was killed?)"
        except RecordingError as exc:
            problem = f"corrupted: {exc}"
        except Exception as exc:  # any parse failure of untrusted bytes means a damaged file
            problem = f"corrupted: {type(exc).__name__}: {exc}"
    if builder.run is None and not builder.starts:
        detail = f" ({problem})" if problem else ""
        raise RecordingError(f"{path} holds no sharp-mj run: no run metadata record{detail}")
    return builder.build(problem)
