"""Learning the options of a plan: one after the other, or concurrently on a process pool.

:func:`learn_planned_option` is the one way an option of a plan is learned: an option task for
training and one for evaluation (seeds ``seed`` and ``seed + 1``) on the real task's robot,
physics and noise, then :func:`~sharp_mj.learning.policy.learn_option`. Once their guides are
known, the options of a plan are independent of each other, so :func:`learn_concurrently` runs
several in worker processes (spawned, one torch thread each, so ``workers`` processes never
oversubscribe the cores). Every job carries its own seeds, so a policy learned in a worker is the
one the same job gives in the main process.

Workers rebuild the real task from its description (``robot``, ``env``, ``task_kwargs``, as
:func:`sharp_mj.tasks.load` takes them); they write each policy atomically to its library path
and return what the library records. Only the main process writes the library's manifest.
"""

from __future__ import annotations

import multiprocessing
import tempfile
import time
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sharp_mj.core.events import NULL_RECORDER, Recorder
from sharp_mj.core.exceptions import ArgumentError, UnknownNameError
from sharp_mj.learning.evaluation import Evaluator, evaluate, exit_with_parent
from sharp_mj.learning.policy import (
    Evaluation,
    LearningResult,
    learn_option,
    save_model,
    zero_correction,
)
from sharp_mj.learning.profile import LearningProfile
from sharp_mj.learning.ray_backend import start_ray
from sharp_mj.options.endpoints import Option
from sharp_mj.options.guide import Guide
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import StateAbstraction, make_option_environment
from sharp_mj.tasks.environment import SharpEnvironment


def learn_planned_option(
    base: SharpEnvironment,
    abstraction: StateAbstraction,
    reward: PseudoReward,
    *,
    prof: LearningProfile,
    seed: int,
    start_configuration: np.ndarray | None = None,
    initial_model: Any = None,
    alternatives: Sequence[Any] = (),
    deadline: float | None = None,
    recorder: Recorder = NULL_RECORDER,
    on_evaluation: Callable[[int, Evaluation], None] | None = None,
    evaluator: Evaluator = evaluate,
    defer_from: float | None = None,
    start_evaluation: Evaluation | None = None,
) -> LearningResult:
    """Learn the option of ``reward`` on ``base``'s robot, physics and noise (from the best of
    ``initial_model``, e.g. the option prior, and ``alternatives``, when one is given: see
    :func:`~sharp_mj.learning.policy.learn_option`); the profile sets the policy's action (direct
    or residual) and observation; ``evaluator`` runs the evaluations; ``defer_from`` and
    ``start_evaluation`` as in :func:`~sharp_mj.learning.policy.learn_option`."""
    environments = [
        make_option_environment(
            base,
            abstraction,
            reward,
            seed=s,
            start_configuration=start_configuration,
            residual=prof.action == "residual",
            observation=prof.observation,
            residual_scale=prof.residual_scale,
        )
        for s in (seed, seed + 1)
    ]
    train, evaluation = environments
    option_id = reward.option.id
    train.set_recorder(recorder, kind="training", option_id=option_id)
    evaluation.set_recorder(recorder, kind="evaluation", option_id=option_id)
    return learn_option(
        train,
        evaluation,
        prof,
        seed=seed,
        deadline=deadline,
        initial_model=initial_model,
        alternatives=alternatives,
        on_evaluation=on_evaluation,
        evaluator=evaluator,
        defer_from=defer_from,
        start_evaluation=start_evaluation,
    )


@dataclass(frozen=True)
class LearningJob:
    """One option to learn in a worker.

    Attributes:
        option: The option.
        guide: Its guide.
        seed: Seed of its learning (as the sequential path derives it).
        policy_path: Where the policy is written.
        start_configuration: For the initial option, the task's start configuration.
        defer_from: As in :func:`~sharp_mj.learning.policy.learn_option`.
    """

    option: Option
    guide: Guide
    seed: int
    policy_path: Path
    start_configuration: tuple[float, ...] | None = None
    defer_from: float | None = None


@dataclass(frozen=True)
class JobResult:
    """What a worker learned for one :class:`LearningJob` (the policy is at ``policy_path``)."""

    option_id: str
    evaluation: Evaluation
    steps: int
    wall_time_s: float
    stopped: str
    policy_path: Path
    origin: str = "learned"
    evaluations: tuple[tuple[int, float, float], ...] = ()  # (steps, success rate, mean return)


@dataclass(frozen=True)
class WorkerSetup:
    """What every worker needs besides its jobs (``prior``: the option prior's file, which each
    job starts from, for a profile with ``prior``)."""

    description: dict[str, Any]
    abstraction: Any
    prof: LearningProfile
    reward: dict[str, Any]  # keyword arguments of PseudoReward besides option and guide
    deadline: float | None
    prior: Path | None = None


_WORKER: dict[str, Any] = {}


def _start_local_worker(setup: WorkerSetup) -> None:
    exit_with_parent()  # (Ray ends its own workers)
    _start_worker(setup)


def _start_worker(setup: WorkerSetup) -> None:
    from sharp_mj import tasks

    torch.set_num_threads(1)
    d = setup.description
    _WORKER["setup"] = setup
    _WORKER["base"] = tasks.load(d["robot"], d["env"], task_kwargs=d.get("task_kwargs") or {})


def _run_job(job: LearningJob) -> JobResult:
    setup: WorkerSetup = _WORKER["setup"]
    reward = PseudoReward(job.option, job.guide, **setup.reward)
    start = None if job.start_configuration is None else np.asarray(job.start_configuration)
    learned = learn_planned_option(
        _WORKER["base"],
        setup.abstraction,
        reward,
        prof=setup.prof,
        seed=job.seed,
        start_configuration=start,
        **prior_starts(setup.prior, prior_first=setup.prof.prior_first),
        deadline=setup.deadline,
        defer_from=job.defer_from,
    )
    save_model(learned.model, job.policy_path)
    return JobResult(
        job.option.id,
        learned.evaluation,
        learned.steps,
        learned.wall_time_s,
        learned.stopped,
        job.policy_path,
        origin(learned, from_prior=setup.prior is not None, prof=setup.prof),
        learned.evaluations,
    )


def prior_starts(path: Path | None, *, prior_first: bool = True) -> dict[str, Any]:
    """The starting points of an option learned from the prior at ``path``, as keyword
    arguments of :func:`learn_planned_option`: the prior and the prior with a zero correction
    (the guide follower, with the prior's critics), in that order or (``prior_first=False``)
    the other; none without a prior."""
    if path is None:
        return {}
    from sharp_mj.learning.prior import load_prior

    prior, follower = load_prior(path), zero_correction(load_prior(path))
    first, second = (prior, follower) if prior_first else (follower, prior)
    return {"initial_model": first, "alternatives": (second,)}


def origin(learned: LearningResult, *, from_prior: bool, prof: LearningProfile) -> str:
    """How an option's policy came about, as the library records it: ``"zero_shot"`` (the
    prior, as it is), ``"fine_tuned"`` (SAC from the prior or its follower copy), ``"follower"``
    (the guide follower, a residual policy's zero correction, before any SAC step) or
    ``"learned"`` (SAC from scratch)."""
    if from_prior:
        if learned.steps > 0:
            return "fine_tuned"
        return "zero_shot" if (learned.start == 0) == prof.prior_first else "follower"
    return "follower" if learned.steps == 0 and prof.action == "residual" else "learned"


def learn_concurrently(
    setup: WorkerSetup,
    jobs: Sequence[LearningJob],
    *,
    workers: int,
    on_result: Callable[[JobResult], None] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> list[JobResult]:
    """Learn ``jobs`` on ``workers`` processes; results in the order of ``jobs``.

    ``backend``: ``"local"`` (spawned processes on this machine) or ``"ray"`` (Ray tasks of one
    CPU each, on the cluster at ``address`` or a local Ray with ``workers`` CPUs; a worker
    there sends its policy back, and this process writes it). ``on_result`` is called in this
    process as each job finishes.
    """
    if workers < 1:
        raise ArgumentError(f"workers must be at least 1, got {workers}")
    if backend not in ("local", "ray"):
        raise UnknownNameError("backend", backend, ("local", "ray"))
    if not jobs:
        return []
    results: list[JobResult | None] = [None] * len(jobs)

    def done(k: int, result: JobResult) -> None:
        results[k] = result
        if on_result is not None:
            on_result(result)

    if backend == "ray":
        _learn_on_ray(setup, jobs, workers=workers, address=address, done=done)
        return [r for r in results if r is not None]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=context,
        initializer=_start_local_worker,
        initargs=(setup,),
    ) as pool:
        futures = {pool.submit(_run_job, job): k for k, job in enumerate(jobs)}
        for future in as_completed(futures):
            done(futures[future], future.result())
    return [r for r in results if r is not None]


def _learn_on_ray(
    setup: WorkerSetup,
    jobs: Sequence[LearningJob],
    *,
    workers: int,
    address: str | None,
    done: Callable[[int, JobResult], None],
) -> None:
    ray = start_ray(num_cpus=workers, address=address)
    remote = ray.remote(num_cpus=1)(_run_ray_job)
    key = uuid.uuid4().hex
    # The prior travels as bytes: another machine need not have this file at this path.
    prior = None if setup.prior is None else setup.prior.read_bytes()
    shared = ray.put((setup, prior))
    # Clocks of other machines are not this one's: each job gets the seconds left instead.
    left = None if setup.deadline is None else setup.deadline - time.monotonic()
    refs = {remote.remote(key, shared, left, job): k for k, job in enumerate(jobs)}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            result, policy = ray.get(ref)
            path = result.policy_path
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.stem}.tmp.zip")
            tmp.write_bytes(policy)
            tmp.replace(path)
            done(refs[ref], result)


def _run_ray_job(
    key: str, shared: tuple[WorkerSetup, bytes | None], left: float | None, job: LearningJob
) -> tuple[JobResult, bytes]:
    """One job in a Ray worker: its result and the policy file's bytes."""
    setup, prior = shared
    if _WORKER.get("key") != key:
        if prior is not None:
            where = Path(tempfile.mkdtemp(prefix="sharp-prior-")) / "prior.zip"
            where.write_bytes(prior)
            _WORKER["prior"] = where
        _start_worker(setup)
        _WORKER["key"] = key
    deadline = None if left is None else time.monotonic() + left
    _WORKER["setup"] = replace(
        setup, deadline=deadline, prior=_WORKER.get("prior") if prior is not None else None
    )
    with tempfile.TemporaryDirectory() as scratch:
        local = Path(scratch) / job.policy_path.name
        result = _run_job(replace(job, policy_path=local))
        policy = local.read_bytes()
    return replace(result, policy_path=job.policy_path), policy
