"""Compare the executions of two solves of the same task (``sharp solve --json`` files).

Every method's executions are the task's episodes 0, 1, ... (the same start perturbations and
control noise), so two solves with many executions compare episode by episode. Prints, per pair:
each solve's success (with a 95 % Wilson interval), its mean steps over successful executions
(with the standard error), and the mean of the paired step differences over the episodes both
completed (second minus first, with its standard error).

    python tools/compare_executions.py runs/x100/s2-fast/task1.json runs/x100/s2-prior/task1.json

Several pairs: ``A1 B1 A2 B2 ...``. ``--original`` names, for each file, the solve it extends (with fewer
executions, from the library as it was then): a result whose plan or first executions differ
from it is reported.
"""

from __future__ import annotations

import sharp_mj  # noqa: F401  (first: its portable numerics must precede NumPy and torch)

# isort: split
import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest


def wilson(successes: int, n: int) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate."""
    if n == 0:
        return (math.nan, math.nan)
    interval = binomtest(successes, n).proportion_ci(confidence_level=0.95, method="wilson")
    return (float(interval.low), float(interval.high))


def _steps(result: dict[str, Any]) -> dict[int, int]:
    return {k: int(e["steps"]) for k, e in enumerate(result["executions"]) if e["success"]}


def summary(result: dict[str, Any]) -> str:
    n = len(result["executions"])
    if n == 0:
        return f"no executions ({result.get('status', 'unknown')})"
    steps = np.array(list(_steps(result).values()), dtype=float)
    low, high = wilson(len(steps), n)
    mean = f"{steps.mean():.0f} +- {steps.std(ddof=1) / math.sqrt(len(steps)):.1f}"
    return f"{len(steps)}/{n} ({low:.0%}-{high:.0%}), steps {mean if len(steps) > 1 else '-'}"


def paired(first: dict[str, Any], second: dict[str, Any]) -> str:
    a, b = _steps(first), _steps(second)
    both = sorted(set(a) & set(b))
    if len(both) < 2:
        return "paired: fewer than 2 episodes completed by both"
    d = np.array([b[k] - a[k] for k in both], dtype=float)
    return f"paired step difference {d.mean():+.1f} +- {d.std(ddof=1) / math.sqrt(len(d)):.1f} ({len(d)})"


def same_policy(result: dict[str, Any], original: dict[str, Any]) -> bool:
    """Whether ``result`` has ``original``'s plan and repeats its executions step for step (the
    first ones: executions are the task's episodes 0, 1, ...)."""
    n = len(original["executions"])
    return result["options_in_plan"] == original["options_in_plan"] and [
        (e["success"], e["steps"]) for e in result["executions"][:n]
    ] == [(e["success"], e["steps"]) for e in original["executions"]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="+", help="pairs of sharp solve JSON files")
    parser.add_argument("--original", type=Path, nargs="*", default=[])
    args = parser.parse_args(argv)
    if len(args.results) % 2:
        parser.error("give the results in pairs")
    if args.original and len(args.original) != len(args.results):
        parser.error("--original takes one file per result")
    loaded = [json.loads(p.read_text()) for p in args.results]
    originals = [json.loads(p.read_text()) for p in args.original]
    for k, result in enumerate(loaded):
        if originals and not same_policy(result, originals[k]):
            print(f"{args.results[k]}: not the policy of {args.original[k]}")
    for k in range(0, len(loaded), 2):
        first, second = loaded[k], loaded[k + 1]
        print(f"{args.results[k]} | {args.results[k + 1]}")
        print(f"  {summary(first)} | {summary(second)} | {paired(first, second)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
