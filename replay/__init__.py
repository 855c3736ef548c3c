"""Recording and replay of sharp-mj runs: Rerun (``.rrd``) and MCAP sinks, and the replay tools.

Algorithms emit :mod:`sharp_mj.core.events` to a recorder and never import this package's writers;
executors open one file pair per run::

    from sharp_mj.replay import record_environment

    with record_environment(env, "runs", "solve-s1-0", kind="execution") as recorder:
        ...  # env.reset() / env.step(): every episode is recorded

and the tools read them back (``sharp replay info | verify | to-rrd | frames``). Names are
imported on first use, so ``import sharp_mj.replay`` loads neither Rerun nor MCAP.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "RunRecorder": "sharp_mj.replay.session",
    "open_run_recorder": "sharp_mj.replay.session",
    "record_environment": "sharp_mj.replay.session",
    "new_run_id": "sharp_mj.replay.session",
    "metadata_for": "sharp_mj.replay.metadata",
    "McapSink": "sharp_mj.replay.mcap_sink",
    "RerunSink": "sharp_mj.replay.rerun_sink",
    "make_blueprint": "sharp_mj.replay.blueprint",
    "Recording": "sharp_mj.replay.reader",
    "EpisodeRecord": "sharp_mj.replay.reader",
    "read_recording": "sharp_mj.replay.reader",
    "verify_recording": "sharp_mj.replay.verify",
    "VerifyReport": "sharp_mj.replay.verify",
    "Divergence": "sharp_mj.replay.verify",
    "to_rrd": "sharp_mj.replay.convert",
    "render_frames": "sharp_mj.replay.frames",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'sharp_mj.replay' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
