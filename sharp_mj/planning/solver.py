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
from numpy.typing import NDArray

from sharp_mj.abstraction.planar import Abstraction
from sharp_mj.core.events import (
    NULL_RECORDER,
    AbstractionDescribed,
    PlanComputed,
    Recorder,
)
from sharp_mj.learning.evaluation import EvaluationPool, Evaluator, evaluate
from sharp_mj.learning.library import OptionLibrary, file_sha256
from sharp_mj.learning.pool import PRIOR_REWARD
from sharp_mj.learning.prior import load_prior, prior_path
from sharp_mj.learning.profile import profile
from sharp_mj.options.endpoints import (
    DEFAULT_RADIUS,
    AnyAbstraction,
    Option,
    synthesize_options,
)
from sharp_mj.options.kinds import default_profile, kind_of
from sharp_mj.options.termination import HandoverTest
from sharp_mj.planning.chain import TaskLegs, first_leg_id, last_leg_id, task_chain
from sharp_mj.planning.clock import BudgetExceeded, Clock
from sharp_mj.planning.composed_policy import ComposedPolicy, Stage, execute
from sharp_mj.planning.costs import (
    planning_cost,
)
from sharp_mj.planning.high_level_plan import PlanEnds, plan_options
from sharp_mj.planning.recovery import LibraryRecovery
from sharp_mj.planning.refinement import OptionRefiner
from sharp_mj.planning.replanning import Replanning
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
        self.kind = kind_of(self.robot)
        self.profile = profile(settings.profile or default_profile(self.robot))
        settings = self.settings = replace(settings, profile=self.profile.name)
        if settings.reward is None:
            reward = self.profile.reward or (PRIOR_REWARD if self.profile.prior else "paper")
            settings = self.settings = replace(settings, reward=reward)
        if settings.radius is None:
            settings = self.settings = replace(settings, radius=self.kind.radius)
        if settings.epsilon is None:
            settings = self.settings = replace(settings, epsilon=self.kind.epsilon)
        self.prior = (settings.prior or prior_path(self.robot.name)) if self.profile.prior else None
        if self.prior is not None:
            load_prior(self.prior)  # fail now, with the file's name, not after the abstraction
        self.clock = Clock(settings.budget_s)
        self.options: list[Option] = []  # the abstraction's options, once solve() made them
        self.policy: ComposedPolicy | None = None  # the composed policy of the last solve()

    # -- the algorithm -----------------------------------------------------------------------
    def solve(self) -> SolveResult:
        self.clock = Clock(self.settings.budget_s)
        world = self.env.physics.world
        t = time.monotonic()
        self.progress("abstraction: predicting critical regions, building the RBVD")
        abstraction: AnyAbstraction
        if self._given_abstraction is not None:
            abstraction = self._given_abstraction
        else:
            abstraction = self.kind.build_abstraction(
                world, self.robot, use_cache=self.settings.use_cache, weights=self.settings.weights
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
        options = self.options = synthesize_options(abstraction, self.settings.options, self.radius)
        self.clock.timed("options", t)
        self.library = OptionLibrary(
            self.library_folder(abstraction), self.library_setting(abstraction)
        )
        with ExitStack() as stack:
            pool: EvaluationPool | None = None
            if self.settings.evaluation_workers > 0 and self.kind.workers_evaluate:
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
            guides=self.kind.guide_planner(
                abstraction,
                self.env.physics.world,
                self.robot,
                epsilon=float(self.settings.epsilon or 0.0),
                start=self.env.task.start,
                goal=self.env.task.goal.configuration,
            ),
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
        self.policy = policy
        result.time_to_policy_s = time.monotonic() - clock.start
        result.status = "solved"
        result.stage_times_s = dict(clock.times)
        recovery = self.recovery() if self.settings.recoveries > 0 else None
        record_executions(
            result,
            self.env,
            lambda env: execute(policy, env, recovery=recovery),
            executions=self.settings.executions,
            recorder=self.recorder,
        )
        return result

    def recovery(self) -> LibraryRecovery:
        """What the executions plan again with (``settings.recoveries`` times at most each),
        over the options of the last :meth:`solve`."""
        return LibraryRecovery(
            options=self.options,
            legs=self._task_legs(),
            goal=np.asarray(self.env.task.goal.configuration, dtype=float),
            refiner=self.refiner,
            kind=self.kind,
            limit=self.settings.recoveries,
            min_success=self.settings.min_success,
            failure_cost=self.settings.failure_cost,
            seed=self.settings.seed,
            recorder=self.recorder,
        )

    @property
    def radius(self) -> float:
        """The threshold distance ``t`` in use [m]."""
        return float(self.settings.radius if self.settings.radius is not None else DEFAULT_RADIUS)

    def _refine(self, options: list[Option], result: SolveResult) -> ComposedPolicy | None:
        """Algorithm 1's loop: plan with A*, refine the plan option by option, plan again where
        the replanning rules (:class:`~sharp_mj.planning.replanning.Replanning`) ask."""
        abstraction, refiner = self.abstraction, self.refiner
        start_q = np.asarray(self.env.task.start, dtype=float)
        goal_q = np.asarray(self.env.task.goal.configuration, dtype=float)
        start_p, goal_p = abstraction.position(start_q), abstraction.position(goal_q)
        s_i, s_g = abstraction.alpha(start_q), abstraction.alpha(goal_q)
        if s_i < 0 or s_g < 0:
            result.status = "no_plan"
            result.reason = "start or goal lies outside the abstraction's free space"
            return None
        step = self.kind.estimate_step(self.robot)
        interfaces = abstraction.interfaces if self.settings.options == "interface" else None
        ends = None if interfaces is not None else PlanEnds.of(s_i, s_g)
        rules = Replanning(
            self.library, self.settings, progress=self.progress, ends=ends,
            neighbours=abstraction.neighbours_of,
        )  # fmt: skip
        start_room = self._start_room(start_p)
        while True:
            self.clock.check()
            t = time.monotonic()
            learned = {k: e for k, e in self.library.items() if e.status == "learned"}
            costs = {k: planning_cost(e, self.settings.failure_cost) for k, e in learned.items()}
            scale, offset = rules.estimates(options, learned, step)
            first, last = self._leg_costs(rules.ends, start_p, goal_p, costs)
            astar = partial(
                plan_options, options, start_state=s_i, goal_state=s_g,
                start_position=start_p, goal_position=goal_p, costs=costs, step_length=step,
                interfaces=interfaces, estimate_scale=scale, estimate_offset=offset,
                first_states=first, last_states=last,
            )  # fmt: skip
            plan = rules.next_plan(astar)
            self.clock.timed("planning", t)
            if plan is None and rules.search_again(astar, refiner, result):
                continue
            if plan is None:
                result.status = "no_plan"
                result.reason = (
                    f"no abstract path from state {s_i} to state {s_g} over feasible options"
                )
                return None
            self.recorder.emit(PlanComputed(tuple(o.id for o in plan.options), plan.cost))
            chain = task_chain(
                self._task_legs(), plan, start_p, s_i, goal_p, s_g, start_room=start_room
            )
            scaled = f", estimates x{scale:.2f} + {offset:.0f}" if scale > 1.0 or offset else ""
            self.progress(
                f"plan: {' -> '.join(o.id for o in chain)} ({plan.cost:.0f} steps estimated"
                f"{scaled})"
            )
            without_guide = refiner.plan_guides(chain, result)
            if without_guide:
                if not all(rules.leave_out(o, plan, result) for o in without_guide):
                    return None
                continue
            if self.settings.workers > 1:
                refiner.learn_ahead(chain, start_q, result)
                # What the workers measured decides the next plan before any option of this one
                # is fine-tuned or checked from its predecessor (docs/planning.md).
                if not rules.usable_after_learning(chain, plan, result):
                    if result.status == "no_plan":
                        return None
                    continue
            stages: list[Stage] = []
            for k, option in enumerate(chain):
                self.progress(f"option {k + 1} of {len(chain)}: {option.id}")
                stage, replan = rules.take(
                    option, stages, start_q, result, refiner, legs=len(chain)
                )
                if replan:
                    break
                if stage is None:
                    if not rules.leave_out(option, plan, result):
                        return None
                    break
                stages.append(stage)
            else:
                result.options_in_plan = [o.id for o in chain]
                settled = HandoverTest.of(self.env.physics.world)
                return ComposedPolicy(stages, abstraction, self.robot, settled=settled)

    def _leg_costs(
        self,
        ends: PlanEnds | None,
        start_p: NDArray[np.float64],
        goal_p: NDArray[np.float64],
        costs: dict[str, float],
    ) -> tuple[dict[int, float | None] | None, dict[int, float | None] | None]:
        """A*'s ``first_states`` and ``last_states``: the cost of the task's leg to (from) each
        state a plan may begin (end) at, learned or ``None`` (estimated); ``None`` where a plan
        begins (ends) at the start's (goal's) own state only, the paper's plan."""
        if ends is None:
            return None, None
        legs = self._task_legs()
        first = last = None
        if ends.first != {ends.start}:
            first = {s: costs.get(first_leg_id(legs, start_p, s)) for s in ends.first}
        if ends.last != {ends.goal}:
            last = {s: costs.get(last_leg_id(legs, s, goal_p)) for s in ends.last}
        return first, last

    def _start_room(self, start_p: NDArray[np.float64]) -> tuple[int, ...]:
        """The abstract states the task's start perturbation can put a base in (its box, sampled
        on a 5 x 5 grid): a start jittered across a border would otherwise drift at once, which
        no policy can prevent (Husky L1 task 1: 5 of 20 executions, docs/planning.md)."""
        jitter = self.env.task.jitter
        if jitter is None or self.robot.kind != "planar":
            return ()
        half = np.asarray(jitter.scale[:2], dtype=float)
        grid = np.linspace(-1.0, 1.0, 5)
        points = [np.asarray(start_p[:2], dtype=float) + half * (a, b) for a in grid for b in grid]
        assert isinstance(self.abstraction, Abstraction)
        return tuple(sorted({int(s) for s in self.abstraction.alpha_many(points)} - {-1}))

    def _task_legs(self) -> TaskLegs:
        """What the task's own first and last legs are made of."""
        return TaskLegs(
            abstraction=self.abstraction,
            radius=self.radius,
            goal_tolerance=self.env.task.goal.tolerance,
            interface=self.settings.options == "interface",
            turning_room=self.robot.turning_radius > 0,
        )

    # -- library ---------------------------------------------------------------------------------
    def library_setting(self, abstraction: AnyAbstraction) -> dict[str, Any]:
        """What identifies the option library of this solve's setting (robot, abstraction,
        noise, options, radius, reward, profile, clearance, termination, prior)."""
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
            "termination": self.kind.termination,
            **({"prior": file_sha256(self.prior)} if self.prior is not None else {}),
        }

    def library_folder(self, abstraction: AnyAbstraction) -> Path:
        """The folder of this setting's option library under ``settings.library_dir``."""
        digest = hashlib.sha256(
            json.dumps(self.library_setting(abstraction), sort_keys=True).encode()
        ).hexdigest()[:12]
        name = self.env.physics.world.scene.name or "map"
        return self.settings.library_dir / f"{self.robot.name}-{name}-{digest}"
