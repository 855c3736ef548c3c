"""Learning the options of a plan concurrently gives what learning them one by one gives."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import torch

from sharp_mj import tasks
from sharp_mj.core.exceptions import UnknownNameError
from sharp_mj.core.maps import save_map
from sharp_mj.learning.evaluation import EvaluationPool
from sharp_mj.learning.jobs import (
    LearningJob,
    WorkerSetup,
    learn_concurrently,
    learn_planned_option,
    prior_starts,
)
from sharp_mj.learning.library import OptionLibrary
from sharp_mj.learning.policy import load_model
from sharp_mj.learning.prior import prior_path
from sharp_mj.learning.profile import profile
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.planning.solver import Solver, SolveSettings
from tests.planner_maps import three_room_abstraction, three_room_map

# SAC from scratch with a hundred steps: enough to change every weight.
SMALL = profile(
    "fast-direct", eval_episodes=2, eval_every=100, max_steps=100, warmup_steps=50, threshold=1.01
)


@pytest.mark.timeout(600)
@pytest.mark.parametrize(
    ("backend", "from_prior"),
    [
        ("local", False),
        # SAC learned on Ray: [local-False] covers learning in another process, [ray-True] the
        # transport of the prior and the policy to and from a Ray worker.
        pytest.param("ray", False, marks=pytest.mark.slow),
        ("ray", True),
    ],
)
def test_a_job_learned_in_a_worker_equals_the_same_job_learned_here(
    tmp_path: Path, backend: str, from_prior: bool
) -> None:
    ray = pytest.importorskip("ray") if backend == "ray" else None
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load(
        "point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0), "noise": 0.5}
    )
    abstraction = three_room_abstraction()
    planner = PlanarGuidePlanner(abstraction, base.physics.robot)
    options = centroid_options(abstraction, 0.5)[:2]
    jobs = [
        LearningJob(o, planner.plan(o, seed=0), seed=10 + k, policy_path=tmp_path / f"{k}.zip")
        for k, o in enumerate(options)
    ]
    prof, prior = SMALL, None
    if from_prior:  # the prior travels to the worker as bytes; at threshold 0 it is kept as is
        prof = profile("prior", eval_episodes=2, threshold=0.0)
        prior = prior_path("point")
    setup = WorkerSetup(
        dict(base.description), abstraction, prof, {"variant": "paper"}, None, prior
    )
    finished: list[str] = []
    try:
        results = learn_concurrently(
            setup, jobs, workers=2, backend=backend,
            on_result=lambda r: finished.append(r.option_id),
        )  # fmt: skip
    finally:
        if ray is not None:
            ray.shutdown()
    assert [r.option_id for r in results] == [o.id for o in options]
    assert sorted(finished) == sorted(o.id for o in options)
    for job, result in zip(jobs, results, strict=True):
        here = learn_planned_option(
            base,
            abstraction,
            PseudoReward(job.option, job.guide),
            prof=prof,
            seed=job.seed,
            **prior_starts(prior, prior_first=prof.prior_first),
        )
        assert result.steps == here.steps == (0 if from_prior else prof.max_steps)
        a, b = result.evaluation, here.evaluation
        assert (a.success_rate, a.mean_return, a.statuses) == (
            b.success_rate,
            b.mean_return,
            b.statuses,
        )
        there = load_model(result.policy_path).policy.state_dict()
        for name, value in here.model.policy.state_dict().items():
            assert torch.equal(value, there[name]), name
    with pytest.raises(ValueError, match="workers"):
        learn_concurrently(setup, jobs, workers=0)
    with pytest.raises(UnknownNameError, match="local"):
        learn_concurrently(setup, jobs, workers=2, backend="dask")


@pytest.mark.timeout(600)
@pytest.mark.parametrize(
    ("workers", "evaluation_workers"), [(2, 0), (1, 1)], ids=["learning", "evaluation"]
)
def test_the_solver_learns_a_plan_on_two_processes_as_on_one(
    tmp_path: Path, workers: int, evaluation_workers: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A solve does not wait for its evaluation workers (it evaluates here until they have
    # started); this one does, so that its evaluations are split whatever the machine's load.
    started = EvaluationPool.ready_workers

    def ready_workers(pool: EvaluationPool) -> int:
        deadline = time.monotonic() + 120
        while started(pool) < pool.workers and time.monotonic() < deadline:
            time.sleep(0.1)
        return started(pool)

    monkeypatch.setattr(EvaluationPool, "ready_workers", ready_workers)
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    abstraction = three_room_abstraction()
    kwargs = {"start": (1.5, 1.5), "goal": (10.5, 2.5), "seed": 1}
    results, libraries = [], []
    for k, (n, m) in enumerate([(1, 0), (workers, evaluation_workers)]):
        settings = SolveSettings(
            library_dir=tmp_path / f"library{k}",
            executions=5,
            workers=n,
            evaluation_workers=m,
        )
        env = tasks.load("point", path, task_kwargs=kwargs)
        solver = Solver(env, settings, abstraction=abstraction)
        results.append(solver.solve())
        libraries.append(solver.library)
    sequential, parallel = results
    assert sequential.status == parallel.status == "solved"
    if evaluation_workers:
        assert parallel.evaluation_episodes["on_workers"] > 0
    assert parallel.options_learned == sequential.options_learned  # the same, in plan order
    assert not parallel.options_reused
    assert [e["success"] for e in parallel.executions] == [
        e["success"] for e in sequential.executions
    ]
    one, two = libraries
    assert set(one) == set(two)
    for option_id in one:
        a, b = one[option_id], two[option_id]
        assert (a.success_rate, a.cost, a.training_steps) == (
            b.success_rate,
            b.cost,
            b.training_steps,
        )
        np.testing.assert_array_equal(a.guide, b.guide)
    assert isinstance(two, OptionLibrary)
