"""The options an option prior learns from: generated maps' options as one environment.

:func:`option_pool` turns generated floor plans (an arm: generated scenes of
:mod:`sharp_mj.environments.scenegen`) into option tasks, as ``sharp solve`` would set them up (shipped
predictor, RBVD or workspace abstraction, centroid options, guides; the robot's physics and
control noise), with the robot-frame observation and residual actions of an option prior; guides
are kept on disk. :class:`OptionMixture` is one gymnasium environment over such a pool, one option
per episode; :func:`evaluate_on` measures a policy on a list of them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from sharp_mj import tasks
from sharp_mj.abstraction.planar import build_abstraction
from sharp_mj.abstraction.workspace_abstraction import build_workspace_abstraction
from sharp_mj.core.exceptions import ArgumentError, SharpError, TaskError
from sharp_mj.core.maps import save_map
from sharp_mj.core.seeding import derive_seed
from sharp_mj.environments.floorgen import generate_floorplan
from sharp_mj.environments.floorplan import rasterize
from sharp_mj.environments.scenegen import generate_scene
from sharp_mj.learning.policy import Evaluation, evaluate
from sharp_mj.options.arm_guide import ARM_RADIUS
from sharp_mj.options.endpoints import synthesize_options
from sharp_mj.options.guide import Guide, PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.options.termination import arm_guide_planner
from sharp_mj.robots_xml.fetch import NOMINAL_Q
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.gym import SharpGymEnv
from sharp_mj.tasks.registry import EnvironmentSpec
from sharp_mj.tasks.suite import build_environment

# The pseudo-reward priors are trained with, and options starting from a prior are fine-tuned
# with: the potential variant, with r_t and r_p of the size of a few metres of progress.
PRIOR_REWARD = "potential"
PRIOR_TERMINATION_REWARD = 10.0
PRIOR_DRIFT_PENALTY = -10.0


class PoolError(SharpError):
    """A generated map cannot host the robot."""


@dataclass(frozen=True)
class OptionSpec:
    """One option of the pool: its map, its option id and a builder of its environment."""

    map_name: str
    option_id: str
    guide_length_m: float
    make: Callable[[int], SharpEnvironment] = field(repr=False, compare=False)


class OptionMixture(gymnasium.Env):
    """A gymnasium environment whose every episode is one option drawn from ``specs`` (with
    probabilities proportional to ``weights``; uniformly without)."""

    def __init__(
        self, specs: Sequence[OptionSpec], *, seed: int, weights: Sequence[float] | None = None
    ) -> None:
        if not specs:
            raise ArgumentError("an option mixture needs at least one option")
        self._specs = tuple(specs)
        p = np.ones(len(specs)) if weights is None else np.asarray(weights, dtype=float)
        if p.shape != (len(specs),) or not np.all(p >= 0) or p.sum() <= 0:
            raise ArgumentError("weights must be one non-negative number per option, not all 0")
        self._p = p / p.sum()
        self._envs: dict[int, gymnasium.Env] = {}
        self._rng = np.random.default_rng(seed)
        self._seed = seed
        first = self._env(0)
        self.dim = int(np.prod(first.action_space.shape or (0,)))
        self.observation_space = first.observation_space
        self.action_space = first.action_space  # what every option environment has
        self._active = first

    def _env(self, k: int) -> gymnasium.Env:
        if k not in self._envs:
            sharp = self._specs[k].make(derive_seed(self._seed, f"option:{k}"))
            self._envs[k] = gymnasium.wrappers.RescaleAction(
                SharpGymEnv(sharp), np.float64(-1.0), np.float64(1.0)
            )
        return self._envs[k]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._active = self._env(int(self._rng.choice(len(self._specs), p=self._p)))
        return self._active.reset()

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        return self._active.step(action)

    @property
    def active_option(self) -> str:
        """The id of the option the current episode learns."""
        sharp = self._active.get_wrapper_attr("sharp_env")
        return str(sharp.task.option.id)


def option_pool(
    robot: str,
    seeds: Sequence[int],
    *,
    data_dir: Path,
    reward: str = PRIOR_REWARD,
    r_t: float = PRIOR_TERMINATION_REWARD,
    r_p: float = PRIOR_DRIFT_PENALTY,
    progress: Callable[[str], None] = print,
) -> list[OptionSpec]:
    """Centroid options, with guides, of the generated floor plans of ``seeds`` (for an arm, of
    the generated scenes of :mod:`sharp_mj.environments.scenegen`)."""

    arm = tasks.get_robot(robot).kind == "arm"
    specs: list[OptionSpec] = []
    for seed in seeds:
        name = f"{'scene' if arm else 'prior'}_{seed}"
        base, abstraction, planner = (_scene if arm else _floor_plan)(robot, int(seed), data_dir)
        options = synthesize_options(abstraction, "centroid", *([ARM_RADIUS] if arm else []))
        t = time.monotonic()
        guides = _GuideCache(data_dir / "guides" / f"{name}_{robot}.npz")
        for option in options:
            guide = guides.get(option.id)
            if guide is None and option.id not in guides.infeasible:
                guide = planner.plan(option, seed=derive_seed(int(seed), f"guide:{option.id}"))
                guides.put(option.id, guide)
            if guide is None:
                continue
            pseudo_reward = PseudoReward(option, guide, variant=reward, r_t=r_t, r_p=r_p)

            def make(
                s: int,
                base: SharpEnvironment = base,
                abstraction: Any = abstraction,
                pseudo_reward: PseudoReward = pseudo_reward,
            ) -> Any:
                return make_option_environment(
                    base, abstraction, pseudo_reward, seed=s, residual=True, observation="local"
                )

            specs.append(OptionSpec(name, option.id, guide.length, make))
        guides.save()
        progress(
            f"{name}: {abstraction.n_states} states, {len(options)} options, "
            f"{sum(s.map_name == name for s in specs)} with guides ({time.monotonic() - t:.0f} s)"
        )
    return specs


def _floor_plan(robot: str, seed: int, data_dir: Path) -> tuple[SharpEnvironment, Any, Any]:
    """A generated floor plan's environment, abstraction and guide planner."""

    name = f"prior_{seed}"
    yaml_path = data_dir / "maps" / f"{name}.yaml"
    if not yaml_path.is_file():
        save_map(rasterize(generate_floorplan(seed, name=name)), yaml_path)
    abstraction = build_abstraction(robot=robot, env=yaml_path)
    base = _base_environment(robot, yaml_path, abstraction.centroids)
    planner = PlanarGuidePlanner(abstraction, base.physics.robot, world=base.physics.world)
    return base, abstraction, planner


def _scene(robot: str, seed: int, data_dir: Path) -> tuple[SharpEnvironment, Any, Any]:
    """A generated scene's environment (the arm at its nominal pose), abstraction and guide
    planner, with the handover test holding the planner's configuration targets (as in a
    solve)."""

    scene = generate_scene(seed)
    arm = tasks.get_robot(robot)
    abstraction = build_workspace_abstraction(robot=arm, scene=scene)
    spec = EnvironmentSpec(
        name=scene.name,
        kind="manipulation",
        robots=(robot,),
        scene_factory=lambda: scene,
        tasks_factory=tuple,
    )
    base = build_environment(arm, spec, task_kwargs={"start": NOMINAL_Q, "goal": NOMINAL_Q})
    return base, abstraction, arm_guide_planner(abstraction, base.physics.world)


class _GuideCache:
    """Guides of one map's options on disk (planning them is most of a pool's build time)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.arrays: dict[str, np.ndarray] = {}
        if path.is_file():
            with np.load(path) as data:
                self.arrays = {k: data[k] for k in data.files}
        self.infeasible = {k[len("none:") :] for k in self.arrays if k.startswith("none:")}
        self._dirty = False

    def get(self, option_id: str) -> Guide | None:
        points = self.arrays.get(f"points:{option_id}")
        if points is None:
            return None
        configurations = self.arrays.get(f"configurations:{option_id}")
        return Guide(option_id, points, math.nan, 0.0, configurations=configurations)

    def put(self, option_id: str, guide: Guide | None) -> None:
        self._dirty = True
        if guide is None:
            self.arrays[f"none:{option_id}"] = np.zeros(0)
            return
        self.arrays[f"points:{option_id}"] = guide.points
        if guide.configurations is not None:
            self.arrays[f"configurations:{option_id}"] = guide.configurations

    def save(self) -> None:
        if not self._dirty:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(f".{self.path.stem}.tmp.npz")
        np.savez_compressed(tmp, **self.arrays)  # type: ignore[arg-type]
        tmp.replace(self.path)


def _base_environment(robot: str, yaml_path: Path, centroids: np.ndarray) -> SharpEnvironment:
    """The map's task environment (its start and goal only make it loadable: two region
    centroids at which the robot is free)."""

    dim = tasks.get_robot(robot).dim
    free = []
    for c in centroids:
        for yaw in (0.0, math.pi / 2, math.pi / 4, -math.pi / 4):
            q = [float(c[0]), float(c[1]), yaw][:dim]
            try:  # loading validates the configuration against the robot's collision model
                tasks.load(robot, yaml_path, task_kwargs={"start": q, "goal": q})
            except TaskError:
                continue
            free.append(q)
            break
        if len(free) == 2:
            break
    if len(free) < 2:
        raise PoolError(f"{yaml_path}: fewer than two region centroids where {robot} is free")
    return tasks.load(robot, yaml_path, task_kwargs={"start": free[0], "goal": free[1]})


def evaluate_on(model: Any, specs: Sequence[OptionSpec], episodes: int, seed: int) -> dict:
    """Success per option of ``specs`` (``episodes`` noisy episodes each) and the mean."""
    per_option: dict[str, float] = {}
    for k, spec in enumerate(specs):
        env = spec.make(derive_seed(seed, f"evaluate:{k}"))
        ev: Evaluation = evaluate(model, env, episodes)
        per_option[f"{spec.map_name}/{spec.option_id}"] = ev.success_rate
    rates = list(per_option.values())
    return {
        "success_rate": float(np.mean(rates)),
        "options_at_90": float(np.mean([r >= 0.9 for r in rates])),
        "per_option": per_option,
    }


class Follower:
    """The guide follower as a policy (a residual policy's zero correction)."""

    def __init__(self, dim: int) -> None:
        self.dim = dim

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        return np.zeros(self.dim), None
