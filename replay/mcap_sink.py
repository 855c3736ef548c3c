"""The MCAP sink: the canonical, re-simulable log of a run.

Layout of a file (see :class:`~sharp_mj.replay.paths.Topics`):

* a metadata record ``sharp_mj.run`` (robot, map, task, seeds and stream layout, noise model and
  delta, code version, sha256 of the MJCF and of the map) and an attachment ``world.xml`` with the
  compiled world;
* JSON-schema channels, one per event type; ``/episode/step`` holds per step everything needed to
  re-simulate it (qpos, qvel, control action, applied noisy target, option id, reward, done);
* Foxglove protobuf channels (``foxglove.Grid`` for the map and the abstraction labels,
  ``foxglove.SceneUpdate`` for obstacles, regions and guides, ``foxglove.PoseInFrame`` and
  ``foxglove.FrameTransforms`` for the robot).

Message times form one run clock: episode ``k`` starts where episode ``k - 1`` ended, so Foxglove
plays recorded episodes one after another. The clock counts simulation time, never wall time, so
the same run gives the same file.

Durability: chunks are small, every episode end closes the open chunk, and the file is flushed
after every chunk, so a writer killed with SIGKILL leaves every finished episode readable with a
non-seeking reader (``sharp replay info`` does this).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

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
from sharp_mj.core.version import __version__
from sharp_mj.replay import codec, foxglove
from sharp_mj.replay.metadata import flat_metadata, sha256_text
from sharp_mj.replay.model import SceneModel
from sharp_mj.replay.paths import METADATA_NAME, WORLD_XML, Topics

_JSON_TOPICS = {
    Topics.SCENE: "sharp_mj.Scene",
    Topics.ABSTRACTION: "sharp_mj.Abstraction",
    Topics.EPISODE_START: "sharp_mj.EpisodeStart",
    Topics.STEP: "sharp_mj.Step",
    Topics.OPTION: "sharp_mj.OptionSwitch",
    Topics.RECOVERY: "sharp_mj.Recovery",
    Topics.EPISODE_END: "sharp_mj.EpisodeEnd",
    Topics.PLAN: "sharp_mj.Plan",
    Topics.GUIDE: "sharp_mj.Guide",
    Topics.RUN_END: "sharp_mj.RunEnd",
}
_PROTO_TOPICS: dict[str, Any] = {
    Topics.MAP: foxglove.Grid,
    Topics.OBSTACLES: foxglove.SceneUpdate,
    Topics.LABELS: foxglove.Grid,
    Topics.REGIONS: foxglove.SceneUpdate,
    Topics.GUIDES: foxglove.SceneUpdate,
    Topics.POSE: foxglove.PoseInFrame,
    Topics.TF: foxglove.FrameTransforms,
}
_EPISODE_GAP_NS = 1_000_000  # 1 ms between consecutive episodes on the run clock
GUIDE_RGBA = (0.1, 0.6, 0.9, 1.0)


class McapSink(EventSink):
    """Writes the events of one run to an MCAP file.

    Args:
        path: The file to create.
        chunk_size: Largest uncompressed chunk in [bytes]; what a SIGKILL can lose at most.
        compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
        flush_every: Flush the file to the operating system every this many steps.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 256 * 1024,
        compression: str = "zstd",
        flush_every: int = 200,
    ) -> None:
        kinds = {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }
        if compression not in kinds:
            raise RecordingError(
                f"unknown MCAP compression {compression!r}; choose one of: {', '.join(kinds)}"
            )
        self.path = Path(path)
        try:
            self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        except OSError as exc:
            raise RecordingError(f"cannot create {self.path}: {exc.strerror}") from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile="", library=f"sharp-mj {__version__}")
        self._channels = self._register()
        self._finalize_chunk: Callable[[], None] | None = getattr(
            self._writer, "_Writer__finalize_chunk", None
        )
        self._flush_every = max(1, int(flush_every))
        self._scene: SceneModel | None = None
        self._poses: foxglove.PoseEncoder | None = None
        self._clock = 0  # [ns] start of the current episode on the run clock
        self._now = 0  # [ns] time of the latest message
        self._sequence = 0
        self._closed = False

    def _register(self) -> dict[str, int]:
        channels: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, name in _JSON_TOPICS.items():
            if name not in schema_ids:
                data = json.dumps(codec.SCHEMAS[name]).encode()
                schema_ids[name] = self._writer.register_schema(
                    name, SchemaEncoding.JSONSchema, data
                )
            channels[topic] = self._writer.register_channel(
                topic, MessageEncoding.JSON, schema_ids[name]
            )
        for topic, cls in _PROTO_TOPICS.items():
            name = cls.DESCRIPTOR.full_name
            if name not in schema_ids:
                data = build_file_descriptor_set(cls).SerializeToString()
                schema_ids[name] = self._writer.register_schema(name, SchemaEncoding.Protobuf, data)
            channels[topic] = self._writer.register_channel(
                topic, MessageEncoding.Protobuf, schema_ids[name]
            )
        return channels

    # -- writing -----------------------------------------------------------------------------
    def _write(self, topic: str, data: bytes, ns: int | None = None) -> None:
        t = self._now if ns is None else ns
        self._now = max(self._now, t)
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=t,
            publish_time=t,
            data=data,
            sequence=self._sequence,
        )
        self._sequence += 1

    def _json(self, topic: str, payload: dict[str, Any], ns: int | None = None) -> None:
        self._write(topic, codec.dumps(payload), ns)

    def _commit(self) -> None:
        """Close the open chunk and hand everything to the operating system."""
        if self._finalize_chunk is not None:
            self._finalize_chunk()
        self._file.flush()

    # -- events --------------------------------------------------------------------------------
    def handle(self, event: Event) -> None:
        if self._closed:
            return
        if isinstance(event, StepTaken):
            self._step(event)
        elif isinstance(event, EpisodeStarted):
            self._json(Topics.EPISODE_START, codec.encode_start(event), self._clock)
        elif isinstance(event, OptionSwitched):
            self._json(Topics.OPTION, codec.encode_switch(event))
        elif isinstance(event, RecoveryPlanned):
            self._json(Topics.RECOVERY, codec.encode_recovery(event))
        elif isinstance(event, EpisodeEnded):
            self._json(Topics.EPISODE_END, codec.encode_end(event))
            self._clock = self._now + _EPISODE_GAP_NS
            self._now = self._clock
            self._commit()
        elif isinstance(event, GuideComputed):
            self._guide(event)
        elif isinstance(event, PlanComputed):
            self._json(Topics.PLAN, codec.encode_plan(event))
        elif isinstance(event, RunStarted):
            document = json.dumps(dict(event.metadata), sort_keys=True, default=str)
            self._writer.add_metadata(
                METADATA_NAME, flat_metadata(event.run_id, event.metadata, document)
            )
            self._file.flush()
        elif isinstance(event, SceneDescribed):
            self._describe_scene(SceneModel.from_world(event.world), event.world.to_xml())
        elif isinstance(event, AbstractionDescribed):
            self._abstraction(event)
        elif isinstance(event, RunEnded):
            self._json(Topics.RUN_END, {"summary": dict(event.summary)})
            self._commit()

    def _step(self, e: StepTaken) -> None:
        ns = self._clock + int(round(e.sim_time * 1e9))
        self._json(Topics.STEP, codec.encode_step(e), ns)
        if self._scene is not None and self._poses is not None:
            pos, quat = self._scene.poses(e.qpos)
            pose, tf = self._poses.encode(ns, pos[0], quat[0])
            self._write(Topics.POSE, pose, ns)
            self._write(Topics.TF, tf, ns)
        if e.step % self._flush_every == self._flush_every - 1:
            self._file.flush()

    def _describe_scene(self, scene: SceneModel, xml: str) -> None:
        self._scene = scene
        self._poses = foxglove.PoseEncoder(scene.body_names)
        self._writer.add_attachment(0, self._now, WORLD_XML, "application/xml", xml.encode())
        payload = {
            "name": scene.name,
            "robot": scene.robot.name,
            "bounds": list(scene.bounds()),
            "world_xml": WORLD_XML,
            "mjcf_sha256": sha256_text(xml),
        }
        self._json(Topics.SCENE, payload)
        occ = scene.occupancy
        if occ is not None:
            cells = np.where(occ.occupied, 100, 0).astype(np.uint8)
            message = foxglove.grid(
                cells, resolution=occ.resolution, origin=occ.origin, field="occupancy", ns=self._now
            )
            self._write(Topics.MAP, message.SerializeToString())
        update = foxglove.boxes(scene.obstacles(), entity_id="obstacles", ns=self._now)
        self._write(Topics.OBSTACLES, update.SerializeToString())
        self._commit()

    def _abstraction(self, e: AbstractionDescribed) -> None:
        labels = np.asarray(e.labels, dtype=np.int32)
        payload = {
            "resolution": float(e.resolution),
            "origin": [float(v) for v in e.origin],
            "shape": list(labels.shape),
            "region_centroids": np.asarray(e.region_centroids, dtype=float).tolist(),
            "endpoints": np.asarray(e.endpoints, dtype=float).tolist(),
        }
        self._json(Topics.ABSTRACTION, payload)
        message = foxglove.grid(
            labels, resolution=e.resolution, origin=e.origin, field="label", ns=self._now
        )
        self._write(Topics.LABELS, message.SerializeToString())
        entities = []
        for name, points, rgba, size in (
            ("regions", e.region_centroids, (0.9, 0.2, 0.2, 0.9), 0.3),
            ("endpoints", e.endpoints, (0.2, 0.8, 0.2, 0.9), 0.2),
        ):
            pts = np.asarray(points, dtype=float).reshape(-1, 2)
            xyz = np.column_stack([pts, np.full(len(pts), 0.05)])
            entities.append(
                foxglove.spheres(xyz, entity_id=name, diameter=size, rgba=rgba, ns=self._now)
            )
        self._write(Topics.REGIONS, foxglove.SceneUpdate(entities=entities).SerializeToString())
        self._commit()

    def _guide(self, e: GuideComputed) -> None:
        self._json(Topics.GUIDE, codec.encode_guide(e))
        if self._scene is not None and len(e.points):
            xyz = self._scene.guide_points(e.points)
            update = foxglove.line_strip(
                xyz, entity_id=f"guide/{e.option_id}", rgba=GUIDE_RGBA, ns=self._now
            )
            self._write(Topics.GUIDES, update.SerializeToString())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()
