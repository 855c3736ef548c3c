"""Re-simulating a recording and comparing it with what was recorded, step by step.

For each recorded episode, :func:`verify_recording` rebuilds the environment from the recorded
description (``sharp_mj.tasks.load(robot, env, task_kwargs=...)``), resets it to the recorded
episode and compares the initial state. Then, for each step:

(a) it recomputes the noisy target from the recorded seeds (the episode's ``control_noise``
    stream), the recorded action and the recorded configuration exactly as
    :meth:`~sharp_mj.tasks.ReachTask.before_step` does, and compares it with the recorded target;
(b) it sets the recorded state, hands that target to the controller, steps the physics for one
    control step, and compares ``qpos``, ``qvel`` and the reward with the recorded ones.

An option's training and evaluation episodes start where the option task sampled them and earn
its pseudo-reward, neither of which the rebuilt task reproduces: for them the recorded start state
is taken as given and the reward is not compared; targets (hence the noise stream), states and
velocities are, step by step.

The first difference is reported with its step, field and values. On the same build and machine
the comparison is bit-exact (``tolerance=0``).
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import RecordingError, SharpError
from sharp_mj.core.maps import save_map
from sharp_mj.replay.metadata import world_digest
from sharp_mj.replay.reader import EpisodeRecord, Recording, read_recording


@dataclass(frozen=True)
class Divergence:
    """The first difference between a recording and its re-simulation.

    Attributes:
        episode: The episode.
        step: The step (``None`` for the initial state).
        field: What differs: ``"initial qpos"``, ``"target"``, ``"qpos"``, ``"qvel"``, ``"reward"``.
        recorded: The recorded values.
        simulated: The re-simulated values.
    """

    episode: int
    step: int | None
    field: str
    recorded: tuple[float, ...]
    simulated: tuple[float, ...]

    @property
    def max_error(self) -> float:
        a, b = np.asarray(self.recorded), np.asarray(self.simulated)
        return float(np.max(np.abs(a - b))) if a.shape == b.shape and a.size else float("inf")

    def __str__(self) -> str:
        where = "at the start" if self.step is None else f"step {self.step}"
        return (
            f"episode {self.episode} {where}: {self.field} differs (max |diff| {self.max_error:.3g}); "
            f"recorded {_fmt(self.recorded)}, re-simulated {_fmt(self.simulated)}"
        )


def _fmt(values: tuple[float, ...]) -> str:
    return "[" + ", ".join(repr(v) for v in values) + "]"


@dataclass(frozen=True)
class EpisodeCheck:
    """The verification of one episode."""

    episode: int
    steps_checked: int
    steps_recorded: int
    divergence: Divergence | None

    @property
    def passed(self) -> bool:
        return self.divergence is None


@dataclass(frozen=True)
class VerifyReport:
    """The outcome of :func:`verify_recording`.

    Attributes:
        path: The recording.
        episodes: One check per verified episode.
        seconds: Wall time of the re-simulation in [s].
        notes: Remarks that do not fail the check (a different build, a rebuilt map file).
    """

    path: Path
    episodes: tuple[EpisodeCheck, ...]
    seconds: float
    notes: tuple[str, ...] = field(default=())

    @property
    def passed(self) -> bool:
        return all(e.passed for e in self.episodes)

    @property
    def steps_checked(self) -> int:
        return sum(e.steps_checked for e in self.episodes)

    @property
    def steps_per_second(self) -> float:
        return self.steps_checked / self.seconds if self.seconds > 0 else float("inf")

    @property
    def first_divergence(self) -> Divergence | None:
        return next((e.divergence for e in self.episodes if e.divergence is not None), None)


def _differs(a: NDArray[np.float64], b: NDArray[np.float64], tolerance: float) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return True
    if tolerance == 0.0:
        return not np.array_equal(a, b, equal_nan=True)
    return not np.allclose(a, b, rtol=0.0, atol=tolerance, equal_nan=True)


def _div(ep: int, step: int | None, name: str, rec: Any, sim: Any) -> Divergence:
    as_tuple = lambda v: tuple(float(x) for x in np.asarray(v, dtype=float).ravel())  # noqa: E731
    return Divergence(ep, step, name, as_tuple(rec), as_tuple(sim))


class _Environments:
    """Rebuilt environments, one per recorded description."""

    def __init__(self, recording: Recording, workdir: Path) -> None:
        self._recording = recording
        self._workdir = workdir
        self._cache: dict[str, Any] = {}
        self.notes: list[str] = []

    def get(self, description: dict[str, Any]) -> Any:
        from sharp_mj import tasks

        key = repr(sorted(description.items()))
        if key in self._cache:
            return self._cache[key]
        try:
            robot, env = description["robot"], description["env"]
            kwargs = dict(description.get("task_kwargs", {}))
        except (KeyError, TypeError):
            raise RecordingError(
                f"the recorded environment {description!r} lacks robot or env"
            ) from None
        env = self._map_file(str(env))
        try:
            built = tasks.load(robot, env, task_kwargs=kwargs)
        except SharpError as exc:
            raise RecordingError(f"cannot rebuild the recorded environment: {exc}") from None
        recorded = self._recording.metadata.get("mjcf_sha256")
        if recorded and world_digest(built.physics.world) != recorded:
            self.notes.append(
                "the rebuilt world's MJCF differs from the recorded one (another build or map?)"
            )
        self._cache[key] = built
        return built

    def _map_file(self, env: str) -> str:
        """The map file of ``env``; rewritten from the recording if the original is gone."""
        if not env.endswith((".yaml", ".yml")) or Path(env).is_file():
            return env
        scene = self._recording.scene
        if scene is None or scene.occupancy is None:
            raise RecordingError(
                f"the recorded map file {env} is missing and the recording has no map"
            )
        path = save_map(scene.occupancy.with_name(Path(env).stem), self._workdir / Path(env).name)
        self.notes.append(f"map file {env} is missing; used the map stored in the recording")
        return str(path)


def _verify_episode(env: Any, ep: EpisodeRecord, tolerance: float) -> EpisodeCheck:
    start, steps = ep.start, ep.steps
    task, physics = env.task, env.physics
    robot, data = physics.robot, physics.data
    k = start.episode
    if task.seed != start.seeds.root_seed:
        task.reseed(start.seeds.root_seed)
    task.set_next_episode(start.seeds.episode)
    env.reset()
    # An option's training and evaluation episodes start in its initiation set, which the rebuilt
    # task does not sample, and earn the option's pseudo-reward, which it does not compute: their
    # recorded start state is taken as given, and their targets, states and velocities compared.
    option_episode = "option" in start.environment
    for name, rec, sim in (
        ("initial qpos", start.qpos, data.qpos),
        ("initial qvel", start.qvel, data.qvel),
    ):
        if not option_episode and _differs(rec, sim, tolerance):
            return EpisodeCheck(k, 0, len(steps), _div(k, None, name, rec, sim))
    recorded_noise = (start.noise.get("model"), start.noise.get("delta"))
    if recorded_noise != (None, None) and recorded_noise != (
        task.noise.model.name,
        task.noise.delta,
    ):
        return EpisodeCheck(k, 0, len(steps), _div(k, None, f"noise {recorded_noise}", [], []))
    rng = start.seeds.generator("control_noise")
    n_sub = robot.n_sub_steps
    configuration, qpos, qvel = start.configuration, start.qpos, start.qvel
    for i, s in enumerate(steps):
        # (a) the noisy target, exactly as ReachTask.before_step computes it
        target = robot.normalize(
            task.noise.perturb(configuration + robot.clip_action(s.action), rng)
        )
        if _differs(s.target, target, tolerance):
            return EpisodeCheck(k, i, len(steps), _div(k, s.step, "target", s.target, target))
        # (b) one control step from the recorded state
        if not (np.array_equal(data.qpos, qpos) and np.array_equal(data.qvel, qvel)):
            data.qpos[:], data.qvel[:] = qpos, qvel
            physics.forward()
        physics.set_target(target)
        physics.step(n_sub)
        for name, rec, sim in (("qpos", s.qpos, data.qpos), ("qvel", s.qvel, data.qvel)):
            if _differs(rec, sim, tolerance):
                return EpisodeCheck(k, i, len(steps), _div(k, s.step, name, rec, sim))
        reward = s.reward if option_episode else task.get_reward(physics)
        if _differs(np.array([s.reward]), np.array([reward]), tolerance):
            return EpisodeCheck(k, i, len(steps), _div(k, s.step, "reward", [s.reward], [reward]))
        configuration, qpos, qvel = s.configuration, s.qpos, s.qvel
    return EpisodeCheck(k, len(steps), len(steps), None)


def verify_recording(
    recording: Recording | str | Path, *, episode: int | None = None, tolerance: float = 0.0
) -> VerifyReport:
    """Re-simulate the recorded episodes (or only ``episode``) and compare them step by step.

    Args:
        recording: A recording or the path of its MCAP file.
        episode: Verify only this episode.
        tolerance: Largest absolute difference accepted (0: bit-exact).

    Raises:
        RecordingError: if the recording has no episodes, lacks ``episode``, or its environment
            cannot be rebuilt.
    """
    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    if tolerance < 0 or not np.isfinite(tolerance):
        raise RecordingError(f"tolerance must be a finite number >= 0, got {tolerance}")
    episodes = (rec.episode(episode),) if episode is not None else rec.episodes
    if not episodes:
        raise RecordingError(f"{rec.path} has no recorded episodes to verify")
    checks = []
    with tempfile.TemporaryDirectory(prefix="sharp-verify-") as tmp:
        envs = _Environments(rec, Path(tmp))
        built = [envs.get(dict(ep.start.environment)) for ep in episodes]
        t0 = time.perf_counter()
        for env, ep in zip(built, episodes, strict=True):
            checks.append(_verify_episode(env, ep, tolerance))
        seconds = time.perf_counter() - t0
    notes = list(envs.notes)
    if not rec.complete:
        notes.append(f"the file is incomplete ({rec.problem}); verified what is readable")
    return VerifyReport(rec.path, tuple(checks), seconds, tuple(notes))
