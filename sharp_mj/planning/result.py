"""The result every method reports (``sharp solve --method ...``, one line of ``sharp bench``).

SHARP, flat SAC and RRT-replan answer the same question, so they write the same record: whether a
policy was reached within the budget and how long that took, then how its noisy executions went.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.events import NULL_RECORDER, Recorder
from sharp_mj.core.numerics import current as numerics_profile
from sharp_mj.tasks.environment import SharpEnvironment
from sharp_mj.tasks.reach import Status


@dataclass
class SolveResult:
    """What ``sharp solve`` reports (also written as JSON).

    ``status``: ``solved`` (a policy exists and was executed), ``timeout`` (the budget ran out
    first) or ``no_plan`` (the method cannot produce one; ``reason`` says why).

    ``time_to_policy_s`` counts everything from reading the map to a finished policy; the
    ``stage_times_s`` split it (and the executions after it) by stage.
    """

    status: str
    reason: str = ""
    method: str = "sharp"
    success_rate: float = 0.0
    executions: list[dict[str, Any]] = field(default_factory=list)
    mean_steps: float = math.nan
    time_to_policy_s: float = math.nan
    options_in_plan: list[str] = field(default_factory=list)
    options_learned: list[str] = field(default_factory=list)
    options_reused: list[str] = field(default_factory=list)
    options_infeasible: list[str] = field(default_factory=list)
    stage_times_s: dict[str, float] = field(default_factory=dict)
    learning: dict[str, dict[str, Any]] = field(default_factory=dict)
    handovers: dict[str, dict[str, Any]] = field(default_factory=dict)
    # With evaluation workers: the evaluation episodes of options and handovers run here and on
    # the workers (executions of the composed policy not included).
    evaluation_episodes: dict[str, int] = field(default_factory=dict)
    # The floating-point profile the result was computed with: where it is reproducible
    # (sharp_mj.core.numerics, docs/reproducibility.md).
    numerics: dict[str, Any] = field(default_factory=lambda: numerics_profile().as_dict())

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        return json.loads(json.dumps(data, default=float, allow_nan=True))


@dataclass(frozen=True)
class Recovered:
    """One recovery of an execution: after which step, why (``"drift"``, ``"no_progress"``),
    from which abstract state, and the new plan (empty: none was found)."""

    step: int
    reason: str
    state: int
    option_ids: tuple[str, ...]


@dataclass(frozen=True)
class ExecutionResult:
    """Outcome of one execution of a policy on the real task (``recoveries``: where a composed
    policy planned again, :mod:`sharp_mj.planning.composed_policy`)."""

    status: str
    steps: int
    option_sequence: tuple[str, ...]
    final_distance: float
    recoveries: tuple[Recovered, ...] = ()

    @property
    def success(self) -> bool:
        return self.status == Status.REACHED_GOAL.value


class Controller(Protocol):
    """A closed-loop policy on the real task's configuration (what the baselines execute)."""

    def reset(self) -> None: ...

    def action(self, q: NDArray[np.float64]) -> NDArray[np.float64]: ...


def execute_controller(controller: Controller, env: SharpEnvironment) -> ExecutionResult:
    """One episode of ``controller`` on ``env`` (the real task, with its noise)."""
    ts = env.reset()
    controller.reset()
    while not ts.last():
        ts = env.step(controller.action(env.physics.configuration()))
    return ExecutionResult(env.status.value, env.steps, (), env.task.goal.distance(env.physics))


def record_executions(
    result: SolveResult,
    env: SharpEnvironment,
    execute_one: Callable[[SharpEnvironment], ExecutionResult],
    *,
    executions: int,
    recorder: Recorder = NULL_RECORDER,
) -> None:
    """Execute a policy ``executions`` times on the real task ``env`` and store the outcome.

    Every method's executions are the task's episodes 0, 1, ... (the same start perturbations
    and noise for every method), recorded as ``execution`` episodes. Stores the executions, their
    success rate, the mean steps of the successful ones, and ``stage_times_s["execution"]``.
    """
    start = time.monotonic()
    env.set_recorder(recorder, kind="execution")
    env.task.set_next_episode(0)
    runs: Sequence[ExecutionResult] = [execute_one(env) for _ in range(executions)]
    result.executions = [asdict(r) | {"success": r.success} for r in runs]
    successes = [r for r in runs if r.success]
    result.success_rate = len(successes) / max(len(runs), 1)
    result.mean_steps = float(np.mean([r.steps for r in successes])) if successes else math.nan
    result.stage_times_s["execution"] = time.monotonic() - start
