"""``sharp bench report``: the paper's figures and a markdown table from a results file.

* ``solved_vs_time_<robot>_<env>_<noise>.png`` (Fig. 2/3): the fraction of runs (tasks x trials)
  whose method reached a policy within time ``t``, per method.
* ``steps_success.png`` (Fig. 4): mean steps of the successful executions per method and
  environment, with the mean success rate of the computed policies printed on each bar.
* ``option_reuse.png`` (Fig. 5): SHARP's options learned and reused per task, per environment.
* ``table.md``: the same numbers, one row per (robot, environment, noise, method), and one row
  per run.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sharp_mj.bench.harness import BenchError
from sharp_mj.core.files import writable_folder

METHOD_ORDER = ("sharp", "sharp-prior", "sac", "rrt-replan", "rrt-replan-paper")
COLOURS = {
    "sharp": "tab:blue",
    "sharp-prior": "tab:purple",
    "sac": "tab:orange",
    "rrt-replan": "tab:green",
    "rrt-replan-paper": "tab:olive",
}


def _group(runs: Iterable[Mapping[str, Any]], *keys: str) -> dict[tuple[Any, ...], list[Any]]:
    groups: dict[tuple[Any, ...], list[Any]] = {}
    for run in runs:
        groups.setdefault(tuple(run[k] for k in keys), []).append(run)
    return groups


def _methods(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    present = {r["method"] for r in runs}
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def _solved(run: Mapping[str, Any]) -> bool:
    return run.get("status") == "solved"


def summary_rows(runs: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (robot, env, noise, method): the aggregate numbers of the report."""
    rows = []
    for (robot, env, noise, method), group in sorted(
        _group(runs, "robot", "env", "noise", "method").items(),
        key=lambda kv: (kv[0][0], kv[0][1], noise_order(kv[0][2]), _rank(kv[0][3])),
    ):
        solved = [r for r in group if _solved(r)]
        times = [float(r["time_to_policy_s"]) for r in solved]
        rates = [float(r["success_rate"]) for r in solved]
        steps = [float(r["mean_steps"]) for r in solved if _finite(r.get("mean_steps"))]
        rows.append(
            {
                "robot": robot,
                "env": env,
                "noise": noise,
                "method": method,
                "runs": len(group),
                "solved": len(solved),
                "median_time_to_policy_s": float(np.median(times)) if times else math.nan,
                "total_time_s": float(sum(float(r.get("wall_s", 0.0)) for r in group)),
                "mean_success_rate": float(np.mean(rates)) if rates else math.nan,
                "mean_steps": float(np.mean(steps)) if steps else math.nan,
                "options_learned": sum(len(r.get("options_learned", [])) for r in group),
                "options_reused": sum(len(r.get("options_reused", [])) for r in group),
            }
        )
    return rows


def noise_order(noise: Any) -> float:
    """Sort key of a noise level: ``0x`` < ``default`` (``1x``) < ``2x``; deltas after those."""
    text = str(noise).lower()
    if text == "default":
        return 1.0
    try:
        return float(text[:-1]) if text.endswith("x") else 1000.0 + float(text)
    except ValueError:
        return 2000.0


def _rank(method: str) -> int:
    return METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER)


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def _fmt(value: float, pattern: str) -> str:
    return "-" if not _finite(value) else pattern.format(value)


def summary_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The markdown lines of one row per (robot, env, noise, method)."""
    lines = [
        "| robot | env | noise | method | solved | median time to policy [s] | "
        "success rate (solved) | mean steps (successful) | options learned / reused |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in summary_rows(runs):
        options = (
            f"{row['options_learned']} / {row['options_reused']}"
            if row["method"] in ("sharp", "sharp-prior")
            else ""
        )
        lines.append(
            f"| {row['robot']} | {row['env']} | {row['noise']} | {row['method']} | "
            f"{row['solved']}/{row['runs']} | {_fmt(row['median_time_to_policy_s'], '{:.1f}')} | "
            f"{_fmt(row['mean_success_rate'], '{:.0%}')} | {_fmt(row['mean_steps'], '{:.0f}')} | "
            f"{options} |"
        )
    return lines


def markdown_table(runs: Sequence[Mapping[str, Any]]) -> str:
    """The summary table, then one row per run."""
    lines = summary_table(runs)
    lines += [
        "",
        "| run | status | time to policy [s] | success rate | mean steps | wall [s] | reason |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(runs, key=lambda r: r["key"]):
        lines.append(
            f"| {r['key']} | {r['status']} | {_fmt(r.get('time_to_policy_s', math.nan), '{:.1f}')} "
            f"| {_fmt(r.get('success_rate', math.nan), '{:.0%}') if _solved(r) else '-'} "
            f"| {_fmt(r.get('mean_steps', math.nan), '{:.0f}')} | {_fmt(r.get('wall_s', math.nan), '{:.0f}')} "
            f"| {r.get('reason', '')} |"
        )
    return "\n".join(lines) + "\n"


def _plot_solved_vs_time(runs: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    paths = []
    for (robot, env, noise), group in sorted(
        _group(runs, "robot", "env", "noise").items(), key=lambda kv: str(kv[0])
    ):
        budget = max(float(r.get("budget_s", 0.0)) for r in group)
        fig, ax = plt.subplots(figsize=(5, 3.5))
        for method in _methods(group):
            mine = [r for r in group if r["method"] == method]
            times = sorted(float(r["time_to_policy_s"]) for r in mine if _solved(r))
            xs = [0.0, *times, budget]
            ys = [0.0, *[(k + 1) / len(mine) for k in range(len(times))], len(times) / len(mine)]
            ax.step(xs, ys, where="post", label=method, color=COLOURS.get(method))
        ax.set_xlabel("time [s]")
        ax.set_ylabel("fraction of tasks solved")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlim(0.0, budget)
        ax.set_title(f"{robot} on {env.upper()} (noise {noise})")
        ax.legend(loc="lower right")
        fig.tight_layout()
        path = out / f"solved_vs_time_{robot}_{env}_{noise}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _plot_steps_success(runs: Sequence[Mapping[str, Any]], out: Path) -> Path:
    import matplotlib.pyplot as plt

    rows = summary_rows(runs)
    groups = sorted(
        {(r["robot"], r["env"], r["noise"]) for r in rows},
        key=lambda g: (g[0], g[1], noise_order(g[2])),
    )
    methods = _methods(runs)
    width = 0.8 / max(len(methods), 1)
    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(groups)), 3.8))
    labelled: set[str] = set()
    for k, method in enumerate(methods):
        for g, group in enumerate(groups):
            row = next(
                (
                    r
                    for r in rows
                    if (r["robot"], r["env"], r["noise"]) == group and r["method"] == method
                ),
                None,
            )
            if row is None:
                continue
            x = g + (k - (len(methods) - 1) / 2) * width
            height = row["mean_steps"] if _finite(row["mean_steps"]) else 0.0
            label = None if method in labelled else method
            labelled.add(method)
            ax.bar(x, height, width, color=COLOURS.get(method), label=label)
            rate = row["mean_success_rate"]
            ax.text(x, height, _fmt(rate, "{:.0%}"), ha="center", va="bottom", fontsize=7)
    ax.set_xticks(
        range(len(groups)), [f"{r} {e.upper()}\nnoise {n}" for r, e, n in groups], fontsize=8
    )
    ax.set_ylabel("mean steps of successful executions")
    ax.set_title("steps (bars) and success rate of computed policies (labels)")
    ax.legend()
    fig.tight_layout()
    path = out / "steps_success.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_option_reuse(runs: Sequence[Mapping[str, Any]], out: Path) -> Path | None:
    import matplotlib.pyplot as plt

    sharp = [r for r in runs if r["method"] == "sharp"]
    if not sharp:
        return None
    groups = _group(sharp, "robot", "env", "noise")
    fig, axes = plt.subplots(1, len(groups), figsize=(3.2 * len(groups), 3.2), squeeze=False)
    for ax, ((robot, env, noise), group) in zip(
        axes[0], sorted(groups.items(), key=lambda kv: str(kv[0])), strict=True
    ):
        tasks = sorted({r["task"] for r in group})
        learned = [
            np.mean([len(r.get("options_learned", [])) for r in group if r["task"] == t])
            for t in tasks
        ]
        reused = [
            np.mean([len(r.get("options_reused", [])) for r in group if r["task"] == t])
            for t in tasks
        ]
        ax.bar(tasks, learned, label="learned", color="tab:red")
        ax.bar(tasks, reused, bottom=learned, label="reused", color="tab:gray")
        ax.set_xlabel("task (in order)")
        ax.set_ylabel("options")
        ax.set_title(f"{robot} {env.upper()} (noise {noise})", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "option_reuse.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(runs: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    """Write the plots and ``table.md`` for ``runs`` under ``out``; the files written."""
    if not runs:
        raise BenchError("the results file holds no runs")
    for number, run in enumerate(runs, start=1):
        missing = [
            k for k in ("key", "method", "robot", "env", "noise", "task", "status") if k not in run
        ]
        if missing:
            raise BenchError(f"run {number} ({run.get('key', '?')}) lacks {', '.join(missing)}")
    import matplotlib

    matplotlib.use("Agg")
    writable_folder(out, "report")
    paths = _plot_solved_vs_time(runs, out)
    paths.append(_plot_steps_success(runs, out))
    reuse = _plot_option_reuse(runs, out)
    if reuse is not None:
        paths.append(reuse)
    table = out / "table.md"
    table.write_text(markdown_table(runs))
    paths.append(table)
    return paths
