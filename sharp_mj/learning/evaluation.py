"""Evaluating option policies: noisy episodes of the deterministic policy, here or on workers.

An option's evaluation is ``episodes`` episodes of its deterministic policy under the task's
control noise (:func:`evaluate`). Episode ``k`` of an option task draws its start and its noise
from its own seeds (``EpisodeSeeds(seed, k)``), so the episodes of one evaluation are independent
of each other and of who runs them. :class:`EvaluationPool` uses that: it runs some of an
evaluation's episodes in worker processes, the rest here, and puts the outcomes together in
episode order, so the :class:`Evaluation` equals the one :func:`evaluate` gives alone, arrivals
included. Learning an option is mostly evaluations (20 episodes per candidate policy and per
handover), and a solve learns in one process, so a second core otherwise sits idle.

An evaluation may give up (``give_up_after``): it stops at that many failed episodes, where only
a better evaluation than one already made matters (a later starting policy of an option). The
pool then runs the episodes in rounds, each as long as the failures still to come before giving
up, and cuts them at the failure that gives up, as :func:`evaluate` alone does.

Workers rebuild the base task from its description (as :func:`sharp_mj.tasks.load` takes it) and
an option task from :meth:`~sharp_mj.options.task.OptionTask.environment_kwargs`, run one torch
thread each, and are used once they have started (until then this process runs every episode).
Episodes a worker runs while a recording is on are recorded there and replayed into this
process's recorder, each as one complete episode, after the episodes run here.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import threading
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import BrokenExecutor, Future, ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import torch
from numpy.typing import NDArray

from sharp_mj.core.events import Event, EventSink, Recorder
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.learning.policy_action import constant_action, deterministic_action, portable
from sharp_mj.options.task import OptionTask, StateAbstraction, make_option_environment
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.reach import Status


@dataclass(frozen=True)
class Evaluation:
    """Result of evaluating a policy on ``episodes`` noisy episodes."""

    episodes: int
    success_rate: float
    mean_return: float
    mean_steps: float  # over successful episodes; nan if none succeeded
    statuses: dict[str, int]
    # The physics state at the end of each successful episode: where the policy hands over.
    arrivals: tuple[NDArray[np.float64], ...] = field(default=(), repr=False, compare=False)
    # Stopped at its ``give_up_after``-th failed episode, before the episodes asked for.
    given_up: bool = False

    @property
    def failures(self) -> int:
        """Episodes that did not reach the termination set."""
        return self.episodes - round(self.success_rate * self.episodes)

    def pooled_with(self, other: Evaluation) -> Evaluation:
        """This evaluation and ``other`` (more episodes of the same policy) as one."""
        if not other.episodes or not self.episodes:
            return self if self.episodes else other
        episodes = self.episodes + other.episodes
        successes = [round(e.success_rate * e.episodes) for e in (self, other)]
        reached = sum(successes)
        steps = [e.mean_steps * n for e, n in zip((self, other), successes, strict=True) if n]
        statuses = dict(self.statuses)
        for status, count in other.statuses.items():
            statuses[status] = statuses.get(status, 0) + count
        return Evaluation(
            episodes,
            reached / episodes,
            (self.mean_return * self.episodes + other.mean_return * other.episodes) / episodes,
            sum(steps) / reached if reached else math.nan,
            statuses,
            self.arrivals + other.arrivals,
        )

    def identical(self, other: Evaluation) -> bool:
        """Equal to ``other`` in every field, the arrival states included, bit for bit."""
        return (
            self == other
            and len(self.arrivals) == len(other.arrivals)
            and all(
                np.array_equal(a, b) for a, b in zip(self.arrivals, other.arrivals, strict=True)
            )
        )


@dataclass(frozen=True)
class EpisodeOutcome:
    """How one evaluation episode ended (``arrival``: the final physics state on success)."""

    status: str
    steps: int
    total_reward: float
    arrival: NDArray[np.float64] | None = field(default=None, repr=False)

    @property
    def reached(self) -> bool:
        """Whether the episode reached the termination set."""
        return self.status == Status.REACHED_GOAL.value


class Evaluator(Protocol):
    """What learning calls to evaluate a policy: ``evaluator(model, env, episodes)``, with
    ``give_up_after`` where only a better evaluation than one already made matters."""

    def __call__(
        self,
        model: Any,
        env: SharpEnvironment,
        episodes: int,
        *,
        give_up_after: int | None = None,
    ) -> Evaluation: ...


def run_episode(model: Any, env: SharpEnvironment) -> EpisodeOutcome:
    """One episode of the deterministic policy (actions in [-1, 1]). An option task does not
    compute the observations of a policy that ignores them (the guide follower)."""
    scale = env.physics.robot.step_bound
    constant = constant_action(model)
    task = env.task
    blind = constant is not None and isinstance(task, OptionTask)
    if blind:
        task.observe = False
    try:
        ts = env.reset()
        total = 0.0
        while not ts.last():
            if constant is None:
                action = deterministic_action(model, ts.observation["observation"])
            else:
                action = constant
            ts = env.step(np.asarray(action, dtype=float) * scale)
            total += float(ts.reward)
    finally:
        if blind:
            task.observe = True
    reached = env.status is Status.REACHED_GOAL
    return EpisodeOutcome(
        env.status.value, env.steps, total, env.physics.state() if reached else None
    )


def summarize(outcomes: Sequence[EpisodeOutcome], *, given_up: bool = False) -> Evaluation:
    """The :class:`Evaluation` of ``outcomes``, in episode order."""
    statuses: dict[str, int] = {}
    for o in outcomes:
        statuses[o.status] = statuses.get(o.status, 0) + 1
    reached = [o for o in outcomes if o.reached]
    return Evaluation(
        len(outcomes),
        len(reached) / len(outcomes) if outcomes else 0.0,
        float(np.mean([o.total_reward for o in outcomes])) if outcomes else math.nan,
        float(np.mean([o.steps for o in reached])) if reached else math.nan,
        statuses,
        tuple(o.arrival for o in reached if o.arrival is not None),
        given_up,
    )


def _give_up_at(outcomes: Sequence[EpisodeOutcome], give_up_after: int | None) -> int | None:
    """How many of ``outcomes`` an evaluation that gives up after ``give_up_after`` failures
    runs (``None``: all of them)."""
    if give_up_after is None:
        return None
    failed = 0
    for k, o in enumerate(outcomes):
        failed += not o.reached
        if failed >= give_up_after:
            return k + 1
    return None


def evaluate(
    model: Any, env: SharpEnvironment, episodes: int, *, give_up_after: int | None = None
) -> Evaluation:
    """Run ``episodes`` episodes of the deterministic policy (actions in [-1, 1]).

    ``give_up_after``: stop at that many failed episodes (the evaluation then holds the episodes
    run, ``given_up``), where all that matters is whether the policy does better than that.
    """
    outcomes: list[EpisodeOutcome] = []
    for _ in range(episodes):
        outcomes.append(run_episode(model, env))
        if len(outcomes) < episodes and _give_up_at(outcomes, give_up_after) is not None:
            return summarize(outcomes, given_up=True)
    return summarize(outcomes)


class EvaluationPool:
    """Evaluations of option policies split between this process and ``workers`` processes.

    Args:
        base: The real task (its ``description`` rebuilds it in a worker).
        abstraction: The abstraction of its option tasks.
        workers: Worker processes (at least 1).

    Use it as an :class:`Evaluator` (``pool(model, env, episodes)``); close it, or use it as a
    context manager. Environments that are not option tasks are evaluated here.
    """

    def __init__(
        self, base: SharpEnvironment, abstraction: StateAbstraction, *, workers: int
    ) -> None:
        if workers < 1:
            raise ArgumentError(f"an evaluation pool needs at least 1 worker, got {workers}")
        self.workers = workers
        self.episodes_here = 0  # episodes of evaluations that ran in this process
        self.episodes_on_workers = 0
        self._broken = False
        self._pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker,
            initargs=(dict(base.description), abstraction),
        )
        # One no-op per worker: once one has run, a worker has finished starting. (A worker that
        # starts first may run two; then a share may wait for a worker that runs another.)
        self._ready = [self._pool.submit(os.getpid) for _ in range(workers)]

    def ready_workers(self) -> int:
        """Workers taken to have started (shares are given to that many; none once a worker
        has died)."""
        if self._broken:
            return 0
        return sum(f.done() and f.exception() is None for f in self._ready)

    def __call__(
        self,
        model: Any,
        env: SharpEnvironment,
        episodes: int,
        *,
        give_up_after: int | None = None,
    ) -> Evaluation:
        helpers = self.ready_workers()
        task = env.task
        if helpers == 0 or episodes < 2 or not isinstance(task, OptionTask):
            self.episodes_here += episodes
            return evaluate(model, env, episodes, give_up_after=give_up_after)
        first = task.next_episode
        if give_up_after is None:
            return summarize(self._run(model, env, list(range(first, first + episodes))))
        # In rounds, each as long as the failures still to come before giving up (no fewer
        # than the processes), cut at the failure that gives up: as ``evaluate`` alone.
        outcomes: list[EpisodeOutcome] = []
        while len(outcomes) < episodes:
            failed = sum(not o.reached for o in outcomes)
            n = min(max(give_up_after - failed, helpers + 1), episodes - len(outcomes))
            start = first + len(outcomes)
            outcomes += self._run(model, env, list(range(start, start + n)))
            stop = _give_up_at(outcomes, give_up_after)
            if stop is not None and stop < episodes:
                task.set_next_episode(first + stop)
                return summarize(outcomes[:stop], given_up=True)
        return summarize(outcomes)

    def _run(self, model: Any, env: SharpEnvironment, indices: list[int]) -> list[EpisodeOutcome]:
        """The outcomes of episodes ``indices`` (consecutive), split between this process and
        the workers; the task's next episode is the one after them."""
        task = env.task
        assert isinstance(task, OptionTask)
        helpers = self.ready_workers()
        first, episodes = indices[0], len(indices)
        if helpers == 0 or episodes < 2:
            self.episodes_here += episodes
            task.set_next_episode(first)
            return [run_episode(model, env) for _ in indices]
        shares = min(helpers + 1, episodes)
        recording = env.recorder.active
        request = pickle.dumps(
            (
                dict(env.description),
                task.environment_kwargs(),
                portable(model),
                env.episode_labels if recording else None,
            )
        )
        futures: list[tuple[list[int], Future | None]] = []
        for k in range(1, shares):
            try:
                future = self._pool.submit(_run_share, request, indices[k::shares])
            except BrokenExecutor:  # submitting after a worker died
                future = None
            futures.append((indices[k::shares], future))
        outcomes: dict[int, EpisodeOutcome] = {}
        ran_elsewhere = 0
        for k in indices[0::shares]:
            task.set_next_episode(k)
            outcomes[k] = run_episode(model, env)
        for share, future in futures:
            try:
                if future is None:
                    raise BrokenExecutor
                results, events = future.result()
            except BrokenExecutor:  # a worker died (killed, out of memory): run its share here
                if not self._broken:
                    warnings.warn(
                        "an evaluation worker stopped; evaluating in this process from now on",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                self._broken = True
                for k in share:
                    task.set_next_episode(k)
                    outcomes[k] = run_episode(model, env)
                continue
            outcomes.update(zip(share, results, strict=True))
            ran_elsewhere += len(share)
            if recording:
                _replay_events(env.recorder, events)
        task.set_next_episode(first + episodes)
        self.episodes_on_workers += ran_elsewhere
        self.episodes_here += episodes - ran_elsewhere
        return [outcomes[k] for k in indices]

    def close(self) -> None:
        """Stop the workers."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    @property
    def worker_pids(self) -> tuple[int, ...]:
        """The process ids of the pool's workers."""
        return tuple(self._pool._processes)  # the executor's own record of them

    def __enter__(self) -> EvaluationPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Collect(EventSink):
    def __init__(self) -> None:
        self.events: list[Event] = []

    def handle(self, event: Event) -> None:
        self.events.append(event)


def _replay_events(recorder: Recorder, events: Sequence[Event]) -> None:
    """Emit a worker's recorded episodes with episode indices of ``recorder``'s run."""
    index: dict[int, int] = {}
    for event in events:
        old = getattr(event, "episode", None)
        if old is None:
            recorder.emit(event)
            continue
        if old not in index:
            index[old] = recorder.next_episode("evaluation")[0]
        recorder.emit(replace(event, episode=index[old]))  # type: ignore[arg-type]


_WORKER: dict[str, Any] = {}


def exit_with_parent(poll_s: float = 1.0) -> None:
    """End this worker process once the process that started it has ended.

    A pool's workers wait for work until told to stop; a solve that is killed (``SIGKILL``, or a
    signal it does not handle) never tells them, and they would wait for ever. A daemon thread
    watches the parent process id, which changes when the parent ends and the worker is adopted.
    """
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(0)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _start_worker(description: dict[str, Any], abstraction: StateAbstraction) -> None:
    from sharp_mj import tasks

    exit_with_parent()
    torch.set_num_threads(1)
    _WORKER["base"] = tasks.load(
        description["robot"], description["env"], task_kwargs=description.get("task_kwargs") or {}
    )
    _WORKER["abstraction"] = abstraction


def _run_share(request: bytes, indices: list[int]) -> tuple[list[EpisodeOutcome], list[Event]]:
    description, kwargs, policy, labels = pickle.loads(request)
    env = make_option_environment(
        _WORKER["base"], _WORKER["abstraction"], description=description, **kwargs
    )
    sink = _Collect()
    if labels is not None:
        env.set_recorder(Recorder([sink]), kind=labels[0], option_id=labels[1])
    task = env.task
    assert isinstance(task, OptionTask)
    outcomes = []
    for k in indices:
        task.set_next_episode(k)
        outcomes.append(run_episode(policy, env))
    return outcomes, sink.events
