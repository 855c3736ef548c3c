"""Checking each stage of a plan from the states its predecessor hands over.

An option is learned and evaluated from its own start distribution, but in a composed policy it
starts wherever its predecessor hands the robot over. :class:`HandoverChecks` measures every
consecutive pair of a plan once (:func:`~sharp_mj.learning.handover.check_handover`: the
predecessor's arrival states start evaluation episodes of the successor, which is fine-tuned
from them below the criterion), keeps the result and any fine-tuned copy in the library for
that pair, and answers from the library afterwards. docs/option_learning.md, "Handing over
between options", has the rule and its measurements.

The predecessor's arrivals follow the plan: where it hands over as it runs after its own
predecessor (the end states of their pair's check in this solve, or of episodes run from the
upstream option's arrivals where that pair's record came from the library), not where it
arrives when started at rest anywhere in its initiation set. An option handed over at speed
delivers differently from one started at rest, and the handovers of an execution are of the
first kind.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.evaluation import Evaluator
from sharp_mj.learning.handover import ARRIVALS, arrival_states, check_handover
from sharp_mj.learning.library import OptionLibrary, file_sha256
from sharp_mj.learning.policy import load_model, save_model
from sharp_mj.learning.profile import LearningProfile
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from sharp_mj.planning.clock import BudgetExceeded, Clock
from sharp_mj.planning.composed_policy import Stage
from sharp_mj.planning.result import SolveResult
from sharp_mj.tasks.environment import SharpEnvironment

if TYPE_CHECKING:
    from sharp_mj.options.endpoints import AnyAbstraction

# Where each option learned in a solve hands over, by option id: the end states of its final
# evaluation's successful episodes (its own policy's), which a check from it takes instead of
# running the policy again.
Arrivals = dict[str, list[NDArray[np.float64]]]


@dataclass(frozen=True)
class OptionEnvironments:
    """Option environments of one solve: the real task, its abstraction and how the profile's
    policies act (residual or direct, on which observation, within which correction)."""

    env: SharpEnvironment
    abstraction: AnyAbstraction
    prof: LearningProfile

    def make(self, reward: PseudoReward, *, seed: int, **kwargs: Any) -> SharpEnvironment:
        """The option task of ``reward`` (``kwargs``: :func:`make_option_environment`'s)."""
        return make_option_environment(
            self.env,
            self.abstraction,
            reward,
            seed=seed,
            residual=self.prof.action == "residual",
            observation=self.prof.observation,
            residual_scale=self.prof.residual_scale,
            **kwargs,
        )


class HandoverChecks:
    """Each stage of a plan as it takes over from its predecessor.

    Args:
        environments: The solve's option environments.
        library: The option library (the checks' records and fine-tuned copies go there).
        seed: The solve's root seed.
        min_success: A pair below it cannot take over reliably.
        clock: Budget and stage times.
        progress: Called with one-line progress messages.
        evaluator: Runs the checks' evaluations.

    Attributes:
        arrivals: Where the options learned in this solve hand over; the refiner adds each
            option's as it learns it.
        delivered: Where an option hands over after taking over from a predecessor, by
            ``(predecessor, option)``: the end states of that pair's check in this solve, or
            of the option run from the predecessor's arrivals.
    """

    def __init__(
        self,
        *,
        environments: OptionEnvironments,
        library: OptionLibrary,
        seed: int,
        min_success: float,
        clock: Clock,
        progress: Callable[[str], None],
        evaluator: Evaluator,
    ) -> None:
        self.environments = environments
        self.library = library
        self.seed = seed
        self.min_success = min_success
        self.clock = clock
        self.progress = progress
        self.evaluator = evaluator
        self.arrivals: Arrivals = {}
        self.delivered: dict[tuple[str, str], list[NDArray[np.float64]]] = {}

    def stored(self, previous: Stage, stage: Stage) -> Stage:
        """``stage`` as it takes over from ``previous`` by what the library holds: its
        fine-tuned copy where the pair's check made one, else itself (nothing is checked)."""
        entry = self.library.get(stage.option.id)
        record = None if entry is None else entry.handovers.get(previous.option.id)
        if record is None or not record.get("policy_file"):
            return stage
        model = load_model(self.library.root / record["policy_file"])
        return replace(stage, policy=model)  # type: ignore[arg-type]

    def take_over(
        self,
        previous: Stage,
        stage: Stage,
        start_q: np.ndarray,
        result: SolveResult,
        *,
        prof: LearningProfile,
        upstream: Stage | None = None,
    ) -> Stage | None:
        """``stage`` as it takes over from ``previous`` (its fine-tuned copy where one was
        needed, learned with ``prof``), or ``None`` when it cannot take over reliably;
        ``upstream``: the stage ``previous`` took over from in the plan."""
        before, after = previous.option.id, stage.option.id
        record = self.library[after].handovers.get(before)
        if record is None:
            record = self._check(previous, stage, start_q, result, prof=prof, upstream=upstream)
        if record["success_rate"] < self.min_success:
            self.progress(
                f"  {before} -> {after}: handover success {record['success_rate']:.0%}; "
                "replanning without it"
            )
            return None
        if record.get("policy_file"):
            self.arrivals.pop(after, None)  # the copy hands over elsewhere than its own policy
        return self.stored(previous, stage)

    def _arrivals(
        self, previous: Stage, upstream: Stage | None, start_q: np.ndarray
    ) -> list[NDArray[np.float64]]:
        """Where ``previous`` hands over as it runs after ``upstream``: the end states of their
        pair's check in this solve, else of ``previous`` run from ``upstream``'s arrivals (its
        pair was reused from the library); from rest where ``previous`` begins the plan."""
        if upstream is None:
            return self._from_rest(previous, start_q)
        key = (upstream.option.id, previous.option.id)
        if key not in self.delivered:
            handed = self._from_rest(upstream, start_q)
            self.delivered[key] = []
            if handed:
                delivering = self.environments.make(
                    previous.reward,
                    seed=derive_seed(self.seed, f"arrive:{key[0]}>{key[1]}"),
                    arrivals=handed,
                    arrival_share=1.0,
                )
                self.delivered[key] = arrival_states(delivering, previous.policy)
        if len(self.delivered[key]) < ARRIVALS // 2:  # it rarely hands over from there
            return self._from_rest(previous, start_q)
        return self.delivered[key]

    def _from_rest(self, stage: Stage, start_q: np.ndarray) -> list[NDArray[np.float64]]:
        """Where ``stage`` hands over from its own start distribution: its evaluation's end
        states where it was learned in this solve, else those of episodes run now."""
        arrivals = self.arrivals.get(stage.option.id, [])
        if len(arrivals) >= ARRIVALS // 2:
            return arrivals
        delivering = self.environments.make(
            stage.reward,
            seed=derive_seed(self.seed, f"arrive:{stage.option.id}"),
            start_configuration=start_q if stage.option.kind == "initial" else None,
        )
        return arrival_states(delivering, stage.policy)

    def _check(
        self,
        previous: Stage,
        stage: Stage,
        start_q: np.ndarray,
        result: SolveResult,
        *,
        prof: LearningProfile,
        upstream: Stage | None,
    ) -> dict[str, Any]:
        """Check the pair now; its record, stored in the library."""
        self.clock.check()
        t = time.monotonic()
        before, after = previous.option.id, stage.option.id
        arrivals = self._arrivals(previous, upstream, start_q)

        def environment(seed: int, share: float) -> Any:
            return self.environments.make(
                stage.reward, seed=seed, arrivals=arrivals, arrival_share=share
            )

        def report(steps: int, ev: Any) -> None:
            self.progress(
                f"  {before} -> {after}: {steps} SAC steps, success from the handover "
                f"{ev.success_rate:.0%}, {time.monotonic() - self.clock.start:.0f} s elapsed"
            )

        try:
            check = check_handover(
                before,
                after,
                arrivals,
                model=load_model(self.library.root / self.library[after].policy_file),
                environment=environment,
                prof=prof,
                seed=derive_seed(self.seed, f"handover:{before}>{after}"),
                deadline=self.clock.deadline,
                on_evaluation=report,
                evaluator=self.evaluator,
            )
        finally:
            self.clock.timed("handover", t)
        result.handovers[f"{before} > {after}"] = check.summary()
        self.delivered[before, after] = list(check.delivered)
        if check.stopped == "deadline":
            raise BudgetExceeded
        record: dict[str, Any] = {
            "success_rate": check.success_rate,
            "mean_steps": check.mean_steps,
            **check.summary(),
        }
        if check.model is not None:
            path = save_model(check.model, self.library.handover_policy_path(before, after))
            record["policy_file"] = str(path.relative_to(self.library.root))
            record["policy_sha256"] = file_sha256(path)
        self.library.add_handover(after, before, record)
        return record


__all__ = ["Arrivals", "HandoverChecks", "OptionEnvironments"]
