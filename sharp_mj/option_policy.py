"""Learning option policies with Stable-Baselines3 SAC (paper Sec. 3.3, Alg. 1 line 22).

A :class:`LearningProfile` fixes the network, the update-to-data ratio, the evaluation cadence and
the stopping rule. ``paper`` is the paper's setting ([256, 256], evaluation every 10k steps,
stop at mean evaluation reward >= 500 or 150k steps). ``fast`` is tuned for a 2-core CPU
(measurements in ``docs/option_learning.md``): a [64, 64] network, frequent evaluations, a stop
at >= 90 % evaluation success, and a replay buffer seeded with noisy guide-following experience
instead of uniformly random actions. Evaluations are 20 episodes of the deterministic policy on a
separate environment whose episodes use their own seeds.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from gymnasium.wrappers import RescaleAction
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

from sharp_mj.exceptions import UnknownNameError
from sharp_mj.guide_follower import guide_follower_action
from sharp_mj.option_evaluation import Evaluation, Evaluator, evaluate
from sharp_mj.option_task import OptionTask
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.gym import SharpGymEnv

TORCH_THREADS = (
    1  # small networks: a second thread gains little and loses a lot when cores are shared
)

SETTLE_CRITIC_STEPS = 1000  # critic updates before fine-tuning a policy (see :func:`settle`)


@dataclass(frozen=True)
class LearningProfile:
    """How an option policy is learned.

    Attributes:
        name: Profile name.
        net_arch: Hidden layer sizes of actor and critics.
        batch_size: SAC minibatch size.
        learning_rate: Adam step size.
        gamma: Discount factor.
        train_freq: Environment steps between gradient phases.
        gradient_steps: Gradient updates per phase (UTD = gradient_steps / train_freq).
        warmup_steps: Steps collected before learning starts.
        warmup: ``"random"`` (uniform actions, SB3's default) or ``"guided"`` (noisy
            guide-following actions mixed with random ones).
        action: ``"direct"`` (the policy's action is the intended change, as in the paper) or
            ``"residual"`` (the policy learns a correction added to the guide follower's action).
        eval_every: Steps between evaluations.
        eval_episodes: Episodes per evaluation.
        stop_on: ``"success"`` (evaluation success rate >= ``threshold``) or ``"reward"`` (mean
            evaluation return >= ``threshold``).
        threshold: The stopping threshold.
        max_steps: Step cap.
        patience: Stop when this many evaluations in a row did not raise the best success rate
            so far (``None``: never); the best policy is kept.
        observation: ``"paper"`` (the paper's option observation) or ``"local"`` (the
            robot-frame observation of :mod:`sharp_mj.local_observation`).
        prior: Start every option from the robot's option prior (:mod:`sharp_mj.option_prior`,
            ``"local"`` observation): used as it is where its evaluation meets the criterion,
            else fine-tuned with the same stopping rule.
        prior_first: With ``prior``: the prior is evaluated before the guide follower (with
            the prior's critics), so that it is used as it is wherever it is flawless. ``False``:
            the follower first, the prior where the follower is not flawless. Either way the
            best start is used or learned from (:func:`learn_option`).
        give_up_after: Stop once this many SAC steps have not brought any evaluation to
            ``give_up_below`` success, or above the success of the policy learning started from
            (``None``: never). A solve plans around an option below its ``min_success`` (0.5)
            anyway; SAC seldom lifts one from there to the criterion within the step cap. From a
            residual start (the follower or the prior) SAC first undoes the policy and seldom gets
            back past it; on a large map those runs are most of the budget.
        give_up_below: See ``give_up_after``.
        hopeless_below: No SAC at all from a starting policy (the follower, the prior, a
            pair's successor) that evaluates below this success (``None``: always learn): in
            every measured run SAC took none of the Husky's options that started below 25 %
            even to 50 % within 4k steps (docs/option_learning.md), which a solve then plans
            around anyway.
        settle_steps: Critic updates that fit a starting policy's critics to its warm-up
            transitions before SAC goes on from it (:func:`settle`).
        confirm: An evaluation that meets the criterion after SAC steps is confirmed on
            ``eval_episodes`` more (fresh) episodes, and learning stops only where the pooled
            evaluation meets it too (else it goes on, the pooled evaluation in its history).
            SAC is evaluated every ``eval_every`` steps and stops at the first evaluation that
            passes, so that one tends to overstate the policy: on Husky S1 task 4 a pair
            fine-tuned from 85 % passed at 90 % after 2k steps and then failed in 4 of 20
            executions of the composed policy.
    """

    name: str
    net_arch: tuple[int, ...]
    batch_size: int
    learning_rate: float
    gamma: float
    train_freq: int
    gradient_steps: int
    warmup_steps: int
    warmup: Literal["random", "guided"]
    action: Literal["direct", "residual"]
    eval_every: int
    eval_episodes: int
    stop_on: Literal["success", "reward"]
    threshold: float
    max_steps: int
    patience: int | None = None
    observation: Literal["paper", "local"] = "paper"
    prior: bool = False
    prior_first: bool = True
    give_up_after: int | None = None
    give_up_below: float = 0.5
    hopeless_below: float | None = None
    settle_steps: int = SETTLE_CRITIC_STEPS
    confirm: bool = False


PROFILES: dict[str, LearningProfile] = {
    "paper": LearningProfile(
        name="paper",
        net_arch=(256, 256),
        batch_size=256,
        learning_rate=3e-4,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        warmup_steps=1000,
        warmup="random",
        action="direct",
        eval_every=10_000,
        eval_episodes=20,
        stop_on="reward",
        threshold=500.0,
        max_steps=150_000,
    ),
    "fast": LearningProfile(
        name="fast",
        net_arch=(64, 64),
        batch_size=128,
        learning_rate=3e-4,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        warmup_steps=3000,
        warmup="guided",
        action="residual",
        eval_every=2000,
        eval_episodes=20,
        stop_on="success",
        threshold=0.9,
        max_steps=30_000,
        patience=5,
        give_up_after=4000,
        hopeless_below=0.25,
        confirm=True,
    ),
}
# ``fast`` with the paper's direct actions: the comparison point for the residual policies
# (learned from nothing, so not given up early).
PROFILES["fast-direct"] = replace(
    PROFILES["fast"], name="fast-direct", action="direct", give_up_after=None, hopeless_below=None
)
# ``fast``, every option starting from the guide follower or the robot's option prior, whichever
# is better; the follower first, as it is the better start per option (docs/option_prior.md).
PROFILES["prior"] = replace(
    PROFILES["fast"], name="prior", observation="local", prior=True, prior_first=False
)
# The prior first, so that it is used as it is wherever it is flawless.
PROFILES["prior-zero-shot"] = replace(PROFILES["prior"], name="prior-zero-shot", prior_first=True)


def profile(name: str, **overrides: Any) -> LearningProfile:
    """A named profile, optionally with fields replaced."""
    if name not in PROFILES:
        raise UnknownNameError("learning profile", name, PROFILES)
    return replace(PROFILES[name], **overrides) if overrides else PROFILES[name]


@dataclass(frozen=True)
class LearningResult:
    """A learned option policy and how it was learned."""

    model: SAC
    evaluation: Evaluation
    steps: int
    wall_time_s: float
    evaluations: tuple[tuple[int, float, float], ...]  # (steps, success rate, mean return)
    stopped: Literal["criterion", "step_cap", "deadline", "no_progress", "deferred"]
    start: int = 0  # which starting model learning went on from (see ``learn_option``)


def _gym(env: SharpEnvironment) -> RescaleAction:
    return RescaleAction(SharpGymEnv(env), np.float64(-1.0), np.float64(1.0))


def _met(prof: LearningProfile, ev: Evaluation) -> bool:
    value = ev.success_rate if prof.stop_on == "success" else ev.mean_return
    return value >= prof.threshold


def _guided_warmup(
    model: SAC, gym_env: RescaleAction, env: SharpEnvironment, steps: int, rng: np.random.Generator
) -> None:
    task = env.task
    assert isinstance(task, OptionTask)
    robot = env.physics.robot
    buffer = model.replay_buffer
    assert buffer is not None
    obs, _ = gym_env.reset()
    for _ in range(steps):
        if rng.random() < 0.3:
            action = rng.uniform(-1.0, 1.0, robot.dim)
        else:
            # Follow the guide, noisily: in residual mode the task adds the follower itself.
            u = (
                np.zeros(robot.dim)
                if task.residual
                else guide_follower_action(
                    robot, task.abstraction, task.pseudo_reward, env.physics.configuration()
                )
            )
            action = np.clip(u / robot.step_bound + rng.normal(0.0, 0.2, robot.dim), -1.0, 1.0)
        next_obs, reward, terminated, truncated, info = gym_env.step(action)
        buffer.add(
            obs[None],
            next_obs[None],
            action[None],
            np.array([reward]),
            np.array([terminated]),
            [info],
        )
        obs = next_obs
        if terminated or truncated:
            obs, _ = gym_env.reset()


def learn_option(
    train_env: SharpEnvironment,
    eval_env: SharpEnvironment,
    prof: LearningProfile,
    *,
    seed: int,
    deadline: float | None = None,
    initial_model: SAC | None = None,
    alternatives: Sequence[SAC] = (),
    on_evaluation: Any = None,
    evaluator: Evaluator = evaluate,
    defer_from: float | None = None,
    start_evaluation: Evaluation | None = None,
) -> LearningResult:
    """Learn a policy for the option of ``train_env``.

    Args:
        train_env: Option environment for learning (its task is an :class:`OptionTask`).
        eval_env: Option environment for evaluations (same option, other seeds).
        prof: The learning profile.
        seed: Seed of the learning stream (network initialisation, warm-up, SAC sampling).
        deadline: ``time.monotonic()`` value at which learning stops (between two SAC steps;
            the policy is then evaluated once more).
        initial_model: Start from this model (fine-tuning) instead of a fresh one.
        alternatives: Further models to start from, evaluated in turn after ``initial_model``
            (on the same episodes) until one succeeds in every episode; the best evaluated one
            is used as it is where it meets the criterion, else learning goes on from it
            (``LearningResult.start`` says which). A start that merely meets the criterion
            does not end the search: on Husky L1 the prior passed `c191-172` at 90 % and
            failed there in the composed policy, where the follower succeeds in every episode.
        on_evaluation: Optional ``callable(steps, Evaluation)`` for progress reports.
        evaluator: Runs the evaluations (:func:`~sharp_mj.option_evaluation.evaluate`, or an
            :class:`~sharp_mj.option_evaluation.EvaluationPool`: the same result, on more cores).
        defer_from: Where the starting policy falls short of the criterion but succeeds at
            least this often, return it without SAC (``stopped="deferred"``): a solve plans
            again with its measured success first and learns it only where the new plan keeps
            it. ``None``: learn at once.
        start_evaluation: The evaluation of ``initial_model`` (without alternatives) on the
            first ``eval_env`` episodes, where it is known (a deferred option's, measured before
            its deferral): it is not evaluated again, and learning goes on as if it had been.
    """
    if start_evaluation is not None and (initial_model is None or alternatives):
        raise ValueError("start_evaluation is the evaluation of a single initial_model")
    torch.manual_seed(seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(TORCH_THREADS)
    try:
        starts = [] if initial_model is None else [initial_model, *alternatives]
        return _learn(
            train_env,
            eval_env,
            prof,
            seed,
            deadline,
            starts,
            on_evaluation,
            evaluator,
            defer_from,
            start_evaluation,
        )
    finally:
        torch.set_num_threads(threads)


def _learn(
    train_env: SharpEnvironment,
    eval_env: SharpEnvironment,
    prof: LearningProfile,
    seed: int,
    deadline: float | None,
    starts: list[SAC],
    on_evaluation: Any,
    evaluate: Evaluator,
    defer_from: float | None,
    start_evaluation: Evaluation | None,
) -> LearningResult:
    gym_env = _gym(train_env)
    start = time.monotonic()
    initial_model = None
    chosen = 0
    evaluation = None
    if starts:
        # The starting points are evaluated in turn on the same episodes until one succeeds in
        # every episode; the best of those evaluated (success, then return; the first of
        # equals) is used as it is where it meets the criterion, else learning goes on from it.
        first = eval_env.task.next_episode
        evaluations: list[Evaluation] = []
        if start_evaluation is not None:
            evaluations.append(start_evaluation)
            eval_env.task.set_next_episode(first + start_evaluation.episodes)
        for m in starts[len(evaluations) :]:
            eval_env.task.set_next_episode(first)
            evaluations.append(evaluate(m, eval_env, prof.eval_episodes))
            if evaluations[-1].success_rate >= 1.0:
                break
        chosen = max(range(len(evaluations)), key=lambda k: _Best.key(evaluations[k]))
        initial_model, evaluation = starts[chosen], evaluations[chosen]
    if initial_model is None:
        model = SAC(
            "MlpPolicy",
            gym_env,
            learning_rate=prof.learning_rate,
            buffer_size=max(prof.max_steps, 50_000),
            batch_size=prof.batch_size,
            gamma=prof.gamma,
            train_freq=prof.train_freq,
            gradient_steps=prof.gradient_steps,
            learning_starts=0 if prof.warmup == "guided" else prof.warmup_steps,
            policy_kwargs={"net_arch": list(prof.net_arch)},
            seed=seed,
            device="cpu",
            verbose=0,
        )
        if prof.action == "residual":
            zero_correction(model)
    else:
        model = initial_model
        model.set_env(gym_env)
    model.set_logger(quiet_logger())
    # A fine-tuned model, and a residual policy (which starts as the guide follower), are
    # evaluated before learning: they may meet the criterion as they are.
    if evaluation is None and prof.action == "residual":
        evaluation = evaluate(model, eval_env, prof.eval_episodes)
    met_already = evaluation is not None and _met(prof, evaluation)
    hopeless = (
        evaluation is not None
        and not met_already
        and prof.hopeless_below is not None
        and evaluation.success_rate < prof.hopeless_below
    )
    learning = not (met_already or hopeless)
    deferred = (
        learning
        and evaluation is not None
        and defer_from is not None
        and evaluation.success_rate >= defer_from
    )
    learning = learning and not deferred
    if prof.warmup == "guided" and learning:
        _guided_warmup(model, gym_env, train_env, prof.warmup_steps, np.random.default_rng(seed))
    if initial_model is not None and learning:
        settle(model, prof.batch_size, prof.settle_steps)
    history: list[tuple[int, float, float]] = []
    steps = 0
    stopped: Literal["criterion", "step_cap", "deadline", "no_progress", "deferred"] = "step_cap"
    if evaluation is not None:
        history.append((0, evaluation.success_rate, evaluation.mean_return))
        if on_evaluation is not None:
            on_evaluation(0, evaluation)
        if not learning:
            stopped = "criterion" if met_already else "deferred" if deferred else "no_progress"
            return LearningResult(
                model, evaluation, 0, time.monotonic() - start, tuple(history), stopped, chosen
            )
    best = _Best(model, evaluation)
    while steps < prof.max_steps:
        chunk = min(prof.eval_every, prof.max_steps - steps)
        before = model.num_timesteps
        model.learn(chunk, reset_num_timesteps=False, callback=_StopAt(deadline))
        steps += model.num_timesteps - before
        evaluation = evaluate(model, eval_env, prof.eval_episodes)
        if prof.confirm and _met(prof, evaluation):
            evaluation = evaluation.pooled_with(evaluate(model, eval_env, prof.eval_episodes))
        history.append((steps, evaluation.success_rate, evaluation.mean_return))
        best.offer(model, evaluation)
        if on_evaluation is not None:
            on_evaluation(steps, evaluation)
        if _met(prof, evaluation):
            stopped = "criterion"
            break
        if deadline is not None and time.monotonic() >= deadline:
            stopped = "deadline"
            break
        if prof.patience is not None and _since_best_success(history) >= prof.patience:
            stopped = "no_progress"
            break
        if prof.give_up_after is not None and steps >= prof.give_up_after:
            best_success = max(success for _, success, _ in history)
            if (
                best_success < prof.give_up_below
                or _since_best_success(history) == len(history) - 1
            ):
                stopped = "no_progress"
                break
    assert evaluation is not None
    if stopped != "criterion":
        evaluation = best.restore(model, evaluation)
    return LearningResult(
        model, evaluation, steps, time.monotonic() - start, tuple(history), stopped, chosen
    )


def quiet_logger() -> Logger:
    """An SB3 logger that writes nothing. ``SAC.learn`` without one of its own configures a
    logger that creates an empty log directory under the temporary directory on every call."""
    return Logger(folder=None, output_formats=[])


def zero_correction(model: SAC) -> SAC:
    """Zero the actor's output layer: a residual policy then is the guide follower, whatever
    the input (its critics and the rest of the actor stay). Returns ``model``."""
    with torch.no_grad():
        for parameter in model.actor.mu.parameters():
            parameter.zero_()
    return model


# Fine-tuning a policy whose critics never saw its task (a residual policy accepted before any
# SAC step, or one learned elsewhere) first fits the critics to the warm-up data with the actor
# held, and starts from a narrow exploration: the untrained critics' gradients and SAC's initial
# entropy bonus (exploration noise of the whole action range) otherwise undo the policy first.
SETTLE_LOG_STD = -1.5  # initial log standard deviation of the exploration (before the tanh)
SETTLE_ENT_COEF = 0.05  # initial entropy coefficient (SAC's automatic tuning goes on from it)


class _Held(torch.optim.Adam):
    """An optimizer that takes no step (SB3 still sets its learning rate)."""

    def step(self, closure: Any = None) -> None:  # type: ignore[override]
        return None


def settle(model: SAC, batch_size: int, steps: int = SETTLE_CRITIC_STEPS) -> None:
    """Narrow ``model``'s exploration and fit its critics to its replay buffer, actor held."""
    with torch.no_grad():
        log_std = model.actor.log_std
        if isinstance(log_std, torch.nn.Linear):
            log_std.weight.zero_()
            log_std.bias.fill_(SETTLE_LOG_STD)
        if model.log_ent_coef is not None:
            model.log_ent_coef.fill_(math.log(SETTLE_ENT_COEF))
    if steps <= 0 or model.replay_buffer is None or model.replay_buffer.size() == 0:
        return
    if not hasattr(model, "_logger"):  # set by ``learn``; training before it needs one
        model.set_logger(quiet_logger())
    actor_optimizer, ent_optimizer = model.actor.optimizer, model.ent_coef_optimizer
    model.actor.optimizer = _Held(model.actor.parameters())
    if ent_optimizer is not None and model.log_ent_coef is not None:
        model.ent_coef_optimizer = _Held([model.log_ent_coef])
    try:
        model.train(steps, batch_size)
    finally:
        model.actor.optimizer, model.ent_coef_optimizer = actor_optimizer, ent_optimizer


class _StopAt(BaseCallback):
    """Ends ``model.learn`` at a ``time.monotonic()`` deadline (never, for ``None``)."""

    def __init__(self, deadline: float | None) -> None:
        super().__init__()
        self.deadline = deadline

    def _on_step(self) -> bool:
        return self.deadline is None or time.monotonic() < self.deadline


def _since_best_success(history: list[tuple[int, float, float]]) -> int:
    """Evaluations since the first one with the highest success rate so far."""
    successes = [h[1] for h in history]
    return len(successes) - 1 - successes.index(max(successes))


class _Best:
    """The policy of the best evaluation so far (success rate, then return), as SB3's
    ``EvalCallback`` keeps a best model: a run that ends on the step cap returns it."""

    def __init__(self, model: SAC, evaluation: Evaluation | None) -> None:
        self.evaluation: Evaluation | None = None
        self.state: dict[str, torch.Tensor] = {}
        if evaluation is not None:
            self.offer(model, evaluation)

    @staticmethod
    def key(ev: Evaluation) -> tuple[float, float]:
        return (ev.success_rate, ev.mean_return)

    def offer(self, model: SAC, evaluation: Evaluation) -> None:
        if self.evaluation is None or self.key(evaluation) > self.key(self.evaluation):
            self.evaluation = evaluation
            self.state = {k: v.detach().clone() for k, v in model.policy.state_dict().items()}

    def restore(self, model: SAC, last: Evaluation) -> Evaluation:
        """Put the best policy back into ``model``; its evaluation (``last`` if it is the best)."""
        if self.evaluation is None or self.key(self.evaluation) <= self.key(last):
            return last
        model.policy.load_state_dict(self.state)
        return self.evaluation


def save_model(model: SAC, path: Path) -> Path:
    """Write the policy (actor and critics, no replay buffer) atomically to a ``.zip`` file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.zip")
    model.save(tmp)
    tmp.replace(path)
    return path


def load_model(path: Path) -> SAC:
    """Read a policy written by :func:`save_model`."""
    return SAC.load(path, device="cpu")
