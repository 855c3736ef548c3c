"""Benchmark of recording and replay: overhead per control step, file sizes, verify speed.

Usage::

    OMP_NUM_THREADS=1 python tools/bench_recording.py [--steps 4000] [--repeats 3] [--robot point]

The robot drives random actions (fixed seed) on a 15 x 10 m two-room map; episodes last 100 control
steps (a 10 s time limit) unless they hit a wall first. Three configurations are timed, interleaved
``--repeats`` times (the median is reported): no recorder; training episodes at the default sampling
(every 10th recorded, both sinks); every episode recorded (evaluation, both sinks). The time of a
recorded run includes opening and finishing the files. File sizes and verify speed come from a
fully recorded run of 10k steps.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sharp_mj import tasks
from sharp_mj.core.events import NULL_RECORDER, EpisodeKind
from sharp_mj.core.maps import OccupancyMap, save_map
from sharp_mj.replay import record_environment, verify_recording


def two_room_map(folder: Path) -> Path:
    grid = np.zeros((100, 150), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[:, 74:76] = True
    grid[44:57, 74:76] = False
    return save_map(OccupancyMap(grid, 0.1, (0.0, 0.0), "two_room"), folder / "two_room.yaml")


def drive(env: tasks.SharpEnvironment, steps: int, seed: int) -> None:
    """``steps`` control steps of random actions, resetting whenever an episode ends."""
    rng = np.random.default_rng(seed)
    bound = env.physics.robot.step_bound
    actions = rng.uniform(-bound, bound, size=(steps, bound.size))
    actions[:, 0] = np.abs(actions[:, 0]) * 0.3  # drift right, away from the start wall
    env.reset()
    for a in actions:
        if env.step(a).last():
            env.reset()


def timed(
    env: tasks.SharpEnvironment, steps: int, out: Path, kind: EpisodeKind | None, run: int
) -> tuple[float, float]:
    """Seconds per control step, and seconds to open plus finish the file pair.

    The per-step time covers the steps and the sinks' work at episode ends, not the opening of
    the files or their final flush, which are reported separately.
    """
    if kind is None:
        env.set_recorder(NULL_RECORDER)
        t0 = time.perf_counter()
        drive(env, steps, seed=run)
        return (time.perf_counter() - t0) / steps, 0.0
    t0 = time.perf_counter()
    recorder = record_environment(env, out, f"bench-{kind}-{run}", kind=kind)
    t1 = time.perf_counter()
    drive(env, steps, seed=run)
    t2 = time.perf_counter()
    recorder.finish()
    t3 = time.perf_counter()
    env.set_recorder(NULL_RECORDER)
    return (t2 - t1) / steps, (t1 - t0) + (t3 - t2)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="point")
    parser.add_argument("--steps", type=int, default=4000, help="control steps per timed run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--size-steps", type=int, default=10_000)
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory(prefix="sharp-bench-") as tmp:
        folder = Path(tmp)
        env = tasks.load(
            args.robot,
            two_room_map(folder),
            task_kwargs={"start": (2, 5), "goal": (13, 5), "seed": 0},
            environment_kwargs={"time_limit": 10.0},
        )
        runs = folder / "runs"
        timed(env, 200, runs, "evaluation", 99)  # warm up: imports, first files, git describe
        kinds: dict[str, EpisodeKind | None] = {
            "no recorder": None,
            "training, default sampling (1 in 10)": "training",
            "every episode (evaluation)": "evaluation",
        }
        per_step: dict[str, list[float]] = {k: [] for k in kinds}
        fixed: dict[str, list[float]] = {k: [] for k in kinds}
        for r in range(args.repeats):
            for label, kind in kinds.items():
                t, f = timed(env, args.steps, runs, kind, r)
                per_step[label].append(t)
                fixed[label].append(f)
        base = statistics.median(per_step["no recorder"])
        print(f"robot {args.robot}: {args.steps} steps x {args.repeats} repeats (median)")
        print("| configuration | time per control step | overhead | open + finish files |")
        print("|---|---|---|---|")
        for label, kind in kinds.items():
            t = statistics.median(per_step[label])
            over = "-" if kind is None else f"{100 * (t - base) / base:+.1f} %"
            files = "-" if kind is None else f"{statistics.median(fixed[label]) * 1e3:.0f} ms"
            print(f"| {label} | {t * 1e3:.3f} ms | {over} | {files} |")

        size_dir = folder / "sizes"
        n = args.size_steps
        with record_environment(env, size_dir, "sizes", kind="evaluation"):
            drive(env, n, seed=1234)
        mcap, rrd = size_dir / "sizes.mcap", size_dir / "sizes.rrd"
        scale = 10_000 / n
        print(
            f"\nfile sizes per 10k recorded steps: MCAP {mcap.stat().st_size * scale / 2**20:.2f} MiB, "
            f"Rerun {rrd.stat().st_size * scale / 2**20:.2f} MiB"
        )
        report = verify_recording(mcap)
        status = "passed" if report.passed else f"FAILED ({report.first_divergence})"
        print(
            f"verify: {report.steps_checked} steps {status}, {report.steps_per_second:.0f} steps/s "
            f"(plain env.step: {1 / base:.0f} steps/s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
