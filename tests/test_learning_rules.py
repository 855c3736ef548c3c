"""How an option policy is learned from its starts: a flawless start used as it is, a pass
after SAC confirmed, SAC that waits for a new plan, and learning that gives up."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from gymnasium.wrappers import RescaleAction
from stable_baselines3 import SAC

from sharp_mj import tasks
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.maps import save_map
from sharp_mj.learning.policy import Evaluation, evaluate, learn_option
from sharp_mj.learning.profile import PROFILES, profile
from sharp_mj.options.endpoints import Option, Region
from sharp_mj.options.guide import Guide
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import OptionTask, make_option_environment
from sharp_mj.tasks.gym import SharpGymEnv
from tests.planner_maps import three_room_abstraction, three_room_map


def _probe(tmp_path: Path):  # type: ignore[no-untyped-def]
    """A point robot's option between two rooms of the three-room map, its training and
    evaluation environments, and ``model(bias)``: a small residual SAC policy whose correction
    is ``bias`` everywhere (-3: a full step against x, which stops the follower; 0: the
    follower)."""
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    abstraction = three_room_abstraction()
    env = tasks.load(
        "point", path, task_kwargs={"start": (1.5, 1.5), "goal": (6.5, 2.5), "noise": 0.0}
    )
    option = Option(
        "probe", "centroid", (0, 1), Region((1.5, 1.5), 0.5, (0,)), Region((6.0, 2.0), 0.5, (1,)),
        (0, 1),
    )  # fmt: skip
    reward = PseudoReward(option, Guide("probe", np.array([[1.5, 1.5], [6.0, 2.0]]), 0.1, 0.0))
    train, evaluation = (
        make_option_environment(env, abstraction, reward, seed=s, residual=True) for s in (1, 2)
    )

    def model(bias: float) -> SAC:
        m = SAC("MlpPolicy", RescaleAction(SharpGymEnv(train), np.float64(-1.0), np.float64(1.0)),
                policy_kwargs={"net_arch": [16, 16]}, buffer_size=5000, seed=0, device="cpu")  # fmt: skip
        with torch.no_grad():
            m.actor.mu.weight.zero_()
            m.actor.mu.bias.fill_(bias)
        return m

    return env, abstraction, reward, train, evaluation, model


def test_learning_starts_from_a_flawless_start_else_the_best_one(tmp_path: Path) -> None:
    env, abstraction, reward, train, evaluation, model = _probe(tmp_path)

    # A correction of a full step against x stops the follower; a zero correction is the follower.
    stuck, follower = model(-3.0), model(0.0)
    learned = learn_option(
        train, evaluation, profile("fast"), seed=0, initial_model=stuck, alternatives=(follower,)
    )
    assert learned.start == 1 and learned.steps == 0 and learned.model is follower
    assert learned.evaluation.success_rate >= 0.9
    probe = make_option_environment(env, abstraction, reward, seed=3, residual=True)
    assert evaluate(stuck, probe, 3).success_rate == 0.0

    # A start that succeeds in every episode is used as it is: the ones after it are not
    # evaluated.
    class NeverEvaluated:
        def predict(self, *args: object, **kwargs: object) -> None:
            raise AssertionError("evaluated a start after one that succeeded in every episode")

    first = learn_option(
        train, evaluation, profile("fast"), seed=0, initial_model=follower,
        alternatives=(NeverEvaluated(),),  # type: ignore[arg-type]
    )  # fmt: skip
    assert first.start == 0 and first.steps == 0 and first.model is follower
    assert first.evaluation.success_rate == 1.0

    # One that merely meets the criterion (19 of 20) does not end the search: the better
    # alternative is used.
    class FirstEpisodeStuck:
        """The follower, except that it stands still for the whole first episode."""

        def __init__(self, limit: int) -> None:
            self.calls, self.limit = 0, limit

        def predict(self, obs: Any, **kwargs: Any) -> Any:
            self.calls += 1
            return (stuck if self.calls <= self.limit else follower).predict(obs, **kwargs)

    task = evaluation.task
    assert isinstance(task, OptionTask)
    almost = FirstEpisodeStuck(task.step_limit())
    better = learn_option(
        train, evaluation, profile("fast"), seed=0, initial_model=almost,  # type: ignore[arg-type]
        alternatives=(follower,),
    )  # fmt: skip
    assert better.start == 1 and better.steps == 0 and better.model is follower
    assert better.evaluation.success_rate == 1.0
    assert almost.calls > task.step_limit()  # it was evaluated, past its first episode

    # A later start gives up once it can no longer do better than the best so far: after 19
    # of 20, the stuck start stops at its second failed episode; later evaluations go on after
    # the starts' 20 episodes.
    class Counted:
        def __init__(self, policy: Any) -> None:
            self.policy, self.calls = policy, 0

        def predict(self, obs: Any, **kwargs: Any) -> Any:
            self.calls += 1
            return self.policy.predict(obs, **kwargs)

    class Almost(FirstEpisodeStuck):
        """As above, and otherwise the follower's model (kept, it is used as it is)."""

        def __getattr__(self, name: str) -> Any:
            return getattr(follower, name)

    late = Counted(stuck)
    before = task.next_episode
    kept = learn_option(
        train, evaluation, profile("fast"), seed=0,
        initial_model=Almost(task.step_limit()),  # type: ignore[arg-type]
        alternatives=(late,),  # type: ignore[arg-type]
    )  # fmt: skip
    assert kept.start == 0 and kept.steps == 0 and kept.evaluation.success_rate == 0.95
    assert late.calls == 2 * task.step_limit()
    assert task.next_episode == before + 20


class Scripted:
    """Real evaluations whose success rates follow a script; ``episodes``: where each began,
    ``counts``: how many episodes each ran."""

    def __init__(self, rates: list[float]) -> None:
        self.rates, self.episodes, self.counts = list(rates), [], []

    def __call__(self, m: Any, env: Any, episodes: int) -> Evaluation:
        self.episodes.append(env.task.next_episode)
        self.counts.append(episodes)
        real = evaluate(m, env, episodes)
        return replace(real, success_rate=self.rates.pop(0))


def test_a_pass_after_sac_steps_is_confirmed_on_fresh_episodes(tmp_path: Path) -> None:
    _, _, _, train, evaluation, model = _probe(tmp_path)
    small = dict(
        eval_episodes=2, eval_every=100, max_steps=300, warmup_steps=50, settle_steps=100,
        hopeless_below=None, give_up_after=None,
    )  # fmt: skip
    scripted = Scripted([0.0, 1.0, 0.5, 1.0, 1.0])
    confirmed = learn_option(
        train, evaluation, profile("fast", **small), seed=0, initial_model=model(-3.0),
        evaluator=scripted,
    )  # fmt: skip
    assert [(s, r) for s, r, _ in confirmed.evaluations] == [(0, 0.0), (100, 0.75), (200, 1.0)]
    assert confirmed.stopped == "criterion" and confirmed.steps == 200
    assert confirmed.evaluation.episodes == 4 and not scripted.rates
    first, *later = scripted.episodes
    assert later == sorted(set(later)) and later[0] > first  # each on episodes not run before

    unconfirmed = learn_option(
        train, evaluation, profile("fast", confirm=False, **small), seed=0,
        initial_model=model(-3.0), evaluator=Scripted([0.0, 1.0]),
    )  # fmt: skip
    assert unconfirmed.steps == 100 and unconfirmed.evaluation.episodes == 2


def test_confirmed_on_fresh_episodes_alone_a_start_too_unless_it_is_flawless(
    tmp_path: Path,
) -> None:
    _, _, _, train, evaluation, model = _probe(tmp_path)
    small = dict(
        eval_episodes=2, eval_every=100, max_steps=100, warmup_steps=50, settle_steps=100,
        hopeless_below=None, give_up_after=None, confirm_episodes=4,
    )  # fmt: skip
    prof = profile("fast", **small)

    # A start that passes without being flawless stands by its confirmation alone.
    scripted = Scripted([0.95, 1.0])
    kept = learn_option(
        train, evaluation, prof, seed=0, initial_model=model(0.0), evaluator=scripted
    )
    assert kept.steps == 0 and kept.stopped == "criterion"
    assert scripted.counts == [2, 4] and kept.evaluation.episodes == 4
    assert scripted.episodes[1] == scripted.episodes[0] + 2  # on episodes after its own

    # Where the confirmation falls short, SAC goes on from the confirmed figure, and a pass
    # after SAC steps is decided by its confirmation too (the passing evaluation left out).
    scripted = Scripted([0.95, 0.75, 1.0, 0.75, 0.5])
    learned = learn_option(
        train, evaluation, prof, seed=0, initial_model=model(0.0), evaluator=scripted
    )
    assert scripted.counts == [2, 4, 2, 4, 2] and not scripted.rates
    assert [(s, r) for s, r, _ in learned.evaluations] == [(0, 0.75), (100, 0.75)]
    assert learned.stopped == "step_cap" and learned.evaluation.success_rate == 0.5

    # A flawless start is used as it is.
    scripted = Scripted([1.0])
    flawless = learn_option(
        train, evaluation, prof, seed=0, initial_model=model(0.0), evaluator=scripted
    )
    assert flawless.steps == 0 and scripted.counts == [2]


def test_learning_from_a_start_below_the_criterion_can_wait_for_a_new_plan(
    tmp_path: Path,
) -> None:
    _, _, _, train, evaluation, model = _probe(tmp_path)
    unreachable = profile("fast", threshold=1.01, eval_episodes=4)
    follower = model(0.0)
    deferred = learn_option(
        train, evaluation, unreachable, seed=0, initial_model=follower, defer_from=0.5
    )
    assert deferred.stopped == "deferred" and deferred.steps == 0 and deferred.model is follower
    assert deferred.evaluation.success_rate == 1.0
    assert follower.replay_buffer is not None and follower.replay_buffer.size() == 0  # no warm-up
    # Below ``defer_from`` it is not deferred (hopeless here: no SAC either).
    stuck = learn_option(
        train, evaluation, unreachable, seed=0, initial_model=model(-3.0), defer_from=0.5
    )
    assert stuck.stopped == "no_progress" and stuck.evaluation.success_rate == 0.0


def _counted_evaluation(episodes: list[int], m: Any, env: Any, n: int) -> Evaluation:
    """:func:`evaluate`, noting in ``episodes`` the first episode of each evaluation."""
    episodes.append(env.task.next_episode)
    return evaluate(m, env, n)


def test_sac_after_a_deferral_goes_on_from_the_evaluation_made_before_it(tmp_path: Path) -> None:
    env, abstraction, reward, _, _, model = _probe(tmp_path)
    prof = profile(
        "fast", threshold=1.01, eval_episodes=2, eval_every=100, max_steps=200, warmup_steps=50,
        settle_steps=50, hopeless_below=None, give_up_after=None,
    )  # fmt: skip

    def fresh() -> tuple[Any, Any]:
        train, evaluation = (
            make_option_environment(env, abstraction, reward, seed=s, residual=True) for s in (1, 2)
        )
        return train, evaluation

    deferred = learn_option(*fresh(), prof, seed=0, initial_model=model(0.0), defer_from=0.5)
    assert deferred.stopped == "deferred"
    runs = []
    for known in (None, deferred.evaluation):
        episodes: list[int] = []
        counted = partial(_counted_evaluation, episodes)
        learned = learn_option(
            *fresh(), prof, seed=0, initial_model=model(0.0), evaluator=counted,
            start_evaluation=known,
        )  # fmt: skip
        runs.append((learned, episodes))
    (again, evaluated), (given, skipped) = runs
    # The same learning, the start's evaluation (episodes 0 and 1) left out.
    assert evaluated[0] == 0 and skipped == evaluated[1:] and skipped[0] == prof.eval_episodes
    assert given.steps == again.steps == 200
    assert given.evaluations == again.evaluations
    assert given.evaluation.identical(again.evaluation)
    tuned = again.model.policy.state_dict()
    assert all(torch.equal(v, tuned[k]) for k, v in given.model.policy.state_dict().items())
    with pytest.raises(ValueError, match="single"):
        learn_option(
            *fresh(), prof, seed=0, initial_model=model(0.0), alternatives=(model(0.0),),
            start_evaluation=deferred.evaluation,
        )  # fmt: skip


def test_learning_gives_up_on_an_option_that_stays_below_the_bar(tmp_path: Path) -> None:
    _, _, _, train, evaluation, model = _probe(tmp_path)

    small = dict(
        eval_episodes=2, eval_every=100, max_steps=300, warmup_steps=50, threshold=1.01,
        hopeless_below=None, settle_steps=100,
    )  # fmt: skip
    given_up = learn_option(
        train, evaluation, profile("fast", give_up_after=100, **small), seed=0,
        initial_model=model(-3.0),
    )  # fmt: skip
    assert given_up.stopped == "no_progress" and given_up.steps == 100
    assert max(success for _, success, _ in given_up.evaluations) < 0.5
    kept_on = learn_option(
        train, evaluation, profile("fast", give_up_after=None, **small), seed=0,
        initial_model=model(-3.0),
    )  # fmt: skip
    assert kept_on.steps == 300


def test_no_sac_runs_from_a_start_below_the_hopeless_bar(tmp_path: Path) -> None:
    _, _, _, train, evaluation, model = _probe(tmp_path)

    # The stuck start evaluates at 0 %: below the fast profile's 25 % no SAC step runs (nor
    # the warm-up); without the bar SAC starts from it.
    small = dict(
        eval_episodes=2, eval_every=100, max_steps=100, warmup_steps=50, threshold=1.01,
        settle_steps=100,
    )  # fmt: skip
    assert profile("fast").hopeless_below == 0.25
    hopeless = learn_option(train, evaluation, profile("fast", **small), seed=0,
                            initial_model=model(-3.0))  # fmt: skip
    assert hopeless.stopped == "no_progress" and hopeless.steps == 0
    assert hopeless.evaluations == ((0, 0.0, hopeless.evaluation.mean_return),)
    tried = learn_option(train, evaluation, profile("fast", hopeless_below=None, **small), seed=0,
                         initial_model=model(-3.0))  # fmt: skip
    assert tried.steps == 100
    # A start at the bar or above is learned from: the follower passes 100 %, but not 1.01.
    above = learn_option(train, evaluation, profile("fast", hopeless_below=1.0, **small), seed=0,
                         initial_model=model(0.0))  # fmt: skip
    assert above.steps == 100


def test_learning_gives_up_when_sac_does_not_improve_on_its_start(tmp_path: Path) -> None:
    _, _, _, train, evaluation, model = _probe(tmp_path)

    # The follower reaches the set in every noiseless episode: no evaluation can beat it, and
    # with the bar out of reach (threshold above 1) learning stops at the give-up step.
    small = dict(
        eval_episodes=2, eval_every=100, max_steps=300, warmup_steps=50, threshold=1.01,
        settle_steps=100,
    )  # fmt: skip
    prof = profile("fast", give_up_after=100, give_up_below=0.0, **small)
    given_up = learn_option(train, evaluation, prof, seed=0, initial_model=model(0.0))
    assert given_up.evaluations[0][1] == 1.0
    assert given_up.stopped == "no_progress" and given_up.steps == 100
    assert given_up.evaluation.success_rate == 1.0  # the start, kept


@pytest.mark.parametrize("name", ["fast", "fast-nstep", "fast-ln-burn-in"])
def test_a_critic_burn_in_moves_the_critics_alone_before_the_actor(
    tmp_path: Path, name: str
) -> None:
    _, _, _, train, evaluation, _ = _probe(tmp_path)

    def parameters(module: torch.nn.Module) -> list[torch.Tensor]:
        return [p.detach().clone() for p in module.parameters()]

    seen: dict[int, tuple[list[torch.Tensor], list[torch.Tensor], float]] = {}

    def recording(m: Any, env: Any, episodes: int, **kwargs: Any) -> Evaluation:
        actor = [p for n, p in m.actor.named_parameters() if not n.startswith("log_std")]
        entropy = float(m.log_ent_coef.exp()) if m.log_ent_coef is not None else math.nan
        seen.setdefault(  # the first at a step count: the last one re-evaluates the best
            int(m.num_timesteps),
            ([p.detach().clone() for p in actor], parameters(m.critic), entropy),
        )
        return evaluate(m, env, episodes, **kwargs)

    small = dict(
        eval_episodes=2, eval_every=100, max_steps=200, warmup_steps=50, threshold=1.01,
        settle_steps=20, hopeless_below=None, give_up_after=None, patience=None,
        critic_burn_in=100,
    )  # fmt: skip
    learned = learn_option(train, evaluation, profile(name, **small), seed=0, evaluator=recording)
    assert learned.steps == 200 and sorted(seen) == [0, 100, 200]
    (actor0, critic0, _), (actor1, critic1, entropy1), (actor2, _, _) = (
        seen[k] for k in (0, 100, 200)
    )
    # The burn-in (settling included) changed the critics and held the actor, whose residual
    # is still the follower's zero correction, and the narrowed entropy coefficient.
    assert any(not torch.equal(a, b) for a, b in zip(critic0, critic1, strict=True))
    assert all(torch.equal(a, b) for a, b in zip(actor0, actor1, strict=True))
    assert entropy1 == pytest.approx(0.05)
    # After it SAC's own updates move the actor.
    assert any(not torch.equal(a, b) for a, b in zip(actor1, actor2, strict=True))


def test_a_negative_critic_burn_in_is_refused() -> None:
    with pytest.raises(ArgumentError, match="critic_burn_in"):
        profile("fast", critic_burn_in=-1)


def test_a_profile_learns_with_as_many_critics_as_it_names(tmp_path: Path) -> None:
    _, _, _, train, evaluation, _ = _probe(tmp_path)
    small = dict(
        eval_episodes=2, eval_every=100, max_steps=100, warmup_steps=50, threshold=1.01,
        hopeless_below=None, give_up_after=None, n_critics=5,
    )  # fmt: skip
    learned = learn_option(train, evaluation, profile("fast-nstep", **small), seed=0)
    assert learned.steps == 100
    obs = torch.zeros((3, train.observation_spec()["observation"].shape[0]))
    values = learned.model.critic(obs, torch.zeros((3, train.action_spec().shape[0])))
    assert len(values) == 5 and all(v.shape == (3, 1) for v in values)
    with pytest.raises(ArgumentError, match="n_critics"):
        profile("fast", n_critics=0)


@pytest.mark.parametrize(
    ("robot", "expected"),
    [("husky", "fast-nstep"), ("limo", "fast-nstep-confirmed"), ("point", "fast-nstep"),
     ("fetch", "fast")],
)  # fmt: skip
def test_each_robot_has_a_default_profile(robot: str, expected: str) -> None:
    from sharp_mj.options.kinds import default_profile
    from sharp_mj.robots_xml import get_robot

    assert default_profile(get_robot(robot)) == expected
    assert expected in PROFILES


def test_a_solve_learns_with_the_robot_s_profile_unless_told() -> None:
    from sharp_mj import tasks
    from sharp_mj.planning.settings import SolveSettings
    from sharp_mj.planning.solver import Solver

    env = tasks.load("limo", "s1", task_kwargs={"task_id": 0, "seed": 0})
    assert Solver(env, SolveSettings()).settings.profile == "fast-nstep-confirmed"
    assert Solver(env, SolveSettings(profile="fast")).settings.profile == "fast"
