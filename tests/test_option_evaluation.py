"""An evaluation split over worker processes equals the same evaluation in one process."""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.cli.solve import evaluation_workers
from sharp_mj.core.events import EpisodeEnded, EpisodeStarted, Event, EventSink, Recorder, StepTaken
from sharp_mj.core.exceptions import TaskError
from sharp_mj.core.maps import save_map
from sharp_mj.learning.evaluation import (
    Evaluation,
    EvaluationPool,
    evaluate,
    run_episode,
    summarize,
)
from sharp_mj.learning.pool import Follower
from sharp_mj.learning.prior import load_prior, prior_path
from sharp_mj.learning.profile import profile
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from tests.planner_maps import three_room_abstraction, three_room_map


class ListSink(EventSink):
    def __init__(self) -> None:
        self.events: list[Event] = []

    def handle(self, event: Event) -> None:
        self.events.append(event)


@pytest.fixture(scope="module")
def option_setup(tmp_path_factory: pytest.TempPathFactory):
    path = save_map(three_room_map(), tmp_path_factory.mktemp("map") / "three.yaml")
    base = tasks.load(
        "point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0), "noise": 1.0}
    )
    abstraction = three_room_abstraction()
    option = centroid_options(abstraction, 0.5)[0]
    guide = PlanarGuidePlanner(abstraction, base.physics.robot).plan(option, seed=0)
    assert guide is not None
    return base, abstraction, PseudoReward(option, guide, variant="potential")


def _ready(pool: EvaluationPool) -> EvaluationPool:
    deadline = time.monotonic() + 120
    while pool.ready_workers() < pool.workers:
        assert time.monotonic() < deadline, "the evaluation workers did not start"
        time.sleep(0.1)
    return pool


@pytest.fixture(scope="module")
def pool(option_setup):
    """Two evaluation workers, shared by the tests of this module (each starts in seconds)."""
    base, abstraction, _ = option_setup
    with _ready(EvaluationPool(base, abstraction, workers=2)) as shared:
        yield shared


def _counts(pool: EvaluationPool) -> tuple[int, int]:
    return pool.episodes_here, pool.episodes_on_workers


@pytest.mark.timeout(300)
def test_an_evaluation_on_workers_equals_the_evaluation_in_one_process(
    option_setup, pool: EvaluationPool
) -> None:
    base, abstraction, reward = option_setup
    prior = load_prior(prior_path("point"))
    models = {"prior": prior, "follower": Follower(base.physics.robot.dim)}
    here_before, workers_before = _counts(pool)
    for name, model in models.items():
        here, split = (
            make_option_environment(
                base, abstraction, reward, seed=3, residual=True, observation="local"
            )
            for _ in range(2)
        )
        for _ in range(2):  # the second evaluation goes on with the next episodes
            alone, shared = evaluate(model, here, 7), pool(model, split, 7)
            assert alone.identical(shared), name
            assert alone.success_rate > 0.0  # episodes that reach hand over their states
            assert split.task.next_episode == here.task.next_episode
    assert here.task.next_episode == 14
    here_after, workers_after = _counts(pool)
    assert here_after - here_before == 12  # episodes 0, 3 and 6 of each evaluation
    assert workers_after - workers_before == 16  # two of every three episodes


@pytest.mark.timeout(300)
@pytest.mark.parametrize("update", ["sb3", "fused"])
def test_a_reference_policy_acts_on_workers_as_it_does_here(
    option_setup, pool: EvaluationPool, update: str
) -> None:
    """A worker gets the model's network with its choice against the reference (the critics
    may keep the follower where the actor's correction is worse), not the actor alone."""
    import torch

    from sharp_mj.learning.policy import option_gym, sac_class

    base, abstraction, reward = option_setup
    here, split = (
        make_option_environment(base, abstraction, reward, seed=5, residual=True) for _ in range(2)
    )
    model = sac_class(reference=True, update=update)(
        "MlpPolicy", option_gym(here), policy_kwargs={"net_arch": [16, 16]}, seed=0, device="cpu"
    )
    with torch.no_grad():
        model.actor.mu.bias.fill_(-0.6)  # a correction the critics reject in some states
    alone, shared = evaluate(model, here, 6), pool(model, split, 6)
    assert alone.identical(shared)


@pytest.mark.timeout(300)
def test_episodes_run_on_workers_are_recorded_here_in_full(
    option_setup, pool: EvaluationPool
) -> None:
    base, abstraction, reward = option_setup
    model = Follower(base.physics.robot.dim)
    sinks = []
    _, workers_before = _counts(pool)
    for run in (evaluate, pool):
        sink = ListSink()
        env = make_option_environment(base, abstraction, reward, seed=5, residual=True)
        env.set_recorder(Recorder([sink]), kind="evaluation", option_id=reward.option.id)
        run(model, env, 4)
        sinks.append(sink)
    assert _counts(pool)[1] - workers_before == 2  # episodes 1 and 2
    alone, shared = sinks
    for sink in sinks:
        started = [e for e in sink.events if isinstance(e, EpisodeStarted)]
        assert sorted(e.episode for e in started) == [0, 1, 2, 3]
        assert {e.kind for e in started} == {"evaluation"}
        assert {e.option_id for e in started} == {reward.option.id}

    def episodes(events: list[Event]) -> dict[int, list[Event]]:
        """Each episode's events, keyed by its episode seeds, the episode index left out."""
        starts = {e.episode: e.seeds.episode for e in events if isinstance(e, EpisodeStarted)}
        out: dict[int, list[Event]] = {}
        for e in events:
            if isinstance(e, EpisodeStarted | StepTaken | EpisodeEnded):
                out.setdefault(starts[e.episode], []).append(e)
        return out

    a, b = episodes(alone.events), episodes(shared.events)
    assert sorted(a) == sorted(b) == [0, 1, 2, 3]
    for k in a:
        assert len(a[k]) == len(b[k]) > 2
        for x, y in zip(a[k], b[k], strict=True):
            assert type(x) is type(y)
            if isinstance(x, StepTaken):
                np.testing.assert_array_equal(x.qpos, y.qpos)
                assert x.reward == y.reward
            if isinstance(x, EpisodeEnded):
                assert (x.status, x.steps, x.total_reward) == (y.status, y.steps, y.total_reward)


def test_eval_workers_takes_a_count_or_auto() -> None:
    assert evaluation_workers("0") == 0
    assert evaluation_workers("2") == 2
    assert 0 <= evaluation_workers("auto") <= 3
    for bad in ("-1", "two", "1.5"):
        with pytest.raises(TaskError, match="--eval-workers"):
            evaluation_workers(bad)
    with pytest.raises(ValueError, match="at least 1 worker"):
        EvaluationPool(None, None, workers=0)  # type: ignore[arg-type]


def test_learning_with_an_evaluation_pool_learns_what_it_learns_without(
    option_setup, pool: EvaluationPool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sharp_mj.learning.jobs import learn_planned_option

    base, abstraction, reward = option_setup
    prof = profile(
        "fast-direct", eval_episodes=4, eval_every=150, max_steps=300, warmup_steps=100,
        threshold=1.01,
    )  # fmt: skip
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    _, workers_before = _counts(pool)
    results = [
        learn_planned_option(base, abstraction, reward, prof=prof, seed=4, evaluator=e)
        for e in (evaluate, pool)
    ]
    # Episodes 1 and 2 of each of three evaluations: two while learning, and the policy kept
    # (the best of them, at the step cap) evaluated again.
    assert _counts(pool)[1] - workers_before == 6
    # SB3 left no log directory behind (torch may put its compile cache there on first use).
    left = [p for p in scratch.iterdir() if not p.name.startswith("torchinductor_")]
    assert left == []
    alone, shared = results
    assert alone.evaluations == shared.evaluations
    assert alone.evaluation.statuses == shared.evaluation.statuses
    assert alone.steps == shared.steps == 300
    for a, b in zip(
        alone.model.policy.state_dict().values(),
        shared.model.policy.state_dict().values(),
        strict=True,
    ):
        assert np.array_equal(a.numpy(), b.numpy())


@pytest.mark.timeout(300)
def test_a_worker_that_dies_leaves_its_episodes_to_this_process(option_setup) -> None:
    import os
    import signal

    base, abstraction, reward = option_setup
    model = Follower(base.physics.robot.dim)
    here, split = (
        make_option_environment(base, abstraction, reward, seed=9, residual=True) for _ in range(2)
    )
    with _ready(EvaluationPool(base, abstraction, workers=1)) as pool:
        for pid in list(pool.worker_pids):  # the executor's worker processes
            os.kill(pid, signal.SIGKILL)
        with pytest.warns(RuntimeWarning, match="evaluation worker stopped"):
            shared = pool(model, split, 6)
        assert evaluate(model, here, 6).identical(shared)
        assert pool.ready_workers() == 0 and pool.episodes_here == 6
        assert evaluate(model, here, 4).identical(pool(model, split, 4))  # in this process now


_HOLD_A_POOL = """
import sys, time
from tests.test_option_evaluation import _ready
from sharp_mj import tasks
from sharp_mj.core.maps import save_map
from sharp_mj.learning.evaluation import EvaluationPool
from tests.planner_maps import three_room_abstraction, three_room_map

if __name__ == "__main__":
    path = save_map(three_room_map(), sys.argv[1])
    base = tasks.load("point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0)})
    pool = _ready(EvaluationPool(base, three_room_abstraction(), workers=1))
    print(*pool.worker_pids, flush=True)  # the worker's pid
    time.sleep(300)
"""


@pytest.mark.timeout(300)
def test_the_workers_of_a_killed_solve_end_with_it(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys

    script = tmp_path / "hold.py"
    script.write_text(_HOLD_A_POOL)
    root = str(Path(__file__).parent.parent)
    holder = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path / "three.yaml")],
        stdout=subprocess.PIPE, text=True, cwd=root, env={**os.environ, "PYTHONPATH": root},
    )  # fmt: skip
    try:
        assert holder.stdout is not None
        (pid,) = (int(p) for p in holder.stdout.readline().split())
        os.kill(pid, 0)  # the worker runs
        holder.kill()  # SIGKILL: the pool is never shut down
        holder.wait()
        deadline = time.monotonic() + 30
        while _alive(pid):
            assert time.monotonic() < deadline, "the worker outlived the killed process"
            time.sleep(0.2)
    finally:
        if holder.poll() is None:
            holder.send_signal(signal.SIGKILL)


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_two_evaluations_pool_into_one_of_all_their_episodes() -> None:
    arrival = np.zeros(3)
    a = Evaluation(20, 0.9, 10.0, 100.0, {"reached_goal": 18, "collision": 2}, (arrival,) * 18)
    b = Evaluation(10, 0.5, 4.0, 40.0, {"reached_goal": 5, "timeout": 5}, (arrival,) * 5)
    pooled = a.pooled_with(b)
    assert pooled.episodes == 30 and pooled.success_rate == pytest.approx(23 / 30)
    assert pooled.mean_return == pytest.approx((200.0 + 40.0) / 30)
    assert pooled.mean_steps == pytest.approx((18 * 100.0 + 5 * 40.0) / 23)
    assert pooled.statuses == {"reached_goal": 23, "collision": 2, "timeout": 5}
    assert len(pooled.arrivals) == 23
    nothing = Evaluation(0, 0.0, float("nan"), float("nan"), {})
    assert a.pooled_with(nothing) is a and nothing.pooled_with(a) is a
    none_reached = Evaluation(5, 0.0, -1.0, float("nan"), {"collision": 5})
    assert math.isnan(none_reached.pooled_with(none_reached).mean_steps)


def test_the_guide_follower_is_evaluated_without_its_observations(
    option_setup, monkeypatch
) -> None:
    import sharp_mj.options.task as option_task
    from sharp_mj.learning.policy import zero_correction

    base, abstraction, reward = option_setup
    zeroed = zero_correction(load_prior(prior_path("point")))  # an SAC actor, output layer zero
    envs = [
        make_option_environment(
            base, abstraction, reward, seed=4, residual=True, observation="local"
        )
        for _ in range(2)
    ]
    observed = option_task.policy_observation
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return observed(*args, **kwargs)

    monkeypatch.setattr(option_task, "policy_observation", counted)
    blind = evaluate(zeroed, envs[0], 5)
    assert not calls  # the zeroed actor's action needs no observation
    assert envs[0].task.observe  # and the task observes again afterwards
    seeing = evaluate(Follower(base.physics.robot.dim), envs[1], 5)
    assert len(calls) > 5 * 10  # a policy with a predict is given every observation
    assert blind.identical(seeing)  # the same episodes, step for step
    assert blind.success_rate > 0.0


@pytest.mark.timeout(300)
def test_an_evaluation_gives_up_at_its_failure_alike_here_and_on_workers(tmp_path: Path) -> None:
    """``give_up_after=k`` stops at the k-th failed episode: the first episodes of the full
    evaluation, the task's next episode right after them, the same split over a worker."""
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    kwargs = {"start": (1.0, 1.0), "goal": (11.0, 3.0), "noise": 5.0}  # the prior fails some
    base = tasks.load("point", path, task_kwargs=kwargs)
    abstraction = three_room_abstraction()
    option = centroid_options(abstraction, 0.5)[0]
    guide = PlanarGuidePlanner(abstraction, base.physics.robot).plan(option, seed=0)
    assert guide is not None
    reward = PseudoReward(option, guide, variant="potential")
    model = load_prior(prior_path("point"))

    def env():
        return make_option_environment(
            base, abstraction, reward, seed=3, residual=True, observation="local"
        )

    probe = env()
    outcomes = [run_episode(model, probe) for _ in range(12)]
    failed = [k for k, o in enumerate(outcomes) if o.status != "reached_goal"]
    assert 3 <= len(failed) < 12 and failed[2] < 11, failed  # successes and failures
    stop = failed[2] + 1
    with _ready(EvaluationPool(base, abstraction, workers=1)) as pool:
        here, split = env(), env()
        alone = evaluate(model, here, 12, give_up_after=3)
        shared = pool(model, split, 12, give_up_after=3)
        assert alone.identical(summarize(outcomes[:stop], given_up=True))
        assert alone.identical(shared) and shared.given_up
        assert alone.episodes == stop and alone.failures == 3
        assert here.task.next_episode == split.task.next_episode == stop
        # Never given up: the whole evaluation.
        whole = evaluate(model, env(), 12, give_up_after=len(failed) + 1)
        assert whole.identical(summarize(outcomes)) and not whole.given_up
        assert pool(model, env(), 12, give_up_after=len(failed) + 1).identical(whole)
        assert pool.episodes_on_workers > 0
