"""Learning option policies with Stable-Baselines3 SAC (paper Sec. 3.3, Alg. 1 line 22).

:func:`learn_option` learns one option policy as a
:class:`~sharp_mj.learning.profile.LearningProfile` says (network, update-to-data ratio,
evaluation cadence, stopping rule). Evaluations are 20 episodes of the deterministic policy on a
separate environment whose episodes use their own seeds.
"""

from __future__ import annotations

import json
import time
import warnings
import zipfile
from collections.abc import Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from gymnasium.wrappers import RescaleAction
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

from sharp_mj.core.exceptions import ArgumentError, UnknownNameError
from sharp_mj.learning.array_sac import array_class
from sharp_mj.learning.critic_fit import actor_held, quiet_logger, settle
from sharp_mj.learning.evaluation import Evaluation, Evaluator, evaluate
from sharp_mj.learning.fused_sac import fused_class
from sharp_mj.learning.profile import LearningProfile
from sharp_mj.learning.reference_sac import ReferenceSAC
from sharp_mj.options.follower import guide_follower_action
from sharp_mj.options.kinds import kind_of
from sharp_mj.options.task import OptionTask
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.gym import SharpGymEnv

TORCH_THREADS = (
    1  # small networks: a second thread gains little and loses a lot when cores are shared
)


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


def option_gym(env: SharpEnvironment) -> RescaleAction:
    """An option environment as SAC learns in it: actions rescaled to ``[-1, 1]``."""
    return RescaleAction(SharpGymEnv(env), np.float64(-1.0), np.float64(1.0))


def _met(prof: LearningProfile, ev: Evaluation) -> bool:
    value = ev.success_rate if prof.stop_on == "success" else ev.mean_return
    return value >= prof.threshold


def _confirmed(
    prof: LearningProfile,
    model: SAC,
    eval_env: SharpEnvironment,
    evaluation: Evaluation,
    evaluate: Evaluator,
    *,
    start: bool = False,
) -> Evaluation:
    """``evaluation``, or where it passes and the profile confirms passes, the confirmation
    that decides instead (``LearningProfile.confirm_episodes``); ``start``: the evaluation of a
    starting policy, before any SAC step."""
    if not (prof.confirm and _met(prof, evaluation)):
        return evaluation
    if prof.confirm_episodes > 0:
        if start and evaluation.success_rate >= 1.0:
            return evaluation
        return evaluate(model, eval_env, prof.confirm_episodes)
    if start:
        return evaluation
    return evaluation.pooled_with(evaluate(model, eval_env, prof.eval_episodes))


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
        # A truncated episode is marked as SB3's VecEnv marks it: n-step returns stop there.
        info = {**info, "TimeLimit.truncated": bool(truncated and not terminated)}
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
            does not end the search: a flawless start is the more reliable one
            (docs/option_learning.md).
        on_evaluation: Optional ``callable(steps, Evaluation)`` for progress reports.
        evaluator: Runs the evaluations (:func:`~sharp_mj.learning.evaluation.evaluate`, or an
            :class:`~sharp_mj.learning.evaluation.EvaluationPool`: the same result, on more cores).
        defer_from: Where the starting policy falls short of the criterion but succeeds at
            least this often, return it without SAC (``stopped="deferred"``): a solve plans
            again with its measured success first and learns it only where the new plan keeps
            it. ``None``: learn at once.
        start_evaluation: The evaluation of ``initial_model`` (without alternatives) on the
            first ``eval_env`` episodes, where it is known (a deferred option's, measured before
            its deferral): it is not evaluated again, and learning goes on as if it had been.
    """
    if start_evaluation is not None and (initial_model is None or alternatives):
        raise ArgumentError("start_evaluation is the evaluation of a single initial_model")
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
    gym_env = option_gym(train_env)
    start = time.monotonic()
    initial_model = None
    chosen = 0
    evaluation = None
    if starts:
        # The starting points are evaluated in turn on the same episodes until one succeeds in
        # every episode; the best of those evaluated (success, then return; the first of
        # equals) is used as it is where it meets the criterion, else learning goes on from it.
        # A later start's evaluation gives up once its success can only end below the best one
        # so far (more failed episodes, in as many episodes): it can no longer be chosen.
        first = eval_env.task.next_episode
        evaluations: list[Evaluation] = []
        end = first
        if start_evaluation is not None:
            evaluations.append(start_evaluation)
            end = first + start_evaluation.episodes
        for m in starts[len(evaluations) :]:
            eval_env.task.set_next_episode(first)
            end = first + prof.eval_episodes
            if evaluations:
                top = max(evaluations, key=lambda e: e.success_rate)
                give_up_after = top.failures * prof.eval_episodes // top.episodes + 1
                evaluations.append(
                    evaluate(m, eval_env, prof.eval_episodes, give_up_after=give_up_after)
                )
            else:
                evaluations.append(evaluate(m, eval_env, prof.eval_episodes))
            if evaluations[-1].success_rate >= 1.0:
                break
        # Later evaluations run on the episodes after the starts' (whichever gave up).
        eval_env.task.set_next_episode(end)
        candidates = [k for k, e in enumerate(evaluations) if not e.given_up]
        chosen = max(candidates, key=lambda k: _Best.key(evaluations[k]))
        initial_model, evaluation = starts[chosen], evaluations[chosen]
    if initial_model is None:
        extra: dict[str, Any] = {"anchor": prof.anchor} if prof.reference else {}
        policy_kwargs: dict[str, Any] = {"net_arch": list(prof.net_arch)}
        if prof.critic_layer_norm:
            policy_kwargs["critic_layer_norm"] = True
        if prof.n_critics != 2:
            policy_kwargs["n_critics"] = prof.n_critics
        model = sac_class(reference=prof.reference, update=prof.update)(
            "MlpPolicy",
            gym_env,
            learning_rate=prof.learning_rate,
            buffer_size=max(prof.max_steps, 50_000),
            batch_size=prof.batch_size,
            gamma=prof.gamma,
            train_freq=prof.train_freq,
            gradient_steps=prof.gradient_steps,
            learning_starts=0 if prof.warmup == "guided" else prof.warmup_steps,
            policy_kwargs=policy_kwargs,
            n_steps=prof.n_steps,
            seed=seed,
            device="cpu",
            verbose=0,
            **extra,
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
    if evaluation is not None:
        evaluation = _confirmed(prof, model, eval_env, evaluation, evaluate, start=True)
    met_already = evaluation is not None and _met(prof, evaluation)
    hopeless_below = prof.hopeless_below if kind_of(train_env.physics.robot).hopeless_bar else None
    hopeless = (
        evaluation is not None
        and not met_already
        and hopeless_below is not None
        and evaluation.success_rate < hopeless_below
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
    if learning and (initial_model is not None or prof.critic_burn_in > 0):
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
        burning_in = steps < prof.critic_burn_in
        if burning_in:
            chunk = min(chunk, prof.critic_burn_in - steps)
        before = model.num_timesteps
        with actor_held(model) if burning_in else nullcontext():
            model.learn(chunk, reset_num_timesteps=False, callback=_StopAt(deadline))
        steps += model.num_timesteps - before
        evaluation = _confirmed(
            prof, model, eval_env, evaluate(model, eval_env, prof.eval_episodes), evaluate
        )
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
        if stopped != "deadline":
            # The best of several evaluations overstates the policy it picks (each one a sample
            # of a few episodes); what is reported is measured again, on later episodes.
            evaluation = evaluate(model, eval_env, prof.eval_episodes)
    return LearningResult(
        model, evaluation, steps, time.monotonic() - start, tuple(history), stopped, chosen
    )


def zero_correction(model: SAC) -> SAC:
    """Zero the actor's output layer: a residual policy then is the guide follower, whatever
    the input (its critics and the rest of the actor stay). Returns ``model``."""
    with torch.no_grad():
        for parameter in model.actor.mu.parameters():
            parameter.zero_()
    return model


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


def sac_class(*, reference: bool, update: str) -> type[SAC]:
    """The SAC class of a profile: with or without the reference policy, SB3's update or the
    fused one."""
    if update == "fused":
        return fused_class(reference)
    if update == "array":
        return array_class(reference)
    if update != "sb3":
        raise UnknownNameError("SAC update", update, ("sb3", "fused", "array"))
    return ReferenceSAC if reference else SAC


def load_model(path: Path) -> SAC:
    """Read a policy written by :func:`save_model`, as the class it was saved from (its
    ``reference`` and ``update`` attributes, in the zip's ``data`` record)."""
    data = _saved_data(path)
    update = data.get("update", "sb3")
    cls = sac_class(reference="reference" in data, update=update if isinstance(update, str) else "")
    with warnings.catch_warnings():
        # SB3 warns that n_steps is ignored for the saved NStepReplayBuffer class, but the saved
        # replay_buffer_kwargs carry n_steps and gamma: the loaded buffer is n-step as saved.
        warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored", category=UserWarning)
        return cls.load(path, device="cpu")


def _saved_data(path: Path) -> dict[str, Any]:
    """The zip's ``data`` record of a model saved at ``path`` (empty where it cannot be read:
    ``SAC.load`` then reports what is wrong with the file)."""
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}
    return data if isinstance(data, dict) else {}
