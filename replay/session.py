"""One file pair per run, finished on every exit path.

:func:`open_run_recorder` creates ``<out_dir>/<run_id>.mcap`` and ``<run_id>.rrd``, writes the run's
metadata, and returns a :class:`RunRecorder`. The recorder finishes both files (a ``RunEnded``
event, then the MCAP footer and the Rerun flush) when the run finishes normally, when an exception
leaves its ``with`` block, on SIGINT and SIGTERM (its handlers run first, then the handlers that
were installed before, so Ctrl-C still raises ``KeyboardInterrupt`` and SIGTERM still ends the
process), and at interpreter exit. Only SIGKILL and hard crashes leave a file unfinished; the
MCAP file then still holds every finished episode.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import os
import re
import signal
import threading
import time
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import FrameType, TracebackType
from typing import TYPE_CHECKING, Any

from sharp_mj.core.events import (
    EpisodeKind,
    Event,
    EventSink,
    Recorder,
    RunEnded,
    RunStarted,
    SceneDescribed,
)
from sharp_mj.core.exceptions import RecordingError
from sharp_mj.core.world import World

if TYPE_CHECKING:
    from sharp_mj.tasks import SharpEnvironment

_RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,127}$")
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def new_run_id(prefix: str = "run") -> str:
    """A run id unique across processes: ``<prefix>-<UTC time>-<pid>-<random>``."""
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    return f"{prefix}-{stamp}-{os.getpid()}-{uuid.uuid4().hex[:6]}"


class RunRecorder(Recorder):
    """A :class:`~sharp_mj.core.events.Recorder` for one run that always finishes its files.

    Args:
        sinks: The run's sinks.
        run_id: The run's id.
        files: The files the sinks write.
        handle_signals: Install SIGINT and SIGTERM handlers (main thread only).
        **options: ``training_every``, ``record_all``, ``enabled`` (see ``Recorder``).
    """

    def __init__(
        self,
        sinks: Iterable[EventSink] = (),
        *,
        run_id: str,
        files: tuple[Path, ...] = (),
        handle_signals: bool = True,
        training_every: int = 10,
        record_all: bool = False,
        enabled: bool = True,
    ) -> None:
        super().__init__(
            sinks, training_every=training_every, record_all=record_all, enabled=enabled
        )
        self.run_id = run_id
        self.files = files if self.active else ()
        self.ended = False
        self._emitting = 0
        self._pending: tuple[int, FrameType | None] | None = None
        self._guard = _ExitGuard(self, handle_signals=handle_signals) if self.active else None

    def emit(self, event: Event) -> None:
        if isinstance(event, RunEnded):
            if self.ended:
                return
            self.ended = True
        self._emitting += 1
        try:
            super().emit(event)
        finally:
            self._emitting -= 1
        if self._emitting == 0 and self._pending is not None and self._guard is not None:
            signum, frame = self._pending
            self._pending = None
            self._guard.handle(signum, frame)

    @property
    def emitting(self) -> bool:
        """Whether a sink is writing right now (a signal then waits until it is done)."""
        return self._emitting > 0

    def defer(self, signum: int, frame: FrameType | None) -> None:
        self._pending = (signum, frame)

    def finish(
        self, summary: Mapping[str, Any] | None = None, *, status: str = "completed"
    ) -> None:
        """Emit ``RunEnded({"status": status, **summary})`` and close the files (idempotent)."""
        if self.active and not self.ended:
            self.emit(RunEnded({"status": status, **dict(summary or {})}))
        self.close()

    def close(self) -> None:
        if self.active and not self.ended:
            self.emit(RunEnded({"status": "closed"}))
        try:
            super().close()
        finally:
            if self._guard is not None:
                self._guard.release()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is None:
            self.finish()
        elif isinstance(exc, KeyboardInterrupt):
            self.finish({"error": "KeyboardInterrupt"}, status="interrupted")
        else:
            self.finish({"error": f"{type(exc).__name__}: {exc}"}, status="failed")


class _ExitGuard:
    """atexit and signal hooks that finish a recorder, chained to the previous handlers."""

    def __init__(self, recorder: RunRecorder, *, handle_signals: bool) -> None:
        self._recorder = recorder
        self._previous: dict[int, Any] = {}
        atexit.register(self._at_exit)
        if handle_signals and threading.current_thread() is threading.main_thread():
            for sig in _SIGNALS:
                # not allowed in some embedded interpreters: then only atexit guards the files
                with contextlib.suppress(ValueError, OSError):
                    self._previous[sig] = signal.signal(sig, self._on_signal)

    def _at_exit(self) -> None:
        self._recorder.finish(status="exited")

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self._recorder.emitting:
            self._recorder.defer(signum, frame)
            return
        self.handle(signum, frame)

    def handle(self, signum: int, frame: FrameType | None) -> None:
        previous = self._previous.get(signum, signal.SIG_DFL)
        try:
            self._recorder.finish({"signal": signal.Signals(signum).name}, status="interrupted")
        finally:
            self.release()
            if callable(previous):
                previous(signum, frame)
            elif previous in (signal.SIG_DFL, None):
                signal.signal(signum, signal.SIG_DFL)
                os.kill(os.getpid(), signum)

    def release(self) -> None:
        """Restore the previous handlers where ours is still installed; drop the atexit hook."""
        atexit.unregister(self._at_exit)
        for sig, previous in self._previous.items():
            try:
                if signal.getsignal(sig) == self._on_signal:
                    signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
            except (ValueError, OSError):  # called off the main thread; ours stays, and no-ops
                pass
        self._previous = {}


def open_run_recorder(
    out_dir: str | Path,
    run_id: str,
    metadata: Mapping[str, Any],
    *,
    world: World | None = None,
    rerun: bool = True,
    mcap: bool = True,
    training_every: int = 10,
    record_all: bool = False,
    enabled: bool = True,
    overwrite: bool = False,
    handle_signals: bool = True,
) -> RunRecorder:
    """Create the file pair of one run and return its recorder.

    Args:
        out_dir: Folder of the files (created if missing).
        run_id: The run's id: letters, digits, ``.``, ``_`` and ``-``; names the files.
        metadata: The metadata record (see :func:`~sharp_mj.replay.metadata.metadata_for`).
        world: The compiled world; when given, its scene is recorded right away.
        rerun: Write ``<run_id>.rrd``.
        mcap: Write ``<run_id>.mcap``.
        training_every: Record every N-th training episode.
        record_all: Record every training episode.
        enabled: ``False`` (``--no-record``) gives a recorder that writes nothing at all.
        overwrite: Replace existing files instead of refusing.
        handle_signals: Finish the files on SIGINT and SIGTERM.

    Raises:
        RecordingError: for a bad run id, unserialisable metadata, existing files (without
            ``overwrite``) or a folder that cannot be written.
    """
    if not isinstance(run_id, str) or not _RUN_ID.match(run_id):
        raise RecordingError(
            f"bad run id {run_id!r}: use 1-128 letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    if not enabled or not (rerun or mcap):
        return RunRecorder(
            (), run_id=run_id, training_every=training_every, record_all=record_all, enabled=False
        )
    try:
        json.dumps(dict(metadata))
    except (TypeError, ValueError) as exc:
        raise RecordingError(f"run metadata must be JSON-serialisable: {exc}") from None
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RecordingError(f"cannot create the recording folder {out}: {exc.strerror}") from None
    files = tuple(out / f"{run_id}{ext}" for ext, on in ((".mcap", mcap), (".rrd", rerun)) if on)
    existing = [str(f) for f in files if f.exists()]
    if existing and not overwrite:
        raise RecordingError(
            f"recording files exist already: {', '.join(existing)} (pass overwrite)"
        )

    from sharp_mj.replay.mcap_sink import McapSink
    from sharp_mj.replay.rerun_sink import RerunSink

    sinks: list[EventSink] = []
    try:
        for f in files:
            sinks.append(McapSink(f) if f.suffix == ".mcap" else RerunSink(f, run_id=run_id))
    except BaseException:
        for s in sinks:
            s.close()
        raise
    recorder = RunRecorder(
        sinks,
        run_id=run_id,
        files=files,
        handle_signals=handle_signals,
        training_every=training_every,
        record_all=record_all,
    )
    recorder.emit(RunStarted(run_id, dict(metadata)))
    if world is not None:
        recorder.emit(SceneDescribed(world))
    return recorder


def record_environment(
    env: SharpEnvironment,
    out_dir: str | Path,
    run_id: str,
    *,
    kind: EpisodeKind = "execution",
    option_id: str | None = None,
    extra_metadata: Mapping[str, Any] | None = None,
    **options: Any,
) -> RunRecorder:
    """Open a run recorder for ``env`` (metadata and scene included) and attach it to ``env``.

    ``options`` are those of :func:`open_run_recorder`.
    """
    from sharp_mj.replay.metadata import metadata_for

    metadata = metadata_for(env, **dict(extra_metadata or {}))
    recorder = open_run_recorder(out_dir, run_id, metadata, world=env.physics.world, **options)
    env.set_recorder(recorder, kind=kind, option_id=option_id)
    return recorder
