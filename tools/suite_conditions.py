"""Run the test suite under conditions that differ the way machines do, and list every test whose
outcome changes with them.

A test that passes on one machine and fails on another depends on something besides the code: the
number of cores, the load, thread counts, the CPU's floating point. Each condition here runs the
suite as ``make unit`` does (``-m "not slow"``) with one thing changed; the outcomes are read from
pytest's JUnit XML and compared with the plain run's.

    python tools/suite_conditions.py [--out runs/suite_conditions] [--only one-core busy-core]

Writes ``<out>/<condition>.xml`` and ``<out>/summary.json``; exits 1 if any outcome changed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUSY_LOOP = "while True: pass"


@dataclass(frozen=True)
class Condition:
    """One way of running the suite: extra environment, a CPU list, workers, a busy core."""

    name: str
    what: str
    env: dict[str, str] = field(default_factory=dict)
    cpus: str | None = None  # taskset's CPU list for pytest and its workers
    workers: int = 2
    busy_cpu: str | None = None  # a spinning process pinned here meanwhile


CONDITIONS = (
    Condition("plain", "as make unit runs it: 2 workers"),
    Condition("one-core", "2 workers on one core (taskset -c 0)", cpus="0"),
    Condition("busy-core", "2 workers while a process spins on core 1", busy_cpu="1"),
    Condition(
        "omp-2",
        "OMP_NUM_THREADS=2 (torch and OpenBLAS may use two threads)",
        env={"OMP_NUM_THREADS": "2"},
    ),  # fmt: skip
    Condition("workers-1", "one worker (-n 1)", workers=1),
    Condition("workers-3", "three workers on two cores (-n 3)", workers=3),
    Condition(
        "native-numerics",
        "each library's own kernels (SHARP_MJ_NUMERICS=native)",
        env={"SHARP_MJ_NUMERICS": "native"},
    ),  # fmt: skip
)


def outcomes(junit: Path) -> dict[str, str]:
    """``{test id: "passed" | "failed" | "error" | "skipped"}`` from a JUnit XML file."""
    result = {}
    for case in ET.parse(junit).getroot().iter("testcase"):
        name = f"{case.get('classname', '')}::{case.get('name', '')}"
        status = "passed"
        for child in case:
            if child.tag in ("failure", "error", "skipped"):
                status = "failed" if child.tag == "failure" else child.tag
        result[name] = status
    return result


def run(condition: Condition, out: Path) -> tuple[dict[str, str], float]:
    """Run the suite under ``condition``; its outcomes and wall time [s]."""
    junit = out / f"{condition.name}.xml"
    command = [sys.executable, "-m", "pytest", "-q", "-m", "not slow", "-p", "no:cacheprovider"]
    command += ["-n", str(condition.workers), f"--junitxml={junit}"]
    if condition.cpus is not None:
        command = ["taskset", "-c", condition.cpus, *command]
    env = {**os.environ, "OMP_NUM_THREADS": "1", **condition.env}
    busy = None
    if condition.busy_cpu is not None:
        busy = subprocess.Popen(
            ["taskset", "-c", condition.busy_cpu, sys.executable, "-c", BUSY_LOOP]
        )
    t0 = time.perf_counter()
    try:
        subprocess.run(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, check=False)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    return outcomes(junit), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "suite_conditions")
    parser.add_argument("--only", nargs="*", choices=[c.name for c in CONDITIONS])
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    chosen = [
        c for c in CONDITIONS if args.only is None or c.name in args.only or c.name == "plain"
    ]
    summary, reference = [], None
    for condition in chosen:
        result, seconds = run(condition, args.out)
        reference = result if reference is None else reference
        changed = {t: s for t, s in result.items() if reference.get(t, s) != s}
        failed = sorted(t for t, s in result.items() if s in ("failed", "error"))
        summary.append({
            "condition": condition.name, "what": condition.what, "wall_s": round(seconds, 1),
            "tests": len(result), "failed": failed, "changed_from_plain": changed,
        })  # fmt: skip
        print(f"{condition.name:16s} {len(result)} tests, {len(failed)} failed, "
              f"{len(changed)} changed, {seconds:.0f} s")  # fmt: skip
        (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 1 if any(row["changed_from_plain"] or row["failed"] for row in summary) else 0


if __name__ == "__main__":
    sys.exit(main())
