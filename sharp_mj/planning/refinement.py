"""Refining the options of a plan (Alg. 1 lines 16-24): reuse, or guide and learning.

:class:`OptionRefiner` turns one abstract (or task-specific) option into a stage of the composed
policy: from the option library when it holds the option, otherwise by its guide (planned by
:class:`~sharp_mj.planning.guide_search.GuideSearch`; none marks it infeasible) and learning its
policy, here or, for several options of a plan at once, on worker processes
(:mod:`sharp_mj.learning.jobs`). Each stage is then checked from the states its predecessor hands
over (:mod:`sharp_mj.planning.handover_checks`, which takes the arrivals of the options learned
here). Everything it learns goes to the library at once, so a run whose budget runs out keeps it.
The module runs past 400 lines because a learned option's record (library entry, result,
arrivals, deferred evaluation) is written in one place for the sequential and the concurrent path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sharp_mj.core.events import Recorder
from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.evaluation import Evaluator, evaluate
from sharp_mj.learning.jobs import (
    LearningJob,
    WorkerSetup,
    learn_concurrently,
    learn_planned_option,
    origin,
    prior_starts,
)
from sharp_mj.learning.library import LibraryEntry, OptionLibrary, file_sha256
from sharp_mj.learning.policy import Evaluation, LearningResult, load_model, save_model
from sharp_mj.learning.pool import PRIOR_DRIFT_PENALTY, PRIOR_TERMINATION_REWARD
from sharp_mj.learning.profile import LearningProfile
from sharp_mj.options.endpoints import Option
from sharp_mj.options.guide import Guide, GuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.planning.clock import BudgetExceeded, Clock
from sharp_mj.planning.composed_policy import Stage
from sharp_mj.planning.costs import own_estimate
from sharp_mj.planning.guide_search import GuideSearch, endpoints
from sharp_mj.planning.handover_checks import HandoverChecks, OptionEnvironments
from sharp_mj.planning.reliability import episodes_to_show
from sharp_mj.planning.result import SolveResult
from sharp_mj.tasks.environment import SharpEnvironment

if TYPE_CHECKING:
    from sharp_mj.options.endpoints import AnyAbstraction
    from sharp_mj.planning.settings import SolveSettings


class OptionRefiner:
    """Stages of the composed policy for the options of one task's plans.

    Args:
        env: The real task.
        abstraction: Its abstraction.
        library: The option library of the setting.
        guides: The guide planner.
        settings: The solver's settings.
        prof: The learning profile.
        clock: Budget and stage times.
        recorder: Receives the events of learning and evaluation episodes.
        progress: Called with one-line progress messages.
        prior: The option prior every new option starts from (``None``: from scratch).
        evaluator: Runs the evaluations of options and handovers (in this process by default).
    """

    def __init__(
        self,
        *,
        env: SharpEnvironment,
        abstraction: AnyAbstraction,
        library: OptionLibrary,
        guides: GuidePlanner,
        settings: SolveSettings,
        prof: LearningProfile,
        clock: Clock,
        recorder: Recorder,
        progress: Callable[[str], None],
        prior: Path | None = None,
        evaluator: Evaluator = evaluate,
    ) -> None:
        self.env = env
        self.evaluator = evaluator
        self.abstraction = abstraction
        self.library = library
        self.search = GuideSearch(
            guides, library, seed=settings.seed, clock=clock, recorder=recorder, progress=progress
        )
        self.settings = settings
        self.profile = prof
        self.clock = clock
        self.recorder = recorder
        self.progress = progress
        self.robot = env.physics.robot
        self._residual = prof.action == "residual"
        self._observation = prof.observation
        self.environments = OptionEnvironments(env, abstraction, prof)
        # The option pseudo-reward's variant (the solver resolves None) and, for options that
        # start from a prior, the prior's r_t and r_p, so that its critics fit from the start.
        self.reward_kwargs: dict[str, Any] = {"variant": settings.reward or "paper"}
        if prior is not None:
            self.reward_kwargs.update(r_t=PRIOR_TERMINATION_REWARD, r_p=PRIOR_DRIFT_PENALTY)
        self.prior = prior
        self.handovers = HandoverChecks(
            environments=self.environments,
            library=library,
            seed=settings.seed,
            min_success=settings.min_success,
            clock=clock,
            progress=progress,
            evaluator=evaluator,
        )
        # The evaluation of each option deferred in this solve: SAC starts from it once a plan
        # keeps the option, without evaluating the same policy on the same episodes again.
        self._deferred: dict[str, Evaluation] = {}

    # -- one option: reuse, or guide + learn ----------------------------------------------------
    def stage(
        self,
        option: Option,
        start_q: np.ndarray | None,
        result: SolveResult,
        *,
        learn_deferred: bool = True,
        target: float | None = None,
    ) -> Stage | None:
        """The option's stage: from the library, or guided and learned now (``None``: no
        guide, or no policy that succeeds at least ``min_success``). An option whose SAC was
        deferred (``LibraryEntry.deferred``) is learned from its stored policy when
        ``learn_deferred``, else used as it is. ``target``: the success its learning stops at,
        where above the profile's criterion (a plan's leg target)."""
        entry = self.library.get(option.id)
        if entry is not None and (
            entry.status == "infeasible" or entry.success_rate < self.settings.min_success
        ):
            return None  # known from an earlier attempt: no guide, or no reliable policy
        initial_model, start_evaluation = None, None
        if entry is not None and entry.status == "learned":
            stored = self.stored_stage(option, entry)
            if not (entry.deferred and learn_deferred):
                if option.id not in result.options_reused + result.options_learned:
                    result.options_reused.append(option.id)
                return stored
            self.progress(
                f"  {option.id}: kept by the plan at {entry.success_rate:.0%}; learning it"
            )
            reward, planned, initial_model = stored.reward, stored.reward.guide, stored.policy
            start_evaluation = self._deferred.pop(option.id, None)
        else:
            self.clock.check()
            found = self.guide(option, result)
            if found is None:
                return None
            planned = found
            reward = PseudoReward(option, planned, **self.reward_kwargs)
        learned = self._learn(
            option,
            reward,
            start_q,
            initial_model=initial_model,
            start_evaluation=start_evaluation,
            prof=self._held_to(target),
        )
        path = save_model(learned.model, self.library.policy_path(option.id))
        how = origin(learned, from_prior=self.prior is not None, prof=self.profile)
        self._record_learned(
            option, planned, path, learned.evaluation, learned.steps, learned.wall_time_s,
            learned.stopped, result, how if entry is None or learned.steps else entry.origin,
            learned.evaluations,
        )  # fmt: skip
        if learned.stopped == "deadline":
            raise BudgetExceeded
        if learned.evaluation.success_rate < self.settings.min_success:
            self.progress(
                f"  {option.id}: success below {self.settings.min_success:.0%}; replanning without it"
            )
            return None
        return Stage(
            option,
            reward,
            learned.model,  # type: ignore[arg-type]
            residual=self._residual,
            observation=self._observation,
            residual_scale=self.profile.residual_scale,
        )

    def stored_stage(self, option: Option, entry: LibraryEntry) -> Stage:
        """The stage of an option the library holds as learned: its stored guide and policy."""
        guide = Guide(
            option.id,
            np.asarray(entry.guide),
            float("nan"),
            0.0,
            configurations=(
                np.asarray(entry.guide_configurations) if entry.guide_configurations else None
            ),
        )
        return Stage(
            option,
            PseudoReward(option, guide, **self.reward_kwargs),
            load_model(self.library.root / entry.policy_file),  # type: ignore[arg-type]
            residual=self._residual,
            observation=self._observation,
            residual_scale=self.profile.residual_scale,
        )

    def stored_handover(self, previous: Stage, stage: Stage) -> Stage:
        """See :meth:`HandoverChecks.stored`."""
        return self.handovers.stored(previous, stage)

    # -- guides: planned by the guide search, which the replanning rules ask too --------------
    def plan_guides(self, chain: list[Option], result: SolveResult) -> list[Option]:
        """See :meth:`GuideSearch.plan_guides`."""
        return self.search.plan_guides(chain, result)

    def search_again(self, options: list[Option], result: SolveResult) -> list[str]:
        """See :meth:`GuideSearch.search_again`."""
        return self.search.search_again(options, result)

    def guide(self, option: Option, result: SolveResult, *, thorough: bool = False) -> Guide | None:
        """See :meth:`GuideSearch.guide`."""
        return self.search.guide(option, result, thorough=thorough)

    @property
    def guides(self) -> GuidePlanner:
        """The guide planner."""
        return self.search.planner

    @guides.setter
    def guides(self, planner: GuidePlanner) -> None:
        self.search.planner = planner

    def _record_learned(
        self,
        option: Option,
        guide: Guide,
        path: Path,
        ev: Evaluation,
        steps: int,
        wall_time_s: float,
        stopped: str,
        result: SolveResult,
        how: str,
        evaluations: Sequence[tuple[int, float, float]] = (),
    ) -> None:
        """Add a learned option (its policy already at ``path``, ``how`` its origin) to the
        library and the result; ``evaluations``: ``(SAC steps, success, mean return)`` of each
        evaluation while it was learned, the starting policy's first."""
        cost = (
            ev.mean_steps
            if np.isfinite(ev.mean_steps)
            else option.euclidean_cost / self.robot.step_bound[0] * 10
        )
        self.library.add(
            LibraryEntry(
                option.id,
                "learned",
                endpoints=endpoints(option),
                guide=guide.points.tolist(),
                guide_configurations=(
                    [] if guide.configurations is None else guide.configurations.tolist()
                ),
                cost=float(cost),
                success_rate=ev.success_rate,
                episodes=ev.episodes,
                training_steps=steps,
                training_time_s=wall_time_s,
                policy_file=str(path.relative_to(self.library.root)),
                policy_sha256=file_sha256(path),
                origin=how,
                deferred=stopped == "deferred",
            )
        )
        self.handovers.arrivals[option.id] = list(ev.arrivals)
        if stopped == "deferred":
            self._deferred[option.id] = ev
        record = {
            "steps": steps,
            "time_s": wall_time_s,
            "success_rate": ev.success_rate,
            "mean_steps": ev.mean_steps,
            "stopped": stopped,
            "guide_length_m": guide.length,
            "origin": how,
            "evaluations": [[int(n), float(success)] for n, success, _ in evaluations],
        }
        earlier = result.learning.get(option.id)
        if earlier is not None:  # learned after its deferral in this solve
            record["time_s"] += earlier["time_s"]
            record["guide_length_m"] = earlier["guide_length_m"]
            record["success_when_deferred"] = earlier["success_rate"]
        if option.id not in result.options_learned:
            result.options_learned.append(option.id)
        result.learning[option.id] = record
        self.progress(
            f"  {option.id}: {how.replace('_', '-')} in {steps} SAC steps, {wall_time_s:.0f} s, "
            f"evaluation success {ev.success_rate:.0%} ({stopped})"
        )

    # -- handover from the previous option ----------------------------------------------------
    def handover(
        self,
        previous: Stage,
        stage: Stage,
        start_q: np.ndarray,
        result: SolveResult,
        *,
        target: float | None = None,
        upstream: Stage | None = None,
    ) -> Stage | None:
        """``stage`` as it takes over from ``previous`` (:meth:`HandoverChecks.take_over`, which
        ``upstream`` handed over to), any fine-tuning held to ``target`` as in :meth:`stage`."""
        return self.handovers.take_over(
            previous, stage, start_q, result, prof=self._held_to(target), upstream=upstream
        )

    def _held_to(self, target: float | None) -> LearningProfile:
        """The profile, its success criterion raised to ``target`` where that is higher."""
        prof = self.profile
        if target is None or prof.stop_on != "success" or target <= prof.threshold:
            return prof
        return replace(prof, threshold=target)

    def evaluate_further(self, stage: Stage, start_q: np.ndarray | None, target: float) -> None:
        """Evaluate the library's policy of ``stage`` on more (fresh) episodes where its
        evaluation falls short of showing ``target`` only for want of episodes: its success is
        at or above ``target``, its estimate's mean below, and fewer than
        ``settings.max_evaluation_episodes`` episodes were run (docs/planning.md)."""
        option = stage.option
        entry = self.library[option.id]
        have = own_estimate(entry)
        if entry.deferred or entry.success_rate < target or have.mean >= target:
            return
        wanted = min(episodes_to_show(target), self.settings.max_evaluation_episodes)
        if have.episodes >= wanted:
            return
        self.clock.check()
        t = time.monotonic()
        env = self.environments.make(
            stage.reward,
            seed=derive_seed(self.settings.seed, f"evaluate:{option.id}:{have.episodes}"),
            start_configuration=start_q,
        )
        try:
            more = self.evaluator(stage.policy, env, wanted - have.episodes)
        finally:
            self.clock.timed("evaluation", t)
        stored = Evaluation(have.episodes, entry.success_rate, math.nan, entry.cost, {})
        pooled = stored.pooled_with(more)
        cost = pooled.mean_steps if np.isfinite(pooled.mean_steps) else entry.cost
        self.library.add(
            replace(
                entry,
                success_rate=pooled.success_rate,
                episodes=pooled.episodes,
                cost=float(cost),
            )
        )
        shown = own_estimate(self.library[option.id])
        self.progress(
            f"  {option.id}: {shown.successes} of {shown.episodes} evaluation episodes succeed "
            f"(estimate {shown.mean:.1%}, target {target:.1%})"
        )

    def _defer_from(self, option: Option) -> float | None:
        """From which start success the option's SAC waits for a new plan (``None``: never;
        only an option whose result can call for one: ``Replanning.replan_after``)."""
        if (
            not self.settings.defer_learning
            or self.settings.failure_cost <= 0
            or option.kind in ("initial", "final")
        ):
            return None
        return self.settings.min_success

    def _learn(
        self,
        option: Option,
        reward: PseudoReward,
        start_q: np.ndarray | None,
        *,
        initial_model: Any = None,
        start_evaluation: Evaluation | None = None,
        prof: LearningProfile | None = None,
    ) -> LearningResult:
        """Learn the option: from its starting policies, or (a deferred option) from
        ``initial_model`` (its evaluation ``start_evaluation`` where known), at once, with
        ``prof`` (the solve's profile by default)."""
        t = time.monotonic()

        def report(steps: int, ev: Any) -> None:
            elapsed = time.monotonic() - self.clock.start
            outcomes = ", ".join(f"{k} {v}" for k, v in sorted(ev.statuses.items()))
            self.progress(
                f"  {option.id}: {steps} SAC steps, evaluation success {ev.success_rate:.0%} "
                f"({outcomes}), {elapsed:.0f} s elapsed"
            )

        try:
            return learn_planned_option(
                self.env,
                self.abstraction,
                reward,
                prof=prof or self.profile,
                seed=derive_seed(self.settings.seed, f"learn:{option.id}"),
                start_configuration=start_q,
                **(
                    prior_starts(self.prior, prior_first=self.profile.prior_first)
                    if initial_model is None
                    else {"initial_model": initial_model}
                ),
                deadline=self.clock.deadline,
                recorder=self.recorder,
                on_evaluation=report,
                evaluator=self.evaluator,
                defer_from=None if initial_model is not None else self._defer_from(option),
                start_evaluation=start_evaluation,
            )
        finally:
            self.clock.timed("learning", t)

    def learn_ahead(self, chain: list[Option], start_q: np.ndarray, result: SolveResult) -> None:
        """Learn the chain's options that the library lacks on ``settings.workers`` processes
        (the sequential pass then finds them in the library)."""
        jobs = []
        for option in chain:
            if option.id in self.library:
                continue
            self.clock.check()
            guide = self.guide(option, result)
            if guide is None:
                continue
            jobs.append(
                LearningJob(
                    option,
                    guide,
                    derive_seed(self.settings.seed, f"learn:{option.id}"),
                    self.library.policy_path(option.id),
                    tuple(start_q.tolist()) if option.kind == "initial" else None,
                    self._defer_from(option),
                )
            )
        if len(jobs) < 2:
            return  # nothing to gain: the sequential pass learns it with progress reports
        workers = min(self.settings.workers, len(jobs))
        self.progress(f"learning {len(jobs)} options on {workers} processes")
        setup = WorkerSetup(
            dict(self.env.description),
            self.abstraction,
            self.profile,
            self.reward_kwargs,
            self.clock.deadline,
            self.prior,
        )
        by_id = {job.option.id: job for job in jobs}
        t = time.monotonic()
        try:
            done = learn_concurrently(
                setup,
                jobs,
                workers=workers,
                backend=self.settings.backend,
                address=self.settings.ray_address,
                on_result=lambda r: self.progress(
                    f"  {r.option_id}: finished in a worker, {r.steps} SAC steps, "
                    f"evaluation success {r.evaluation.success_rate:.0%}, "
                    f"{time.monotonic() - self.clock.start:.0f} s elapsed"
                ),
            )
        finally:
            self.clock.timed("learning", t)
        for learned in done:
            job = by_id[learned.option_id]
            self._record_learned(
                job.option, job.guide, learned.policy_path, learned.evaluation, learned.steps,
                learned.wall_time_s, learned.stopped, result, learned.origin, learned.evaluations,
            )  # fmt: skip
        if any(learned.stopped == "deadline" for learned in done):
            raise BudgetExceeded
