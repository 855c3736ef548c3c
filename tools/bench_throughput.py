"""Throughput against its floor: control steps, evaluations, SAC updates and time to policy.

    python tools/bench_throughput.py run [--sections step evaluation sac ttp] [--repeats 5]
    python tools/bench_throughput.py report

``run`` measures, on this machine, each ratio side by side in one process, and writes
``results.json`` (with the commit, the CPU and the floating-point profile) to ``--dir`` (default
``docs/results/throughput``); ``report`` writes the tables of ``README.md`` there from it.

* ``step``: control steps through ``env.step`` with seeded random actions, against the MuJoCo
  time of the same trajectory: the controls each controller tick wrote are recorded, and a raw
  ``mj_step`` loop replays them from the same states (its last state is checked against the
  environment's, bit for bit). The ratio is raw time / ``env.step`` time (1 is the floor).
* ``evaluation``: a 20-episode evaluation of the guide follower on the first centroid options
  of a map, against the MuJoCo time of its physics steps (replayed the same way), in this
  process and with one evaluation worker (:class:`EvaluationPool`, the same evaluation).
* ``sac``: SAC updates per second of each update (SB3's ``SAC.train``, :class:`ReferenceSAC`,
  the fused ones of :mod:`sharp_mj.learning.fused_sac` and the NumPy ones of
  :mod:`sharp_mj.learning.array_sac`) at [64, 64] / batch 128 and
  [256, 256] / batch 256, on a replay buffer of real transitions of a Husky option; beside
  them the floor of any implementation in float32 on this CPU: the matrix products one update
  must compute (:func:`sac_products`), timed alone with torch and with NumPy.
* ``ttp``: ``sharp solve`` (profile ``fast``, budget 600 s, no recording) of the ``--ttp``
  tasks from an empty library, with the time of each stage; the floor is what a solve needs
  before any evaluation: abstraction (with the prediction), options, planning and guides.

Every section interleaves its variants ``--repeats`` times and keeps the medians, since other
load on the machine moves single timings by 10-30 %. A run with ``SHARP_MJ_NUMERICS=native``
(each library's own kernels for this CPU) is kept beside the portable one, as ``section:native``.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import json
import math
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import torch

from sharp_mj import tasks
from sharp_mj.bench.options import first_options
from sharp_mj.core.numerics import current as current_numerics
from sharp_mj.learning.array_sac import ArrayReferenceSAC, ArraySAC
from sharp_mj.learning.evaluation import EvaluationPool, evaluate
from sharp_mj.learning.fused_sac import FusedReferenceSAC, FusedSAC
from sharp_mj.learning.policy import option_gym, quiet_logger, zero_correction
from sharp_mj.learning.reference_sac import ReferenceSAC
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("step", "evaluation", "sac", "ttp")
STEP_PAIRS = (("point", "s1"), ("husky", "s1"), ("limo", "s1"), ("fetch", "m1"))
STATE = (
    mujoco.mjtState.mjSTATE_FULLPHYSICS
    | mujoco.mjtState.mjSTATE_CTRL
    | mujoco.mjtState.mjSTATE_WARMSTART
)
SAC_SIZES = (((64, 64), 128), ((256, 256), 256))
SAC_CLASSES = {"SB3 SAC": None, "ReferenceSAC": ReferenceSAC, "fused SAC": FusedSAC,
               "fused ReferenceSAC": FusedReferenceSAC, "array SAC": ArraySAC,
               "array ReferenceSAC": ArrayReferenceSAC}  # fmt: skip
FLOOR_STAGES = ("abstraction", "options", "planning", "guides")
PRODUCTS = "its matrix products alone"  # the sac section's floor row


class _Recording:
    """Records what each controller tick of ``env`` writes and the state each episode starts
    from, so that a raw MuJoCo loop can replay the same physics."""

    def __init__(self, env: tasks.SharpEnvironment) -> None:
        self.env = env
        self.segments: list[tuple[np.ndarray, list[np.ndarray]]] = []
        physics = env.physics
        binding = physics.binding
        self.substeps = (
            physics.robot.controller_substeps
            if binding.state_feedback
            else physics.robot.n_sub_steps
        )
        apply = type(binding).apply_control
        reset = env.reset

        def record_tick(data: Any, target: np.ndarray) -> None:
            apply(binding, data, target)
            self.segments[-1][1].append(np.array(data.ctrl))

        def record_reset() -> Any:
            time_step = reset()
            self.segments.append((_full_state(physics), []))
            return time_step

        binding.apply_control = record_tick  # type: ignore[method-assign]
        env.reset = record_reset  # type: ignore[method-assign]

    def close(self) -> None:
        del self.env.physics.binding.apply_control
        del self.env.reset

    def replay(self) -> tuple[float, np.ndarray]:
        """Seconds of the raw loop over every recorded segment, and its last ``qpos``."""
        physics = self.env.physics
        model, data = physics.model.ptr, physics.data.ptr
        k = self.substeps
        start = time.perf_counter()
        for state, controls in self.segments:
            mujoco.mj_setState(model, data, state, STATE)
            mujoco.mj_forward(model, data)
            for ctrl in controls:
                data.ctrl[:] = ctrl
                mujoco.mj_step(model, data, k)
        return time.perf_counter() - start, np.array(data.qpos)

    @property
    def physics_steps(self) -> int:
        return sum(len(c) for _, c in self.segments) * self.substeps


def _full_state(physics: Any) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(physics.model.ptr, STATE))
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, state, STATE)
    return state


def random_rollout(env: tasks.SharpEnvironment, actions: np.ndarray) -> np.ndarray:
    env.task.set_next_episode(0)
    env.reset()
    for a in actions:
        if env.step(a).last():
            env.reset()
    return np.array(env.physics.data.ptr.qpos)


def bench_step(robot: str, env_name: str, steps: int, repeats: int) -> dict[str, Any]:
    """``env.step`` against the raw MuJoCo loop of the same trajectory."""
    env = tasks.load(robot, env_name, task_kwargs={"task_id": 0, "seed": 0})
    spec = env.action_spec()
    actions = np.random.default_rng(0).uniform(spec.minimum, spec.maximum, (steps, spec.shape[0]))
    recording = _Recording(env)
    final = random_rollout(env, actions)
    recording.close()
    env_times, raw_times = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        again = random_rollout(env, actions)
        env_times.append(time.perf_counter() - start)
        seconds, replayed = recording.replay()
        raw_times.append(seconds)
        if not (np.array_equal(again, final) and np.array_equal(replayed, final)):
            raise RuntimeError(f"{robot}: the replayed trajectory differs from the environment's")
    env_s, raw_s = statistics.median(env_times), statistics.median(raw_times)
    return {
        "robot": robot, "env": env_name, "control_steps": steps,
        "physics_steps": recording.physics_steps, "env_step_ms": 1e3 * env_s / steps,
        "mujoco_ms": 1e3 * raw_s / steps, "ratio": raw_s / env_s,
    }  # fmt: skip


def bench_evaluation(robot: str, env_name: str, count: int, repeats: int) -> list[dict[str, Any]]:
    """A 20-episode follower evaluation of each option against the MuJoCo time of its steps."""
    from sharp_mj.learning.prior import load_prior, prior_path

    base, abstraction, rewards = first_options(robot, env_name, count, variant="potential")
    follower = zero_correction(load_prior(prior_path(robot)))
    pool = EvaluationPool(base, abstraction, workers=1)
    while pool.ready_workers() < 1:
        time.sleep(0.1)
    rows = []
    for reward in rewards:

        def fresh(reward: PseudoReward = reward) -> Any:  # the prior's observation
            return make_option_environment(
                base, abstraction, reward, seed=1, residual=True, observation="local"
            )

        env = fresh()
        recording = _Recording(env)
        expected = evaluate(follower, env, 20)
        recording.close()
        eval_times, pool_times, raw_times = [], [], []
        for _ in range(repeats):
            for evaluator, times in ((evaluate, eval_times), (pool, pool_times)):
                env = fresh()
                start = time.perf_counter()
                result = evaluator(follower, env, 20)
                times.append(time.perf_counter() - start)
                if not result.identical(expected):
                    raise RuntimeError(f"{reward.option.id}: the evaluation is not repeatable")
            raw_times.append(recording.replay()[0])
        eval_s, raw_s = statistics.median(eval_times), statistics.median(raw_times)
        pool_s = statistics.median(pool_times)
        rows.append({
            "robot": robot, "env": env_name, "option": reward.option.id,
            "success": expected.success_rate, "physics_steps": recording.physics_steps,
            "evaluation_s": eval_s, "mujoco_s": raw_s, "ratio": eval_s / raw_s,
            "one_worker_s": pool_s, "one_worker_ratio": pool_s / raw_s,
        })  # fmt: skip
    pool.close()
    return rows


def _transitions(steps: int) -> tuple[Any, list[tuple[np.ndarray, ...]]]:
    """A Husky S1 option's gym environment and ``steps`` transitions of random actions."""
    base, abstraction, rewards = first_options("husky", "s1", 1, variant="potential")
    gym_env = option_gym(make_option_environment(base, abstraction, rewards[0], seed=1,
                                                 residual=True))  # fmt: skip
    rng = np.random.default_rng(0)
    out = []
    obs, _ = gym_env.reset(seed=0)
    for _ in range(steps):
        action = rng.uniform(-1, 1, gym_env.action_space.shape).astype(np.float32)
        next_obs, reward, terminated, truncated, _ = gym_env.step(action)
        out.append((obs, next_obs, action, reward, terminated))
        obs = gym_env.reset()[0] if terminated or truncated else next_obs
    return gym_env, out


def sac_products(obs_dim: int, act_dim: int, net_arch: tuple[int, ...], batch: int
                 ) -> list[tuple[int, int, int]]:  # fmt: skip
    """The matrix products ``(rows, inner, cols)`` any implementation of one SAC update with
    twin critics must compute: the actor on the batch's observations and next observations;
    both target critics on the next ones; both critics on the batch, with their weight
    gradients and their input gradients below the first layer; both critics on the actor's
    actions, input gradients only; the actor's weight gradients and input gradients below its
    first layer on the batch (the mean and log-std heads as one product)."""
    actor = list(zip((obs_dim, *net_arch), (*net_arch, 2 * act_dim), strict=True))
    critic = list(zip((obs_dim + act_dim, *net_arch), (*net_arch, 1), strict=True))
    forward = [(2 * batch, k, o) for k, o in actor] + 3 * 2 * [(batch, k, o) for k, o in critic]
    weight_grads = [(k, batch, o) for k, o in actor] + 2 * [(k, batch, o) for k, o in critic]
    input_grads = [(batch, o, k) for k, o in actor[1:]] + 2 * [(batch, o, k) for k, o in critic[1:]]
    input_grads += 2 * [(batch, o, k) for k, o in critic]  # down to the actor's actions
    return forward + weight_grads + input_grads


def time_products(products: list[tuple[int, int, int]], repeats: int, *, library: str) -> float:
    """Seconds the float32 matrix products take with ``library`` (``"torch"`` or ``"numpy"``),
    one after the other, on preallocated operands (the fastest of ``repeats`` rounds of 200)."""
    rng = np.random.default_rng(0)
    operands = [(rng.standard_normal((m, k), dtype=np.float32),
                 rng.standard_normal((k, n), dtype=np.float32),
                 np.empty((m, n), np.float32)) for m, k, n in products]  # fmt: skip
    multiply: Any = np.matmul
    if library == "torch":
        operands = [tuple(torch.from_numpy(x) for x in ops) for ops in operands]
        multiply = torch.mm
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(200):
            for a, b, out in operands:
                multiply(a, b, out=out)
        best = min(best, (time.perf_counter() - start) / 200)
    return best


def bench_sac(updates: int, repeats: int) -> list[dict[str, Any]]:
    """SAC updates per second of each update implementation and network size."""
    from stable_baselines3 import SAC

    torch.set_num_threads(1)  # as while learning
    gym_env, transitions = _transitions(2000)
    rows = []
    for net_arch, batch in SAC_SIZES:
        models = {}
        for name, cls in SAC_CLASSES.items():
            model = (cls or SAC)("MlpPolicy", gym_env, batch_size=batch, seed=0, device="cpu",
                                 policy_kwargs={"net_arch": list(net_arch)})  # fmt: skip
            model.set_logger(quiet_logger())
            for obs, next_obs, action, reward, done in transitions:
                model.replay_buffer.add(obs[None], next_obs[None], action[None],
                                        np.array([reward]), np.array([done]), [{}])  # fmt: skip
            model.train(20, batch)  # warm up
            models[name] = model
        times: dict[str, list[float]] = {name: [] for name in models}
        for _ in range(repeats):
            for name, model in models.items():
                start = time.perf_counter()
                model.train(updates, batch)
                times[name].append(time.perf_counter() - start)
        base = statistics.median(times["SB3 SAC"])
        for name, t in times.items():
            rows.append({
                "net_arch": list(net_arch), "batch_size": batch, "update": name,
                "update_ms": 1e3 * statistics.median(t) / updates,
                "speedup": base / statistics.median(t),
            })  # fmt: skip
        products = sac_products(gym_env.observation_space.shape[0],
                                gym_env.action_space.shape[0], net_arch, batch)  # fmt: skip
        for library in ("torch", "numpy"):
            floor = time_products(products, repeats, library=library)
            rows.append({
                "net_arch": list(net_arch), "batch_size": batch,
                "update": f"{PRODUCTS}, {library}", "update_ms": 1e3 * floor,
                "speedup": base / (updates * floor),
                "multiply_adds": sum(m * k * n for m, k, n in products),
            })  # fmt: skip
    return rows


def bench_ttp(specs: list[str], eval_workers: str) -> list[dict[str, Any]]:
    """``sharp solve`` of each ``robot/env/task`` from an empty library, in a fresh process."""
    rows = []
    for spec in specs:
        robot, env_name, task = spec.split("/")
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "solve.json"
            command = [
                sys.executable, "-m", "sharp_mj", "solve", "--robot", robot, "--env", env_name,
                "--task", task, "--budget", "600", "--no-record", "--library", str(Path(tmp) / "lib"),
                "--eval-workers", eval_workers, "--json", str(out),
            ]  # fmt: skip
            subprocess.run(command, check=True, capture_output=True)
            data = json.loads(out.read_text())
        stages = data["stage_times_s"]
        floor = sum(stages.get(s, 0.0) for s in FLOOR_STAGES)
        rows.append({
            "task": spec, "eval_workers": eval_workers, "status": data["status"],
            "success_rate": data["success_rate"], "time_to_policy_s": data["time_to_policy_s"],
            "floor_s": floor, "ratio": data["time_to_policy_s"] / floor, "stages_s": stages,
        })  # fmt: skip
    return rows


def _commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], check=True,
                              capture_output=True, text=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def run(args: argparse.Namespace) -> None:
    path = args.dir / "results.json"
    results: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {}
    machine = {"cpu": current_numerics().cpu or platform.processor(), "commit": _commit(),
               "numerics": current_numerics().as_dict(), "measured_unix": time.time()}  # fmt: skip
    for section in args.sections:
        print(f"measuring {section} ...", flush=True)
        if section == "step":
            rows: Any = [bench_step(r, e, args.steps, args.repeats) for r, e in STEP_PAIRS]
        elif section == "evaluation":
            rows = [row for r in ("husky", "limo") for row in
                    bench_evaluation(r, "s1", args.options, args.repeats)]  # fmt: skip
        elif section == "sac":
            rows = bench_sac(args.updates, args.repeats)
        else:
            rows = [row for w in args.eval_workers for row in bench_ttp(args.ttp, w)]
        mode = machine["numerics"]["mode"]
        results[section if mode == "portable" else f"{section}:{mode}"] = {
            "machine": machine,
            "rows": rows,
        }
        args.dir.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=1) + "\n")
    report(args)


def _maybe(row: dict[str, Any], key: str) -> str:
    return f"{row[key]:.2f}" if key in row else "-"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + [
        "| " + " | ".join(r) + " |" for r in rows
    ]


def report(args: argparse.Namespace) -> None:
    results = json.loads((args.dir / "results.json").read_text())
    lines = ["# Throughput against its floor", "",
             "Generated by `python tools/bench_throughput.py report` from `results.json` "
             "(measure with `python tools/bench_throughput.py run`). Every figure holds for the "
             "machine named with its section only.", ""]  # fmt: skip
    keys = sorted(results, key=lambda k: (SECTIONS.index(k.split(":")[0]), k))
    for key in keys:
        section = key.split(":")[0]
        machine, rows = results[key]["machine"], results[key]["rows"]
        lines += [f"## {key}", "",
                  f"Measured on {machine['cpu']} at commit `{machine['commit'][:10]}` "
                  f"(numerics {machine['numerics']['mode']}).", ""]  # fmt: skip
        if section == "step":
            lines += _table(
                ["robot", "env", "`env.step` [ms]", "MuJoCo [ms]", "ratio (target >= 0.8)"],
                [[r["robot"], r["env"], f"{r['env_step_ms']:.3f}", f"{r['mujoco_ms']:.3f}",
                  f"{r['ratio']:.2f}"] for r in rows],
            )  # fmt: skip
        elif section == "evaluation":
            lines += _table(
                ["robot", "option", "success", "physics steps", "MuJoCo [s]", "evaluation [s]",
                 "evaluation / MuJoCo (target <= 1.5)", "with one worker [s]", "ratio"],
                [[r["robot"], r["option"], f"{r['success']:.0%}", f"{r['physics_steps']:,}",
                  f"{r['mujoco_s']:.2f}", f"{r['evaluation_s']:.2f}", f"{r['ratio']:.2f}",
                  _maybe(r, "one_worker_s"), _maybe(r, "one_worker_ratio")] for r in rows],
            )  # fmt: skip
        elif section == "sac":
            lines += _table(
                ["network", "batch", "update", "ms / update", "updates/s", "x SB3 SAC"],
                [[str(r["net_arch"]), str(r["batch_size"]), r["update"], f"{r['update_ms']:.2f}",
                  f"{1e3 / r['update_ms']:.0f}", f"{r['speedup']:.2f}"] for r in rows],
            )  # fmt: skip
        else:
            lines += _table(
                ["task", "eval workers", "status", "success", "time to policy [s]", "floor [s]",
                 "ratio (target <= 3)", "learning [s]", "handover [s]"],
                [[r["task"], r["eval_workers"], r["status"], f"{r['success_rate']:.0%}",
                  f"{r['time_to_policy_s']:.1f}", f"{r['floor_s']:.1f}", f"{r['ratio']:.1f}",
                  f"{r['stages_s'].get('learning', 0):.1f}",
                  f"{r['stages_s'].get('handover', 0):.1f}"] for r in rows],
            )  # fmt: skip
        lines.append("")
    (args.dir / "README.md").write_text("\n".join(lines))
    print(f"wrote {args.dir / 'README.md'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("run", "report"))
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=2000, help="control steps per robot")
    parser.add_argument("--options", type=int, default=3, help="options per robot (evaluation)")
    parser.add_argument("--updates", type=int, default=300, help="SAC updates per timing")
    parser.add_argument("--ttp", nargs="+", default=[f"husky/s1/{t}" for t in range(5)])
    parser.add_argument(
        "--eval-workers", nargs="+", default=["0"], help="of the ttp solves (auto or a count)"
    )
    parser.add_argument("--dir", type=Path, default=ROOT / "docs" / "results" / "throughput")
    args = parser.parse_args()
    if args.repeats < 1 or args.steps < 1 or args.options < 1 or args.updates < 1:
        parser.error("--repeats, --steps, --options and --updates must be at least 1")
    run(args) if args.command == "run" else report(args)


if __name__ == "__main__":
    main()
