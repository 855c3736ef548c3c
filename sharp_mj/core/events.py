"""Run events and the recorder that hands them to sinks.

Algorithms and executors never write files: they emit the events below to a :class:`Recorder`,
and sinks (the Rerun and MCAP writers in :mod:`sharp_mj.replay`) turn them into files. The
recorder decides which episodes are recorded: every evaluation and execution episode in full,
and training episodes sampled (every ``training_every``-th, or all with ``record_all``).
"""

from __future__ import annotations

import abc
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.seeding import EpisodeSeeds

EpisodeKind = Literal["training", "evaluation", "execution"]
EPISODE_KINDS: tuple[EpisodeKind, ...] = ("training", "evaluation", "execution")


@dataclass(frozen=True)
class RunStarted:
    """A run (one ``sharp solve`` call, one benchmark cell) begins.

    Attributes:
        run_id: Unique id of the run (also the recording id of its files).
        metadata: JSON-serialisable description: robot, environment, task, seeds, noise model and
            delta, code version, sha256 of the MJCF and of the map.
    """

    run_id: str
    metadata: Mapping[str, Any]


@dataclass(frozen=True, eq=False)
class SceneDescribed:
    """Static geometry of the run: the compiled world (robot, scene, occupancy map)."""

    world: Any  # sharp_mj.core.world.World; Any keeps this module free of MuJoCo imports


@dataclass(frozen=True, eq=False)
class AbstractionDescribed:
    """Static abstraction of the run (paper Sec. 3.1-3.2).

    Attributes:
        labels: Abstract-state id per map cell (-1 where occupied), row 0 at the bottom.
        resolution: Cell size of ``labels`` in [m].
        origin: World ``(x, y)`` of the lower-left corner of ``labels``.
        region_centroids: ``(k, 2)`` centroids of the critical regions.
        endpoints: ``(m, 2)`` option endpoint centres (centroids or interface points).
    """

    labels: NDArray[np.int32]
    resolution: float
    origin: tuple[float, float]
    region_centroids: NDArray[np.float64]
    endpoints: NDArray[np.float64]


@dataclass(frozen=True)
class EpisodeStarted:
    """An episode was reset.

    Attributes:
        episode: Index of the episode within the run (unique, increasing).
        kind: ``"training"``, ``"evaluation"`` or ``"execution"``.
        seeds: The episode's random streams.
        environment: How to rebuild the environment: ``{"robot", "env", "task_kwargs"}``.
        option_id: The option being trained or evaluated, if any.
        qpos: Initial ``qpos``.
        qvel: Initial ``qvel``.
        configuration: Initial configuration.
        noise: ``{"model": name, "delta": value}``.
    """

    episode: int
    kind: EpisodeKind
    seeds: EpisodeSeeds
    environment: Mapping[str, Any]
    option_id: str | None
    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    configuration: NDArray[np.float64]
    noise: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StepTaken:
    """One control step: everything needed to re-simulate it.

    Attributes:
        episode: The episode.
        step: Index of the step within the episode (0 for the first action).
        sim_time: Simulation time after the step in [s].
        action: The intended change ``u`` the controller was handed before noise (the action as
            given, or what an option task made of it: a residual policy's correction plus the
            guide follower's step, a robot-frame action turned into the map frame).
        target: The target handed to the controller (``x + u`` plus noise, normalised).
        qpos: ``qpos`` after the step.
        qvel: ``qvel`` after the step.
        configuration: Configuration after the step.
        reward: Reward of the step.
        done: Whether the episode ended with this step.
        option_id: The active option, if any.
        distance_to_goal: Distance in [m] from the goal point after the step.
    """

    episode: int
    step: int
    sim_time: float
    action: NDArray[np.float64]
    target: NDArray[np.float64]
    qpos: NDArray[np.float64]
    qvel: NDArray[np.float64]
    configuration: NDArray[np.float64]
    reward: float
    done: bool
    option_id: str | None
    distance_to_goal: float


@dataclass(frozen=True)
class OptionSwitched:
    """The composed policy moved to its next controller state."""

    episode: int
    step: int
    option_id: str
    previous: str | None


@dataclass(frozen=True)
class RecoveryPlanned:
    """The composed policy planned again from where the robot is (a recovery).

    Attributes:
        episode: The execution episode.
        step: The step after which it planned.
        reason: ``"drift"`` (the robot entered a state the active options may not visit) or
            ``"no_progress"`` (the active option ran past its step limit).
        state: The abstract state the robot was in.
        option_ids: The new plan, its first leg included (empty: no plan was found).
    """

    episode: int
    step: int
    reason: str
    state: int
    option_ids: tuple[str, ...]


@dataclass(frozen=True)
class PlanComputed:
    """A high-level plan: the option ids in order, and its estimated cost."""

    option_ids: tuple[str, ...]
    cost: float


@dataclass(frozen=True, eq=False)
class GuideComputed:
    """An option guide (paper Def. 8): ``(n, d)`` configurations."""

    option_id: str
    points: NDArray[np.float64]


@dataclass(frozen=True)
class EpisodeEnded:
    """An episode ended (``status`` is a :class:`~sharp_mj.tasks.Status` value)."""

    episode: int
    status: str
    steps: int
    total_reward: float


@dataclass(frozen=True)
class RunEnded:
    """The run ended; ``summary`` is JSON-serialisable."""

    summary: Mapping[str, Any]


Event = (
    RunStarted
    | SceneDescribed
    | AbstractionDescribed
    | EpisodeStarted
    | StepTaken
    | OptionSwitched
    | RecoveryPlanned
    | PlanComputed
    | GuideComputed
    | EpisodeEnded
    | RunEnded
)


class EventSink(abc.ABC):
    """Turns events into something durable (a file)."""

    @abc.abstractmethod
    def handle(self, event: Event) -> None:
        """Consume one event."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Flush and finish; called once."""


class Recorder:
    """Routes events to sinks and decides which episodes are recorded.

    Args:
        sinks: Where events go. With no sink the recorder records nothing.
        training_every: Record every N-th training episode (evaluation and execution episodes are
            always recorded).
        record_all: Record every training episode.
        enabled: ``False`` switches recording off entirely.
    """

    def __init__(
        self,
        sinks: Iterable[EventSink] = (),
        *,
        training_every: int = 10,
        record_all: bool = False,
        enabled: bool = True,
    ) -> None:
        if training_every < 1:
            raise ArgumentError(f"training_every must be >= 1, got {training_every}")
        self._sinks: list[EventSink] = list(sinks) if enabled else []
        self.training_every = training_every
        self.record_all = record_all
        self._episodes = 0
        self._training_seen = 0
        self._closed = False

    @property
    def active(self) -> bool:
        """Whether anything is recorded at all."""
        return bool(self._sinks) and not self._closed

    def next_episode(self, kind: EpisodeKind) -> tuple[int, bool]:
        """Allocate the next episode index and say whether that episode is recorded."""
        if kind not in EPISODE_KINDS:
            raise ArgumentError(f"unknown episode kind {kind!r}; choose one of {EPISODE_KINDS}")
        index = self._episodes
        self._episodes += 1
        if not self.active:
            return index, False
        if kind != "training" or self.record_all:
            return index, True
        sampled = self._training_seen % self.training_every == 0
        self._training_seen += 1
        return index, sampled

    def emit(self, event: Event) -> None:
        """Hand ``event`` to every sink (no-op when inactive)."""
        if not self.active:
            return
        for sink in self._sinks:
            sink.handle(event)

    def close(self) -> None:
        """Close every sink once; later calls do nothing."""
        if self._closed:
            return
        self._closed = True
        errors = []
        for sink in self._sinks:
            try:
                sink.close()
            except Exception as exc:  # close the others before reporting
                errors.append(exc)
        if errors:
            raise errors[0]

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


NULL_RECORDER = Recorder(enabled=False)


def as_list(values: Sequence[float] | NDArray[np.float64]) -> list[float]:
    """A JSON-friendly list of floats."""
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]
