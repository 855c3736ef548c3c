"""A fixed benchmark of hard options: those whose guide follower succeeds in 30-89 % of noisy
episodes, and how each learning method lifts them (or does not).

    python tools/bench_hard_options.py collect [--settings limo/s1 limo/s1@1.0 ...]
    python tools/bench_hard_options.py run --methods fast fast-reference [--only limo/s1]
    python tools/bench_hard_options.py run --methods fast:n_steps=10 --shard 0/2   # and 1/2
    python tools/bench_hard_options.py starts [--only limo/s1] [--options c0-1 c12-0]
    python tools/bench_hard_options.py report

``collect`` plans the guides of every centroid option of each setting (robot/map, ``@noise`` for
a noise other than the robot's default) as a solve does (the same seeds) and keeps the options
whose follower succeeds in 30-89 % of 20 evaluation episodes: ``options.json`` (the entries of
other settings already there are kept, each with its commit). ``run`` learns
each of them with each method (a learning profile) for 10,000 SAC steps without stopping early,
and evaluates the policy as it is after 2,000, 5,000 and 10,000 steps on 100 fresh episodes, and
the policy the method delivers (the best of its own 20-episode evaluations) on another 100;
every (option, method) is one line of ``results.jsonl``, so a killed run resumes where it
stopped. ``starts`` evaluates each option's follower on 100 final-evaluation episodes too
(``starts.jsonl``), the start the curves are compared with. ``report`` writes ``README.md``
with the table and ``curves.png`` (median and quartiles over the options of the success by SAC
steps, per method), all in ``--dir`` (default ``docs/results/hard_options``; ``run`` and
``starts`` in a folder without an ``options.json`` learn the default folder's set).
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import functools
import json
import math
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch
from _hard_options_report import CHECKPOINTS, FINAL_EPISODES, picked_from, report

from sharp_mj import tasks
from sharp_mj.abstraction.planar import build_abstraction
from sharp_mj.bench.harness import append_result, read_results
from sharp_mj.core.exceptions import SharpError
from sharp_mj.core.files import atomic_write_text
from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.evaluation import evaluate
from sharp_mj.learning.jobs import prior_starts
from sharp_mj.learning.policy import learn_option
from sharp_mj.learning.pool import PRIOR_REWARD
from sharp_mj.learning.prior import prior_path
from sharp_mj.learning.profile import profile
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import GuidePlanner, PlanarGuidePlanner
from sharp_mj.options.kinds import kind_of
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment

__all__ = ["Setting", "collect", "follower_policy", "kept_entries", "picked_from", "report"]

ROOT = Path(__file__).resolve().parents[1]
FIXED = ROOT / "docs" / "results" / "hard_options"  # the benchmark's own set and results
SETTINGS = ("limo/s1", "limo/s2", "limo/s1@1.0", "limo/s2@1.0", "husky/s1@1.0", "husky/s2@1.0",
            "fetch/m1")  # fmt: skip
HARD = (0.3, 0.9)  # follower success in [low, high)
# An arm's: from 0 %, since SAC does lift an arm's options from there (no hopeless bar for an
# arm, docs/option_learning.md; M1's followers are at 0-10 % or at 90-100 %).
ARM_HARD = (0.0, 0.9)
FOLLOWER_EPISODES = 20


def _setting(text: str) -> tuple[str, str, float | None]:
    robot, _, rest = text.partition("/")
    env, _, noise = rest.partition("@")
    return robot, env, float(noise) if noise else None


class Setting:
    """One robot on one map at one noise, with its abstraction and guide planner."""

    def __init__(self, name: str) -> None:
        self.name = name
        robot, env, noise = _setting(name)
        kwargs: dict[str, Any] = {"task_id": 0, "seed": 0}
        if noise is not None:
            kwargs["noise"] = noise
        self.base = tasks.load(robot, env, task_kwargs=kwargs)
        world, body = self.base.physics.world, self.base.physics.robot
        kind = kind_of(body)
        self.planner: GuidePlanner
        if kind.name == "planar":  # the set of 8e5e665 and 8eb66b7 was collected this way
            self.abstraction = build_abstraction(robot=robot, env=env)
            self.planner = PlanarGuidePlanner(self.abstraction, body, world=world)
            radius = 0.5
        else:  # an arm: its workspace abstraction, guides pinned at task 0's ends, as a solve
            self.abstraction = kind.build_abstraction(world, body, use_cache=True, weights=None)
            self.planner = kind.guide_planner(
                self.abstraction, world, body, epsilon=kind.epsilon,
                start=self.base.task.start, goal=self.base.task.goal.configuration,
            )  # fmt: skip
            radius = kind.radius
        self.hard = HARD if kind.hopeless_bar else ARM_HARD
        self.options = {o.id: o for o in centroid_options(self.abstraction, radius)}

    def environments(self, option_id: str, *, observation: str, reward: str, scale: float | None):
        """Training, evaluation (a solve's seeds) and final-evaluation environments, or ``None``
        for an option without a guide."""
        option = self.options[option_id]
        guide = self.planner.plan(option, seed=derive_seed(0, f"guide:{option_id}"))
        if guide is None:
            return None
        pseudo = PseudoReward(option, guide, variant=reward)
        seed = derive_seed(0, f"learn:{option_id}")
        return seed, [
            make_option_environment(
                self.base, self.abstraction, pseudo, seed=s, residual=True,
                observation=observation, residual_scale=scale,
            )
            for s in (seed, seed + 1, seed + 7)
        ]  # fmt: skip


def kept_entries(out: Path, settings: list[str]) -> list[dict[str, Any]]:
    """The entries of the options file ``out`` (none if there is no such file) of settings other
    than ``settings``, each with its commit (an entry's own, else the file's)."""
    if not out.exists():
        return []
    try:
        held = json.loads(out.read_text())
        default = held.get("commit")
        return [
            {**e, "commit": e.get("commit", default)}
            for e in held["options"]
            if e["setting"] not in settings
        ]
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        raise SharpError(f"{out}: not an options file of collect ({error!r})") from None


def collect(settings: list[str], out: Path) -> None:
    """Collect the hard options of ``settings`` into ``out``; the entries ``out`` already holds
    for other settings are kept, each with the commit that collected it, so that adding a
    setting does not pick the fixed set again with other guides."""
    kept = kept_entries(out, settings)
    follower = profile("fast")
    commit = _commit()
    found = []
    for name in settings:
        setting = Setting(name)
        for option_id in setting.options:
            made = setting.environments(option_id, observation="paper", reward="paper", scale=None)
            if made is None:
                continue
            seed, (train, evaluation, _) = made
            ev = evaluate(follower_policy(train), evaluation, FOLLOWER_EPISODES)
            print(f"{name} {option_id}: follower {ev.success_rate:.0%}", flush=True)
            low, high = setting.hard
            if low <= ev.success_rate < high:
                found.append({
                    "setting": name, "option": option_id, "follower": ev.success_rate,
                    "commit": commit,
                    **({"hard": list(setting.hard)} if setting.hard != HARD else {}),
                })  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "hard": list(HARD), "episodes": FOLLOWER_EPISODES, "commit": commit,
        "options": kept + found,
    }  # fmt: skip
    atomic_write_text(out, json.dumps(payload, indent=1) + "\n")
    print(f"wrote {out}: {len(found)} options ({follower.name} follower, {len(settings)} settings)"
          + (f", {len(kept)} kept from other settings" if kept else ""))  # fmt: skip


def follower_policy(train):  # type: ignore[no-untyped-def]
    """The guide follower as an SB3 policy of the option environment ``train``."""
    from stable_baselines3 import SAC

    from sharp_mj.learning.policy import option_gym, zero_correction

    return zero_correction(SAC("MlpPolicy", option_gym(train), seed=0, device="cpu"))


def method_profile(method: str) -> Any:
    """A method: a profile's name, optionally with fields replaced, ``fast:n_steps=10,gamma=0.98``."""
    name, _, fields = method.partition(":")
    base = profile(name)
    overrides: dict[str, Any] = {}
    for item in filter(None, fields.split(",")):
        key, _, text = item.partition("=")
        current = getattr(base, key)  # an unknown field is an AttributeError naming it
        if isinstance(current, bool):  # bool("False") is True
            overrides[key] = text.lower() in ("1", "true", "yes")
        else:
            overrides[key] = type(current)(text) if current is not None else float(text)
    return replace(base, name=method, **overrides) if overrides else base


def run_one(setting: Setting, option_id: str, method: str, commit: str | None) -> dict[str, Any]:
    """Learn one option with one method; its line of the results file."""
    prof = method_profile(method)
    reward = prof.reward or (PRIOR_REWARD if prof.prior else "paper")
    made = setting.environments(
        option_id, observation=prof.observation, reward=reward, scale=prof.residual_scale
    )
    assert made is not None, option_id
    seed, (train, evaluation, final) = made
    bench = replace(
        prof, threshold=math.inf, patience=None, give_up_after=None, hopeless_below=None,
        confirm=False, max_steps=CHECKPOINTS[-1], eval_every=1000,
    )  # fmt: skip
    curve: dict[int, float] = {}

    def evaluator(model: Any, env: Any, n: int, **kwargs: Any) -> Any:
        steps = int(model.num_timesteps)
        if steps in CHECKPOINTS and steps not in curve:  # the policy as it is now
            curve[steps] = evaluate(model, final, FINAL_EPISODES).success_rate
        return evaluate(model, env, n, **kwargs)

    starts = prior_starts(prior_path(setting.base.physics.robot.name)) if prof.prior else {}
    t = time.perf_counter()
    learned = learn_option(train, evaluation, bench, seed=seed, evaluator=evaluator, **starts)
    delivered = evaluate(learned.model, final, FINAL_EPISODES).success_rate
    start = learned.evaluations[0][1] if learned.evaluations else float("nan")
    return {
        "key": f"{setting.name}/{option_id}/{method}",
        "setting": setting.name,
        "option": option_id,
        "method": method,
        "start": start,
        "curve": {str(k): v for k, v in sorted(curve.items())},
        "delivered": delivered,
        "evaluations": [[int(s), float(x)] for s, x, _ in learned.evaluations],
        "wall_s": time.perf_counter() - t,
        "commit": commit,
        "numerics": sharp_mj.numerics.current().applied,
    }


def _hard_options(
    options: Path, only: list[str] | None, shard: str, ids: list[str] | None = None
) -> Iterator[tuple[str, str]]:
    """``(setting, option id)`` of the collected options, of the settings in ``only`` (all:
    ``None``), with an id in ``ids`` (all: ``None``) and of the shard ``i/n`` (every n-th from
    the i-th)."""
    index, _, count = shard.partition("/")
    entries = [
        e
        for e in json.loads(options.read_text())["options"]
        if not (only and e["setting"] not in only) and not (ids and e["option"] not in ids)
    ]
    for position, entry in enumerate(entries):
        if position % int(count) != int(index):
            continue
        yield entry["setting"], entry["option"]


@functools.cache
def _built_setting(name: str) -> Setting:
    """A setting, built once, when its first option is to run."""
    return Setting(name)


def starts(options: Path, out: Path, only: list[str] | None, ids: list[str] | None = None) -> None:
    """The follower of every hard option (of ``only``'s settings and with an id in ``ids``, all:
    ``None``) on ``FINAL_EPISODES`` final-evaluation episodes."""
    commit = _commit()
    done = {r["key"] for r in read_results(out, repair=True)}
    for name, option_id in _hard_options(options, only, "0/1", ids):
        key = f"{name}/{option_id}"
        if key in done:
            continue
        made = _built_setting(name).environments(
            option_id, observation="paper", reward="paper", scale=None
        )
        assert made is not None, key
        _, (train, _, final) = made
        share = evaluate(follower_policy(train), final, FINAL_EPISODES).success_rate
        append_result(out, {"key": key, "follower": share, "commit": commit})
        print(f"{key}: follower {share:.0%} on {FINAL_EPISODES} episodes", flush=True)


def _commit() -> str | None:
    from sharp_mj.replay.metadata import git_describe

    return git_describe()


def run(
    options: Path,
    results: Path,
    methods: list[str],
    only: list[str] | None,
    shard: str,
    ids: list[str] | None = None,
) -> None:
    torch.set_num_threads(1)
    commit = _commit()  # the code this process runs, whatever is committed while it does
    done = {r["key"] for r in read_results(results, repair=True)}
    for name, option_id in _hard_options(options, only, shard, ids):
        for method in methods:
            key = f"{name}/{option_id}/{method}"
            if key in done:
                continue
            line = run_one(_built_setting(name), option_id, method, commit)
            append_result(results, line)
            print(f"{key}: start {line['start']:.0%}, curve {line['curve']}, "
                  f"delivered {line['delivered']:.0%}, {line['wall_s']:.0f} s", flush=True)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("collect", "run", "starts", "report"))
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS))
    parser.add_argument("--methods", nargs="+", default=["fast", "fast-reference"])
    parser.add_argument("--only", nargs="*", help="settings to run (default: all collected)")
    parser.add_argument("--options", nargs="*", help="option ids to run (default: all)")
    parser.add_argument(
        "--shard", default="0/1", help="i/n: run only every n-th option from the i-th (0-based)"
    )
    parser.add_argument("--dir", type=Path, default=FIXED)
    args = parser.parse_args(argv)
    index, _, count = args.shard.partition("/")
    if not (index.isdigit() and count.isdigit() and int(index) < int(count)):
        parser.error(f"--shard {args.shard}: expected i/n with 0 <= i < n")
    for method in args.methods if args.command == "run" else ():
        try:
            method_profile(method)
        except (AttributeError, ValueError, SharpError) as error:
            parser.error(f"--methods {method}: {error}")
    options, results = args.dir / "options.json", args.dir / "results.jsonl"
    if args.command in ("run", "starts") and not options.exists():
        options = FIXED / "options.json"  # a new results folder learns the fixed set
        if not options.exists():
            parser.error(f"{args.dir / 'options.json'}: no such file (run collect first)")
    if args.command in ("run", "starts"):
        try:
            json.loads(options.read_text())["options"]
        except (ValueError, KeyError, TypeError) as error:
            parser.error(f"{options}: not an options file of collect ({error})")
    if args.command == "collect":
        try:
            collect(args.settings, options)
        except SharpError as error:
            print(f"bench_hard_options.py: error: {error}", file=sys.stderr)
            return 2
    elif args.command == "run":
        run(options, results, args.methods, args.only, args.shard, args.options)
    elif args.command == "starts":
        starts(options, args.dir / "starts.jsonl", args.only, args.options)
    else:
        report(results, args.dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
