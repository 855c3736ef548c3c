"""SHARP, Algorithm 1: abstraction, options, A*, on-demand option learning, composed policy.

:class:`Solver` runs the algorithm for one task: it builds (or loads) the abstraction of the map,
synthesizes centroid or interface options, plans with A* over them, and refines the plan by
learning every option that the library does not hold yet (first its guide; no guide marks the
option infeasible and triggers a new plan). The task-specific options ``pi_0`` and ``pi_{n+1}``
are learned with the same machinery. The composed policy is then executed a number of times under
the task's noise. Everything learned is kept in the option library, so later tasks on the same map
reuse it, and a run whose budget runs out keeps what it learned.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from sharp_mj.abstraction.planar import Abstraction, build_abstraction
from sharp_mj.abstraction.workspace_abstraction import (
    WorkspaceAbstraction,
    build_workspace_abstraction,
)
from sharp_mj.core.events import (
    NULL_RECORDER,
    AbstractionDescribed,
    PlanComputed,
    Recorder,
)
from sharp_mj.core.exceptions import TaskError
from sharp_mj.learning.evaluation import EvaluationPool, Evaluator, evaluate
from sharp_mj.learning.library import LibraryEntry, OptionLibrary, file_sha256
from sharp_mj.learning.pool import PRIOR_REWARD
from sharp_mj.learning.prior import load_prior, prior_path
from sharp_mj.learning.profile import profile
from sharp_mj.options.arm_guide import (
    ARM_EE_STEP,
    ARM_EPSILON,
    ARM_RADIUS,
    ARM_TARGET_TOLERANCE,
    ArmGuidePlanner,
)
from sharp_mj.options.endpoints import (
    DEFAULT_RADIUS,
    AnyAbstraction,
    Option,
    Region,
    centroid_region,
    final_option,
    initial_option,
    interface_region,
    synthesize_options,
)
from sharp_mj.options.guide import DEFAULT_EPSILON, PlanarGuidePlanner
from sharp_mj.options.termination import HandoverTest, arm_guide_planner
from sharp_mj.planning.composed_policy import ComposedPolicy, Stage, execute
from sharp_mj.planning.costs import (
    RELIABLE_SUCCESS,
    plan_avoiding,
    planning_cost,
    reliability,
    unlearned_estimate,
)
from sharp_mj.planning.high_level_plan import HighLevelPlan, plan_options
from sharp_mj.planning.refinement import BudgetExceeded, Clock, OptionRefiner
from sharp_mj.planning.result import SolveResult, record_executions
from sharp_mj.planning.settings import SolveSettings
from sharp_mj.tasks.environment import SharpEnvironment

Progress = Callable[[str], None]


class Solver:
    """Algorithm 1 for one task.

    Args:
        env: The real task (robot, map, start, goal, noise).
        settings: See :class:`SolveSettings`.
        recorder: Receives events of training, evaluation and execution episodes.
        progress: Called with one-line progress messages.
        abstraction: Use this abstraction instead of predicting one (e.g. hand-made regions).
    """

    def __init__(
        self,
        env: SharpEnvironment,
        settings: SolveSettings,
        *,
        recorder: Recorder = NULL_RECORDER,
        progress: Progress | None = None,
        abstraction: Abstraction | None = None,
    ) -> None:
        self.env = env
        self._given_abstraction = abstraction
        self.settings = settings
        self.recorder = recorder
        self.progress = progress or (lambda message: None)
        self.robot = env.physics.robot
        self.profile = profile(settings.profile)
        if settings.reward is None:
            reward = PRIOR_REWARD if self.profile.prior else "paper"
            settings = self.settings = replace(settings, reward=reward)
        arm = self.robot.kind == "arm"
        if settings.radius is None:
            settings = self.settings = replace(
                settings, radius=ARM_RADIUS if arm else DEFAULT_RADIUS
            )
        if settings.epsilon is None:
            settings = self.settings = replace(
                settings, epsilon=ARM_EPSILON if arm else DEFAULT_EPSILON
            )
        self.prior = (settings.prior or prior_path(self.robot.name)) if self.profile.prior else None
        if self.prior is not None:
            load_prior(self.prior)  # fail now, with the file's name, not after the abstraction
        self.clock = Clock(settings.budget_s)

    # -- the algorithm -----------------------------------------------------------------------
    def solve(self) -> SolveResult:
        self.clock = Clock(self.settings.budget_s)
        world = self.env.physics.world
        occupancy = world.scene.occupancy
        arm = self.robot.kind == "arm"
        if occupancy is None and not arm:
            raise TaskError("this solver handles arms and map-based (navigation) environments")
        t = time.monotonic()
        self.progress("abstraction: predicting critical regions, building the RBVD")
        abstraction: AnyAbstraction
        if self._given_abstraction is not None:
            abstraction = self._given_abstraction
        elif arm:
            abstraction = build_workspace_abstraction(
                robot=self.robot,
                scene=world.scene,
                use_cache=self.settings.use_cache,
                weights=self.settings.weights,
            )
        else:
            assert occupancy is not None
            abstraction = build_abstraction(
                robot=self.robot,
                env=occupancy,
                use_cache=self.settings.use_cache,
                weights=self.settings.weights,
            )
        self.clock.timed("abstraction", t)
        self.abstraction = abstraction
        if isinstance(abstraction, Abstraction):
            self.recorder.emit(
                AbstractionDescribed(
                    abstraction.labels,
                    abstraction.occupancy.resolution,
                    abstraction.occupancy.origin,
                    abstraction.centroids,
                    np.array(list(abstraction.interfaces.values())).reshape(-1, 2),
                )
            )
        t = time.monotonic()
        options = synthesize_options(abstraction, self.settings.options, self.radius)
        self.clock.timed("options", t)
        self.library = OptionLibrary(self._library_folder(abstraction), self._setting(abstraction))
        with ExitStack() as stack:
            pool: EvaluationPool | None = None
            if self.settings.evaluation_workers > 0 and not arm:
                pool = EvaluationPool(
                    self.env, abstraction, workers=self.settings.evaluation_workers
                )
                stack.enter_context(pool)
            result = self._solve(abstraction, options, evaluate if pool is None else pool)
            if pool is not None:
                result.evaluation_episodes = {
                    "here": pool.episodes_here,
                    "on_workers": pool.episodes_on_workers,
                }
            return result

    def _solve(
        self, abstraction: AnyAbstraction, options: list[Option], evaluator: Evaluator
    ) -> SolveResult:
        clock = self.clock
        self.refiner = OptionRefiner(
            env=self.env,
            abstraction=abstraction,
            library=self.library,
            guides=self._guide_planner(abstraction),
            settings=self.settings,
            prof=self.profile,
            clock=clock,
            recorder=self.recorder,
            progress=self.progress,
            prior=self.prior,
            evaluator=evaluator,
        )
        method = "sharp-prior" if self.profile.prior else "sharp"
        result = SolveResult(status="running", method=method)
        try:
            policy = self._refine(options, result)
        except BudgetExceeded:
            result.status = "timeout"
            result.reason = f"the budget of {self.settings.budget_s} s ran out; what was learned is in the library"
            result.stage_times_s = dict(clock.times)
            return result
        if policy is None:
            result.stage_times_s = dict(clock.times)
            return result
        result.time_to_policy_s = time.monotonic() - clock.start
        result.status = "solved"
        result.stage_times_s = dict(clock.times)
        record_executions(
            result,
            self.env,
            lambda env: execute(policy, env),
            executions=self.settings.executions,
            recorder=self.recorder,
        )
        return result

    @property
    def radius(self) -> float:
        """The threshold distance ``t`` in use [m]."""
        return float(self.settings.radius if self.settings.radius is not None else DEFAULT_RADIUS)

    def _guide_planner(self, abstraction: AnyAbstraction) -> PlanarGuidePlanner | ArmGuidePlanner:
        world = self.env.physics.world
        epsilon = float(self.settings.epsilon or 0.0)
        if isinstance(abstraction, WorkspaceAbstraction):
            planner = arm_guide_planner(abstraction, world, epsilon=epsilon)
            planner.pin(self.env.task.start)  # pi_0 starts and pi_{n+1} ends at the task's own
            planner.pin(self.env.task.goal.configuration)
            return planner
        return PlanarGuidePlanner(abstraction, self.robot, world=world, epsilon=epsilon)

    def _refine(self, options: list[Option], result: SolveResult) -> ComposedPolicy | None:
        abstraction = self.abstraction
        start_q = np.asarray(self.env.task.start, dtype=float)
        goal_q = np.asarray(self.env.task.goal.configuration, dtype=float)
        start_p, goal_p = abstraction.position(start_q), abstraction.position(goal_q)
        s_i, s_g = abstraction.alpha(start_q), abstraction.alpha(goal_q)
        if s_i < 0 or s_g < 0:
            result.status, result.reason = (
                "no_plan",
                "start or goal lies outside the abstraction's free space",
            )
            return None
        excluded = {
            k
            for k, e in self.library.items()
            if e.status == "infeasible" or e.success_rate < self.settings.min_success
        }
        step = ARM_EE_STEP if self.robot.kind == "arm" else float(self.robot.step_bound[0])
        replanned: set[str] = set()  # options that called for a new plan (_replan_after)
        avoided: set[str] = set()  # those of them a plan went around
        interfaces = abstraction.interfaces if self.settings.options == "interface" else None
        while True:
            self.clock.check()
            t = time.monotonic()
            learned = {k: e for k, e in self.library.items() if e.status == "learned"}
            costs = {k: planning_cost(e, self.settings.failure_cost) for k, e in learned.items()}
            scale, offset = self._unlearned_estimate(options, learned, step)
            astar = partial(
                plan_options,
                options,
                start_state=s_i,
                goal_state=s_g,
                start_position=start_p,
                goal_position=goal_p,
                costs=costs,
                step_length=step,
                interfaces=interfaces,
                estimate_scale=scale,
                estimate_offset=offset,
            )
            plan = plan_avoiding(astar, excluded, avoided, replanned)
            self.clock.timed("planning", t)
            if plan is None and self._search_again(astar, excluded, result):
                continue
            if plan is None:
                result.status = "no_plan"
                result.reason = (
                    f"no abstract path from state {s_i} to state {s_g} over feasible options"
                )
                return None
            self.recorder.emit(PlanComputed(tuple(o.id for o in plan.options), plan.cost))
            chain = self._chain(plan, start_q, start_p, s_i, goal_p, s_g)
            scaled = f", estimates x{scale:.2f} + {offset:.0f}" if scale > 1.0 or offset else ""
            self.progress(
                f"plan: {' -> '.join(o.id for o in chain)} ({plan.cost:.0f} steps estimated"
                f"{scaled})"
            )
            without_guide = self.refiner.plan_guides(chain, result)
            if without_guide:
                if not all(self._leave_out(o, plan, excluded, result) for o in without_guide):
                    return None
                continue
            if self.settings.workers > 1:
                self.refiner.learn_ahead(chain, start_q, result)
                # What the workers measured decides the next plan before any option of this one
                # is fine-tuned or checked from its predecessor (docs/planning.md).
                if not self._usable_after_learning(chain, plan, excluded, result, replanned):
                    if result.status == "no_plan":
                        return None
                    continue
            stages: list[Stage] = []
            for k, option in enumerate(chain):
                self.progress(f"option {k + 1} of {len(chain)}: {option.id}")
                stage, replan = self._take(option, stages, start_q, result, replanned)
                if replan:
                    break
                if stage is None:
                    if not self._leave_out(option, plan, excluded, result):
                        return None
                    break
                stages.append(stage)
            else:
                result.options_in_plan = [o.id for o in chain]
                settled = HandoverTest.of(self.env.physics.world)
                return ComposedPolicy(stages, abstraction, self.robot, settled=settled)

    def _search_again(
        self, astar: Callable[..., HighLevelPlan | None], excluded: set[str], result: SolveResult
    ) -> bool:
        """With no plan left over the feasible options: search thoroughly for the guides of the
        options, infeasible after an ordinary search, that the best plan with them takes;
        ``False`` where there are none (nothing changed). Those found leave ``excluded``; one not
        found so is not searched again (docs/planning.md). The task's own first and last
        legs are not searched again: a planar one's failure leaves out its neighbouring option,
        which is not infeasible (an arm's legs are always searched thoroughly)."""
        again = {
            k
            for k in excluded
            if (e := self.library.get(k)) is not None
            and e.status == "infeasible"
            and not e.thorough
        }
        plan = astar(excluded=excluded - again) if again else None
        if plan is None:
            return False
        options = [o for o in plan.options if o.id in again]
        excluded -= set(self.refiner.search_again(options, result))
        return True

    def _take(
        self,
        option: Option,
        stages: list[Stage],
        start_q: np.ndarray,
        result: SolveResult,
        replanned: set[str],
    ) -> tuple[Stage | None, bool]:
        """The stage of ``option`` after ``stages`` (``None``: it cannot be refined), and
        whether its measured reliability calls for a new plan first.

        An option learned below :data:`RELIABLE_SUCCESS` calls for the new plan before its
        handover is checked: fine-tuning the pair is wasted where the new plan goes around the
        option (docs/planning.md). Where the new plan keeps the option, the handover is checked
        then.
        """
        # A deferred option is learned once it has had its new plan, or when a plan made with
        # its measured success (an earlier solve's) keeps it.
        learn_deferred = option.id in replanned or option.id not in result.options_learned
        stage = self.refiner.stage(
            option,
            start_q if option.kind == "initial" else None,
            result,
            learn_deferred=learn_deferred,
        )
        if stage is None:
            return None, False
        if self._replan_after(option, result, replanned):
            return stage, True
        if stages and self.settings.handover:
            stage = self.refiner.handover(stages[-1], stage, start_q, result)
        return stage, stage is not None and self._replan_after(option, result, replanned)

    def _usable_after_learning(
        self,
        chain: list[Option],
        plan: HighLevelPlan,
        excluded: set[str],
        result: SolveResult,
        replanned: set[str],
    ) -> bool:
        """Whether ``chain`` stands after its options were learned ahead: ``False`` where one of
        them came out below ``min_success`` (left out) or below :data:`RELIABLE_SUCCESS` (a new
        plan with its measured cost, as :meth:`_replan_after` asks for one learned in turn)."""
        usable = True
        for option in chain:
            entry = self.library.get(option.id)
            if entry is None or entry.status != "learned" or option.id in result.options_reused:
                continue
            if entry.success_rate < self.settings.min_success:
                self.progress(
                    f"  {option.id}: success below {self.settings.min_success:.0%}; "
                    "replanning without it"
                )
                if not self._leave_out(option, plan, excluded, result):
                    return False  # (result: no_plan)
                usable = False
            elif self._replan_after(option, result, replanned):
                usable = False
        return usable

    def _unlearned_estimate(
        self, options: list[Option], learned: dict[str, LibraryEntry], step: float
    ) -> tuple[float, float]:
        if not self.settings.calibrate_estimates:
            return 1.0, 0.0
        return unlearned_estimate(
            options,
            learned,
            step,
            failure_cost=self.settings.failure_cost,
            min_success=self.settings.min_success,
        )

    def _replan_after(self, option: Option, result: SolveResult, replanned: set[str]) -> bool:
        """Whether ``option``, just learned with a reliability below :data:`RELIABLE_SUCCESS`,
        calls for a new plan with its measured cost (once per option; not for the task's own
        first and last legs)."""
        if (
            self.settings.failure_cost <= 0
            or option.kind in ("initial", "final")
            or option.id in replanned
            or option.id not in result.options_learned
            or reliability(self.library[option.id]) >= RELIABLE_SUCCESS
        ):
            return False
        replanned.add(option.id)
        self.progress(
            f"  {option.id}: {reliability(self.library[option.id]):.0%} reliable; "
            "planning again with its measured cost"
        )
        return True

    def _leave_out(
        self, option: Option, plan: HighLevelPlan, excluded: set[str], result: SolveResult
    ) -> bool:
        """Exclude what ``option``, which cannot be refined, blocks from the next plans; when
        nothing can be left out, mark ``result`` ``no_plan`` and return ``False``."""
        blocked = self._blocked_by(option, plan)
        if blocked is None:
            result.status = "no_plan"
            result.reason = f"the task-specific option {option.id} cannot be refined"
            return False
        excluded.add(blocked)
        return True

    @staticmethod
    def _blocked_by(option: Option, plan: HighLevelPlan) -> str | None:
        """The abstract option to leave out when ``option`` cannot be refined: the option itself,
        or for ``pi_0`` / ``pi_{n+1}`` the plan's first / last option (there is then another way
        into or out of the abstract path); ``None`` when nothing can be left out."""
        if option.kind == "initial":
            return plan.options[0].id if plan.options else None
        if option.kind == "final":
            return plan.options[-1].id if plan.options else None
        return option.id

    def _chain(
        self,
        plan: HighLevelPlan,
        start_q: np.ndarray,
        start_p: np.ndarray,
        s_i: int,
        goal_p: np.ndarray,
        s_g: int,
    ) -> list[Option]:
        """``pi_0, o_1..o_n, pi_{n+1}`` for a plan."""
        t = self.radius
        abstraction = self.abstraction
        if plan.options:
            first, last = plan.options[0].initiation, plan.options[-1].termination
        elif self.settings.options == "interface" and plan.nodes:
            node = plan.nodes[0]
            assert isinstance(node, tuple)
            first = last = interface_region(abstraction, int(node[0]), int(node[1]), t)
        elif s_i == s_g:
            first = last = Region(tuple(goal_p.tolist()), self.env.task.goal.tolerance, (s_g,))
        else:
            first = last = centroid_region(abstraction, s_g, t)
        pi_0 = initial_option(start_p, s_i, first, t)
        pi_0 = _renamed(pi_0, f"start[{start_p[0]:.2f},{start_p[1]:.2f}]>{_region_key(first)}")
        chain = [pi_0, *plan.options]
        if s_i == s_g and not plan.options:
            goal_region = Region(tuple(goal_p.tolist()), self.env.task.goal.tolerance, (s_g,))
            chain[0] = _renamed(
                initial_option(start_p, s_i, goal_region, t),
                f"start[{start_p[0]:.2f},{start_p[1]:.2f}]>goal[{goal_p[0]:.2f},{goal_p[1]:.2f}]",
            )
            return chain
        pi_n1 = final_option(last, goal_p, s_g, self.env.task.goal.tolerance)
        chain.append(_renamed(pi_n1, f"{_region_key(last)}>goal[{goal_p[0]:.2f},{goal_p[1]:.2f}]"))
        return chain

    # -- library ---------------------------------------------------------------------------------
    def _setting(self, abstraction: AnyAbstraction) -> dict[str, Any]:
        noise = self.env.task.noise
        return {
            "robot": self.robot.name,
            "abstraction": abstraction.key,
            "noise": {"model": noise.model.name, "delta": noise.delta},
            "options": self.settings.options,
            "radius": self.settings.radius,
            "reward": self.settings.reward,
            "profile": self.settings.profile,
            "epsilon": self.settings.epsilon,
            "termination": "handover-test"  # handover_test.HandoverTest
            if self.robot.kind != "arm"
            else f"arm-target-{ARM_TARGET_TOLERANCE}",
            **({"prior": file_sha256(self.prior)} if self.prior is not None else {}),
        }

    def _library_folder(self, abstraction: AnyAbstraction) -> Path:
        digest = hashlib.sha256(
            json.dumps(self._setting(abstraction), sort_keys=True).encode()
        ).hexdigest()[:12]
        name = self.env.physics.world.scene.name or "map"
        return self.settings.library_dir / f"{self.robot.name}-{name}-{digest}"


def _region_key(region: Region) -> str:
    states = "-".join(str(s) for s in region.states)
    return states + "@" + ",".join(f"{v:.2f}" for v in region.center)


def _renamed(option: Option, new_id: str) -> Option:
    return replace(option, id=new_id)
