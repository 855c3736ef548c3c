"""The option prior: one SAC policy (and its critics) per robot, learned over many options.

SHARP learns every option from scratch, which dominates its time to policy on a CPU. The
prior is learned once per robot, like the critical-region predictor, on options of generated
floor plans (:mod:`sharp_mj.environments.floorgen`, seeds apart from every test map; an arm: generated scenes
of :mod:`sharp_mj.environments.scenegen`, a training set apart from the workspace predictor's): their
abstraction (shipped predictor, RBVD or workspace cells), centroid options, guides, and option
tasks with the real robot and control noise. It acts on the robot-frame observation of
:mod:`sharp_mj.options.local_observation` (an arm: the shoulder frame of :mod:`sharp_mj.options.arm_observation`), as
a residual correction of the guide follower (so it starts as the follower), and each training
episode draws one option from the pool. A new option then starts from the prior (see
:class:`~sharp_mj.planning.refinement.OptionRefiner`): used as it is where its evaluation already
meets the success threshold (zero-shot), otherwise fine-tuned.

:func:`train_option_prior` writes the best prior by success on the held-out maps' options and a
JSON card beside it; a checkpoint after every evaluation lets the same command resume.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import SAC

from sharp_mj.core.exceptions import SharpError, UnknownNameError
from sharp_mj.core.seeding import derive_seed
from sharp_mj.environments.scenegen import training_seeds
from sharp_mj.learning.policy import (
    TORCH_THREADS,
    evaluate,
    load_model,
    quiet_logger,
    save_model,
    settle,
    zero_correction,
)
from sharp_mj.learning.pool import (
    PRIOR_DRIFT_PENALTY,
    PRIOR_REWARD,
    PRIOR_TERMINATION_REWARD,
    Follower,
    OptionMixture,
    OptionSpec,
    evaluate_on,
    option_pool,
)
from sharp_mj.robots_xml import get_robot

WEIGHTS_DIR = Path(str(resources.files("sharp_mj").joinpath("weights")))
PRIOR_ROBOTS = ("point", "husky", "limo", "fetch")
# The generated scenes of an arm's prior: training set 7 of :func:`sharp_mj.environments.scenegen.training_seeds`
# (the workspace predictor is trained on set 0).
PRIOR_SCENE_SET = 7


def prior_path(robot: str) -> Path:
    """The shipped option prior of ``robot``."""
    if robot not in PRIOR_ROBOTS:
        raise UnknownNameError("robot with an option prior", robot, PRIOR_ROBOTS)
    return WEIGHTS_DIR / f"option_prior_{robot}.zip"


class PriorError(SharpError):
    """An option prior is missing or does not fit the robot."""


def load_prior(path: Path) -> SAC:
    """Read a prior, with a clear error when the file is missing or damaged."""
    if not path.is_file():
        raise PriorError(f"{path}: no option prior there (train one with sharp train-option-prior)")
    try:
        return load_model(path)
    except Exception as exc:  # SB3 raises zipfile, pickle or torch errors
        raise PriorError(f"{path}: not a readable option prior ({exc})") from exc


@dataclass(frozen=True)
class PriorSettings:
    """How a prior is trained.

    Attributes:
        robot: The robot.
        train_maps: Generated floor plans whose options are trained on.
        held_out_maps: Further plans whose options only evaluate the prior.
        steps: SAC steps (one gradient update per step).
        net_arch: Hidden layers of actor and critics.
        batch_size: SAC minibatch size.
        learning_rate: Adam step size of the critics (and of the entropy coefficient).
        actor_lr_scale: The actor's step size relative to ``learning_rate``: critics fitted to
            many options at once are noisy, and a full-size actor step on them first undoes
            the follower.
        warmup_steps: Steps of noisy follower corrections before the first update.
        settle_steps: Critic updates on the warm-up data, actor held, before SAC proper (the
            untrained critics would otherwise first undo the follower).
        eval_every: Steps between evaluations.
        eval_options: Held-out options per evaluation (the same ones every time).
        eval_episodes: Noisy episodes per held-out option.
        hard_share: Share of training episodes drawn from the options the guide follower
            alone fails (below 90 % in ``follower_episodes`` noisy episodes); a uniform draw
            spends most episodes on options the follower already handles.
        follower_episodes: Episodes per training option that measure the follower.
        termination_reward: ``r_t`` of the training options' pseudo-reward.
        drift_penalty: ``r_p`` (drifts and collisions). The paper's 1000 and -100 put every
            value near ``1000 gamma^T``, with ``T`` the steps still to go, which differs between
            options far more than a correction changes it.
        reward: Pseudo-reward variant of the training options. ``"potential"`` pays the
            progress along the guide, the same for a long option as for a short one; the
            paper's reward grows with the distance still to go, so its values differ from
            option to option far more than the observation tells them apart.
        seed: Root seed (maps, guides, episodes, learning).
    """

    robot: str
    train_maps: int = 6
    held_out_maps: int = 2
    steps: int = 100_000
    net_arch: tuple[int, ...] = (128, 128)
    batch_size: int = 256
    learning_rate: float = 3e-4
    actor_lr_scale: float = 0.03
    warmup_steps: int = 5_000
    settle_steps: int = 5_000
    eval_every: int = 10_000
    eval_options: int = 24
    eval_episodes: int = 5
    hard_share: float = 0.5
    follower_episodes: int = 3
    reward: str = PRIOR_REWARD
    termination_reward: float = PRIOR_TERMINATION_REWARD
    drift_penalty: float = PRIOR_DRIFT_PENALTY
    seed: int = 0


def _hard_weights(specs: Sequence[OptionSpec], settings: PriorSettings, cache: Path) -> list[float]:
    """Sampling weights that give the options the follower fails ``hard_share`` of the draws
    (the follower's success per option is kept in ``cache``)."""
    known: dict[str, float] = json.loads(cache.read_text()) if cache.is_file() else {}
    for k, spec in enumerate(specs):
        key = f"{spec.map_name}/{spec.option_id}"
        if key not in known:
            env = spec.make(derive_seed(settings.seed, f"follower:{k}"))
            follower = Follower(env.physics.robot.dim)
            known[key] = evaluate(follower, env, settings.follower_episodes).success_rate
    _write_json(cache, known)
    hard = np.array([known[f"{s.map_name}/{s.option_id}"] < 0.9 for s in specs])
    if not hard.any() or hard.all():
        return [1.0] * len(specs)
    share = settings.hard_share
    return [share / hard.sum() if h else (1 - share) / (~hard).sum() for h in hard]


class _PriorSAC(SAC):
    """SAC whose actor steps ``actor_lr_scale`` times the critics' step size."""

    actor_lr_scale = 1.0

    def _update_learning_rate(self, optimizers: Any) -> None:
        super()._update_learning_rate(optimizers)
        for group in self.actor.optimizer.param_groups:
            group["lr"] *= self.actor_lr_scale


def train_option_prior(
    settings: PriorSettings,
    *,
    out: Path,
    data_dir: Path,
    progress: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Train a prior, write it to ``out`` (and ``out`` with ``.json``), return the card data."""
    torch.set_num_threads(TORCH_THREADS)
    torch.manual_seed(settings.seed)
    start = time.monotonic()
    map_seeds, prefix = _map_seeds(settings)
    train, held_out_all = (
        option_pool(
            settings.robot,
            seeds,
            data_dir=data_dir,
            reward=settings.reward,
            r_t=settings.termination_reward,
            r_p=settings.drift_penalty,
            progress=progress,
        )
        for seeds in (map_seeds[: settings.train_maps], map_seeds[settings.train_maps :])
    )
    rng = np.random.default_rng(derive_seed(settings.seed, "held-out"))
    pick = rng.permutation(len(held_out_all))[: settings.eval_options]
    held_out = [held_out_all[k] for k in sorted(pick)]
    weights = _hard_weights(train, settings, data_dir / f"follower_{settings.robot}.json")
    data_time = time.monotonic() - start
    progress(f"{len(train)} training options, {len(held_out)} held-out options ({data_time:.0f} s)")
    env = OptionMixture(train, seed=derive_seed(settings.seed, "episodes"), weights=weights)
    dim = env.dim
    checkpoint = data_dir / f"checkpoint_{settings.robot}.zip"
    state_file = checkpoint.with_suffix(".json")
    history: list[dict[str, Any]] = []
    done = 0
    if checkpoint.is_file() and state_file.is_file():
        state = json.loads(state_file.read_text())
        if _same_run(state.get("settings"), settings):
            model = _PriorSAC.load(checkpoint, env=env, device="cpu")
            model.actor_lr_scale = settings.actor_lr_scale
            history, done = state["history"], int(state["steps"])
            start -= history[-1]["time_s"] - (time.monotonic() - start)  # times run on
            progress(f"resuming from {checkpoint} at {done} steps")
    if done == 0:
        model = _PriorSAC(
            "MlpPolicy",
            env,
            learning_rate=settings.learning_rate,
            buffer_size=max(settings.steps, 50_000),
            batch_size=settings.batch_size,
            learning_starts=0,
            policy_kwargs={"net_arch": list(settings.net_arch)},
            seed=settings.seed,
            device="cpu",
            verbose=0,
        )
        model.actor_lr_scale = settings.actor_lr_scale
        zero_correction(model)  # the prior starts as the guide follower
        follower = evaluate_on(Follower(dim), held_out, settings.eval_episodes, settings.seed)
        history.append({"steps": 0, "time_s": time.monotonic() - start, **follower})
        progress(f"guide follower alone: held-out success {follower['success_rate']:.0%}")
    model.set_logger(quiet_logger())
    _warm_up(model, env, settings.warmup_steps, np.random.default_rng(settings.seed + done))
    settle(model, settings.batch_size, settings.settle_steps)
    trained = [h for h in history if h["steps"] > 0]
    best = max(trained, key=lambda h: h["success_rate"]) if trained else None
    while done < settings.steps:
        chunk = min(settings.eval_every, settings.steps - done)
        model.learn(chunk, reset_num_timesteps=False)
        done += chunk
        ev = evaluate_on(model, held_out, settings.eval_episodes, settings.seed)
        history.append({"steps": done, "time_s": time.monotonic() - start, **ev})
        progress(
            f"{done} steps: held-out success {ev['success_rate']:.0%}, options at >= 90 % "
            f"{ev['options_at_90']:.0%} ({time.monotonic() - start:.0f} s)"
        )
        if best is None or ev["success_rate"] > best["success_rate"]:
            best = history[-1]
            save_model(model, out)
        save_model(model, checkpoint)
        _write_json(
            state_file, {"settings": _jsonable(settings), "steps": done, "history": history}
        )
    assert best is not None  # settings.steps >= 1: at least one evaluation after training
    card = {
        "robot": settings.robot,
        "settings": _jsonable(settings),
        "observation": "local",
        "action": "residual",
        "train_maps": [f"{prefix}_{s}" for s in map_seeds[: settings.train_maps]],
        "held_out_maps": [f"{prefix}_{s}" for s in map_seeds[settings.train_maps :]],
        "train_options": len(train),
        "train_options_follower_fails": int(sum(w > min(weights) for w in weights)),
        "held_out_options": len(held_out),
        "data_time_s": data_time,
        "time_s": time.monotonic() - start,
        "best_steps": best["steps"],
        "follower": {k: history[0][k] for k in ("success_rate", "options_at_90")},
        "best": {k: best[k] for k in ("success_rate", "options_at_90")},
        "history": [
            {k: h[k] for k in ("steps", "time_s", "success_rate", "options_at_90")} for h in history
        ],
    }
    _write_json(out.with_suffix(".json"), card)
    return card


def _map_seeds(settings: PriorSettings) -> tuple[list[int], str]:
    """Seeds of the training and held-out maps (floor plans, or an arm's scenes), and the prefix
    of their names."""
    n = settings.train_maps + settings.held_out_maps
    if get_robot(settings.robot).kind == "arm":
        return training_seeds(n, seed=PRIOR_SCENE_SET + settings.seed), "scene"
    maps = np.random.SeedSequence([settings.seed, 7]).generate_state(n)
    return [int(s) for s in maps], "prior"


def _warm_up(model: SAC, env: OptionMixture, steps: int, rng: np.random.Generator) -> None:
    """Fill the replay buffer with noisy corrections of the follower (30 % uniform actions)."""
    buffer = model.replay_buffer
    assert buffer is not None
    dim = env.dim
    obs, _ = env.reset()
    for _ in range(steps):
        if rng.random() < 0.3:
            action = rng.uniform(-1.0, 1.0, dim)
        else:
            action = np.clip(rng.normal(0.0, 0.2, dim), -1.0, 1.0)
        next_obs, reward, terminated, truncated, info = env.step(action)
        buffer.add(obs[None], next_obs[None], action[None], np.array([reward]),
                   np.array([terminated]), [info])  # fmt: skip
        obs = next_obs
        if terminated or truncated:
            obs, _ = env.reset()


def _same_run(saved: Any, settings: PriorSettings) -> bool:
    """Whether a checkpoint's settings are ``settings`` but for the step count (a run may be
    resumed with more steps)."""
    if not isinstance(saved, dict):
        return False
    now = _jsonable(settings)
    return {k: v for k, v in saved.items() if k != "steps"} == {
        k: v for k, v in now.items() if k != "steps"
    }


def _jsonable(settings: PriorSettings) -> dict[str, Any]:
    d = asdict(settings)
    d["net_arch"] = list(settings.net_arch)
    return d


def _write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=lambda v: None if v is None else float(v)))
    tmp.replace(path)
