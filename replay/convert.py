"""``sharp replay to-rrd``: an MCAP recording as a Rerun ``.rrd`` with the default blueprint.

The MCAP file is the canonical log; the ``.rrd`` written here holds the same entities, timelines
and blueprint as the one the live Rerun sink writes, so either can be opened in the Rerun viewer.
Guides are shown with the latest guide recorded for each option.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import RecordingError, SharpError
from sharp_mj.replay.blueprint import make_blueprint
from sharp_mj.replay.model import SceneModel
from sharp_mj.replay.reader import Recording, read_recording
from sharp_mj.replay.rerun_logger import RerunLogger
from sharp_mj.replay.rerun_sink import close_stream, open_stream


def scene_model(recording: Recording) -> SceneModel | None:
    """The recorded world as a :class:`SceneModel` (from the MJCF stored in the file)."""
    from sharp_mj.robots_xml import get_robot

    scene = recording.scene
    if scene is None or scene.xml is None:
        return None
    try:
        robot = get_robot(scene.robot)
        return SceneModel.from_xml(scene.xml, robot, occupancy=scene.occupancy, name=scene.name)
    except (SharpError, ValueError) as exc:
        raise RecordingError(
            f"{recording.path}: the recorded world cannot be loaded: {exc}"
        ) from None


def to_rrd(
    recording: Recording | str | Path, out: str | Path, *, recording_id: str | None = None
) -> Path:
    """Write ``recording`` to the Rerun file ``out``; returns ``out``.

    Args:
        recording: A recording or the path of its MCAP file (an incomplete file converts what is
            readable).
        out: The ``.rrd`` file to write.
        recording_id: Rerun recording id (default: ``<run_id>-replay``).
    """
    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    out = Path(out)
    if out.suffix != ".rrd":
        raise RecordingError(f"the output file must end in .rrd, got {out.name}")
    scene = scene_model(rec)
    run_id = rec.run.run_id if rec.run is not None else rec.path.stem
    bounds = scene.bounds() if scene is not None else None
    stream = open_stream(
        out, recording_id=recording_id or f"{run_id}-replay", blueprint=make_blueprint(bounds)
    )
    logger = RerunLogger(stream)
    try:
        if rec.run is not None:
            logger.log_metadata(run_id, rec.run.metadata)
        if scene is not None:
            logger.log_scene(scene)
        if rec.abstraction is not None:
            logger.log_abstraction(rec.abstraction)
        guides: dict[str, NDArray[np.float64]] = {}
        for g in rec.guides:
            guides[g.option_id] = np.asarray(g.points, dtype=float)
        for option_id, points in guides.items():
            logger.log_guide(option_id, points)
        for plan in rec.plans:
            logger.log_plan(plan)
        for ep in rec.episodes:
            logger.log_episode(ep, guides)
        if rec.run_end is not None:
            logger.log_summary(rec.run_end.summary)
    finally:
        close_stream(stream)
    return out
