"""``sharp bench``: the grid of method x robot x environment x noise x trial x task.

The unit of scheduling is a *chain*: the tasks of one (method, robot, environment, noise, trial)
in task order, so that SHARP reuses the option library of the earlier tasks on the same map, as in
the paper. Chains run in parallel on a local process pool (``workers`` processes, one torch thread
each, so two cores are not oversubscribed) or on a Ray cluster; the runs of one chain run one
after the other. Every finished run is appended as one JSON line to the results file by the
parent process, so a killed benchmark resumes where it stopped: runs already in the file are
skipped (and a line cut short by the kill is dropped and reported).

A :class:`BenchProfile` fixes the budgets (per environment size), the learning profile, the number
of noisy executions, trials and tasks: ``quick`` (a smoke check in minutes), ``standard`` (an
afternoon on a 2-core machine) and ``paper`` (the paper's budgets, 2400 s and 9000 s, five trials).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Final

from sharp_mj.baselines.methods import METHODS
from sharp_mj.core.exceptions import SharpError, UnknownNameError
from sharp_mj.core.validation import check_count
from sharp_mj.learning.ray_backend import RayUnavailableError, start_ray


class BenchError(SharpError, ValueError):
    """A benchmark grid or results file is malformed."""


@dataclass(frozen=True)
class BenchProfile:
    """Budgets and sizes of one benchmark profile.

    Attributes:
        name: Profile name.
        budgets_s: Wall-clock budget per run [s], by environment size tag (``small``,
            ``large``, ``manipulation``).
        learning_profile: SHARP's and flat SAC's learning profile (``None``: the robot kind's,
            and ``fast`` for flat SAC).
        executions: Noisy executions of each computed policy.
        trials: Independent trials (root seeds 0, 1, ...).
        tasks: Task ids per environment.
    """

    name: str
    budgets_s: Mapping[str, float]
    learning_profile: str | None
    executions: int
    trials: int
    tasks: tuple[int, ...]

    def budget_for(self, size: str) -> float:
        if size not in self.budgets_s:
            raise UnknownNameError("environment size", size, self.budgets_s)
        return float(self.budgets_s[size])


BENCH_PROFILES: Final[dict[str, BenchProfile]] = {
    "quick": BenchProfile(
        "quick", {"small": 60.0, "large": 180.0, "manipulation": 60.0}, None, 5, 1, (0, 1)
    ),
    "standard": BenchProfile(
        "standard",
        {"small": 300.0, "large": 1200.0, "manipulation": 300.0},
        None,
        20,
        1,
        (0, 1, 2, 3, 4),
    ),
    "paper": BenchProfile(
        "paper",
        {"small": 2400.0, "large": 9000.0, "manipulation": 2400.0},
        "paper",
        20,
        5,
        (0, 1, 2, 3, 4),
    ),
}


def bench_profile(name: str) -> BenchProfile:
    if name not in BENCH_PROFILES:
        raise UnknownNameError("benchmark profile", name, BENCH_PROFILES)
    return BENCH_PROFILES[name]


@dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    method: str
    robot: str
    env: str
    noise: str  # "default", "<k>x" (k times the robot's default delta) or an absolute delta
    trial: int
    task: int
    budget_s: float
    learning_profile: str | None
    executions: int

    @property
    def key(self) -> str:
        return f"{self.method}/{self.robot}/{self.env}/noise={self.noise}/trial={self.trial}/task={self.task}"

    @property
    def chain(self) -> tuple[str, str, str, str, int]:
        return (self.method, self.robot, self.env, self.noise, self.trial)


def noise_delta(robot: str, noise: str) -> float:
    """The noise delta that a noise level names for ``robot``."""
    from sharp_mj.robots_xml import get_robot

    default = get_robot(robot).default_noise
    text = noise.strip().lower()
    try:
        if text == "default":
            return float(default)
        if text.endswith("x"):
            return float(text[:-1]) * default
        value = float(text)
    except ValueError:
        raise BenchError(
            f"a noise level is 'default', a multiple like '2x' or a delta like '0.5', got {noise!r}"
        ) from None
    if value < 0:
        raise BenchError(f"a noise delta must be >= 0, got {noise!r}")
    return value


def grid(
    *,
    methods: Sequence[str],
    robots: Sequence[str],
    envs: Sequence[str],
    profile: BenchProfile,
    noises: Sequence[str] = ("default",),
    tasks: Sequence[int] | None = None,
    trials: int | None = None,
) -> list[Cell]:
    """The runs of a benchmark, chain by chain, each chain in task order."""
    from sharp_mj.tasks import environment_spec

    for method in methods:
        if method not in METHODS:
            raise UnknownNameError("method", method, METHODS)
    for robot in robots:
        for noise in noises:
            noise_delta(robot, noise)
    if trials is not None:
        check_count("trials", trials, low=1)
    cells = []
    for env in envs:
        spec = environment_spec(env)
        sizes = [t for t in spec.tags if t in profile.budgets_s]
        if not sizes:
            raise BenchError(
                f"environment {env!r} has no size tag among {sorted(profile.budgets_s)}"
            )
        budget = profile.budget_for(sizes[0])
        for robot in robots:
            if robot not in spec.robots:
                raise UnknownNameError(f"robot of environment {env!r}", robot, spec.robots)
            for method in methods:
                for noise in noises:
                    for trial in range(profile.trials if trials is None else trials):
                        for task in profile.tasks if tasks is None else tasks:
                            cells.append(
                                Cell(
                                    method,
                                    robot,
                                    env,
                                    noise,
                                    trial,
                                    int(task),
                                    budget,
                                    profile.learning_profile,
                                    profile.executions,
                                )
                            )
    return cells


# -- results file ------------------------------------------------------------------------------
def read_results(path: Path, *, repair: bool = False) -> list[dict[str, Any]]:
    """The runs in a JSONL results file (none if it does not exist).

    A last line without its newline is what a killed writer leaves: it is dropped (and, with
    ``repair``, cut from the file and appended to ``<file>.damaged``). Any other unreadable line
    is an error naming the file and line.
    """
    if path.is_dir():
        raise BenchError(f"{path}: a folder, where the results file belongs")
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    tail = lines.pop()  # empty when the file ends with a newline
    runs = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            run = json.loads(line)
        except json.JSONDecodeError as error:
            raise BenchError(f"{path}: line {number} is not JSON ({error.msg})") from None
        except UnicodeDecodeError:
            raise BenchError(f"{path}: line {number} is not UTF-8 text") from None
        if not isinstance(run, dict) or "key" not in run:
            raise BenchError(f"{path}: line {number} is not a benchmark run (no 'key')")
        runs.append(run)
    if tail.strip() and repair:
        with path.with_name(path.name + ".damaged").open("ab") as kept:
            kept.write(tail + b"\n")
        with path.open("r+b") as f:
            f.truncate(len(data) - len(tail))
    elif tail.strip():
        warnings.warn(
            f"{path}: its last line is incomplete (a killed writer?), {len(tail)} bytes left out",
            stacklevel=2,
        )
    return runs


def append_result(path: Path, run: Mapping[str, Any]) -> None:
    """Append one run as one line, with one write, flushed to disk."""
    path.parent.mkdir(parents=True, exist_ok=True)
    line = (json.dumps(run, default=float, allow_nan=True) + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line)
        os.fsync(fd)
    finally:
        os.close(fd)


# -- one run -----------------------------------------------------------------------------------
def run_cell(cell: Cell, out_dir: str, record: bool) -> dict[str, Any]:
    """Run one cell (in a worker process) and return its results line."""
    import torch

    from sharp_mj import tasks
    from sharp_mj.baselines import methods
    from sharp_mj.planning.solver import SolveSettings
    from sharp_mj.replay import metadata_for, new_run_id, open_run_recorder

    torch.set_num_threads(1)
    out = Path(out_dir)
    started = time.time()
    env = tasks.load(
        cell.robot,
        cell.env,
        task_kwargs={
            "task_id": cell.task,
            "seed": cell.trial,
            "noise": noise_delta(cell.robot, cell.noise),
        },
    )
    settings = SolveSettings(
        profile=cell.learning_profile,
        budget_s=cell.budget_s,
        executions=cell.executions,
        seed=cell.trial,
        library_dir=out / "library" / f"trial-{cell.trial}",
    )
    run_id = new_run_id(f"{cell.method}-{cell.robot}-{cell.env}-task{cell.task}")
    metadata = metadata_for(env, solver=asdict(cell) | {"key": cell.key}, command="sharp bench")
    with open_run_recorder(
        out / "recordings", run_id, metadata, world=env.physics.world, enabled=record
    ) as recorder:
        result = methods.solve(cell.method, env, settings, recorder=recorder)
        recorder.finish(result.to_json())
    data = result.to_json()
    executions = data.pop("executions")
    statuses: dict[str, int] = {}
    for e in executions:
        statuses[e["status"]] = statuses.get(e["status"], 0) + 1
    return {
        "key": cell.key,
        "commit": metadata["code"]["git"],
        **asdict(cell),
        **data,
        "execution_statuses": statuses,
        "execution_steps": [e["steps"] for e in executions],
        "recording": str(out / "recordings" / run_id) if record else None,
        "started_unix": started,
        "wall_s": time.time() - started,
    }


# -- scheduling --------------------------------------------------------------------------------
@dataclass
class BenchState:
    """What the live view shows."""

    total: int
    finished: int = 0
    skipped: int = 0
    running: dict[str, float] = field(default_factory=dict)  # key -> start time (monotonic)

    @property
    def queued(self) -> int:
        return self.total - self.finished - self.skipped - len(self.running)


def _chains(cells: Sequence[Cell]) -> list[list[Cell]]:
    chains: dict[tuple[str, str, str, str, int], list[Cell]] = {}
    for cell in cells:
        chains.setdefault(cell.chain, []).append(cell)
    return list(chains.values())


class _Backend:
    """Submit runs and wait for any of them: a local process pool or Ray."""

    def __init__(self, kind: str, workers: int, address: str | None) -> None:
        self.kind = kind
        if kind == "local":
            # Fresh interpreters: no torch thread pool or OMPL state inherited from the parent.
            self.pool = ProcessPoolExecutor(
                max_workers=workers, mp_context=multiprocessing.get_context("spawn")
            )
        elif kind == "ray":
            try:
                ray = start_ray(num_cpus=workers, address=address)
            except RayUnavailableError as exc:
                raise BenchError(str(exc)) from None
            self.remote = ray.remote(num_cpus=1)(run_cell)
        else:
            raise UnknownNameError("backend", kind, ("local", "ray"))

    def submit(self, cell: Cell, out_dir: str, record: bool) -> Any:
        if self.kind == "local":
            return self.pool.submit(run_cell, cell, out_dir, record)
        return self.remote.remote(cell, out_dir, record)

    def wait_any(self, handles: Sequence[Any]) -> Iterator[tuple[Any, dict[str, Any]]]:
        if self.kind == "local":
            done, _ = wait(handles, return_when=FIRST_COMPLETED)
            for f in done:
                assert isinstance(f, Future)
                yield f, f.result()
        else:
            import ray

            ready, _ = ray.wait(list(handles), num_returns=1)
            for ref in ready:
                yield ref, ray.get(ref)

    def close(self) -> None:
        if self.kind == "local":
            self.pool.shutdown(cancel_futures=True)


def run_bench(
    cells: Sequence[Cell],
    results: Path,
    *,
    out_dir: Path,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    record: bool = True,
    on_update: Callable[[BenchState, dict[str, Any] | None], None] | None = None,
) -> BenchState:
    """Run every cell not yet in ``results``; append each finished run to it."""
    done = {run["key"] for run in read_results(results, repair=True)}
    state = BenchState(total=len(cells))
    pending = []
    for chain in _chains(cells):
        todo = [c for c in chain if c.key not in done]
        state.skipped += len(chain) - len(todo)
        if todo:
            pending.append(todo)
    notify = on_update or (lambda s, r: None)
    notify(state, None)
    if not pending:
        return state
    slots = max(1, workers)
    runner = _Backend(backend, slots, address)
    waiting = deque(pending)
    inflight: dict[Any, tuple[Cell, list[Cell]]] = {}

    def start(chain: list[Cell]) -> None:
        cell = chain.pop(0)
        inflight[runner.submit(cell, str(out_dir), record)] = (cell, chain)
        state.running[cell.key] = time.monotonic()

    try:
        while waiting and len(inflight) < slots:
            start(waiting.popleft())
        while inflight:
            for handle, line in runner.wait_any(list(inflight)):
                cell, rest = inflight.pop(handle)
                append_result(results, line)
                state.running.pop(cell.key, None)
                state.finished += 1
                notify(state, line)
                if rest:
                    start(rest)  # the chain's next task, after the one it may reuse options of
                elif waiting:
                    start(waiting.popleft())
    finally:
        runner.close()
    return state
