"""Recovery during execution: a new plan from where the robot is, over the library's options.

When an execution drifts, or its active option makes no progress, the composed policy asks
:class:`LibraryRecovery` for the stages that go on from the robot's configuration ``q``: A* from
the abstract state ``q`` lies in to the goal's, over the options the library holds as learned
at ``min_success`` or above (charged as in the solve, :func:`~sharp_mj.planning.costs.planning_cost`),
then a first leg from ``q`` to the plan's first initiation set and the plan's last leg to the goal
(the library's where the solve learned it). Nothing is learned during an execution: a leg the
library does not hold is the guide follower on a guide planned now, and a pair of options takes
the fine-tuned copy its handover check stored, where there is one, and is not checked otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.events import NULL_RECORDER, GuideComputed, Recorder
from sharp_mj.core.seeding import derive_seed
from sharp_mj.learning.library import LibraryEntry, OptionLibrary
from sharp_mj.learning.policy_action import ConstantPolicy
from sharp_mj.options.endpoints import AnyAbstraction, Option
from sharp_mj.options.kinds import RobotKind
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.planning.chain import TaskLegs, renamed, task_chain
from sharp_mj.planning.composed_policy import Stage
from sharp_mj.planning.costs import planning_cost
from sharp_mj.planning.high_level_plan import plan_options
from sharp_mj.planning.refinement import OptionRefiner


class LibraryRecovery:
    """Plans again, during an execution, over the library's learned options (module docs).

    Args:
        options: The options of the abstraction (A* uses those the library holds as learned).
        legs: What the task's legs are made of.
        goal: The task's goal configuration.
        refiner: The solve's refiner: the library's stages, the guide planner, the rewards.
        kind: The robot's kind (how a leg's guide starts from a configuration).
        limit: Recoveries per execution.
        min_success: Options learned below this are not used.
        failure_cost: As in the solve's A*.
        seed: Root seed of the legs' guides.
        recorder: Receives the guides of the legs planned here.
    """

    def __init__(
        self,
        *,
        options: Sequence[Option],
        legs: TaskLegs,
        goal: NDArray[np.float64],
        refiner: OptionRefiner,
        kind: RobotKind,
        limit: int,
        min_success: float,
        failure_cost: float,
        seed: int,
        recorder: Recorder = NULL_RECORDER,
    ) -> None:
        self.options = tuple(options)
        self.legs = legs
        self.abstraction: AnyAbstraction = legs.abstraction
        self.goal_position = self.abstraction.position(np.asarray(goal, dtype=float))
        self.goal_state = self.abstraction.alpha(np.asarray(goal, dtype=float))
        self.refiner = refiner
        self.library: OptionLibrary = refiner.library
        self.kind = kind
        self.limit = limit
        self.min_success = min_success
        self.failure_cost = failure_cost
        self.seed = seed
        self.recorder = recorder
        self.robot = refiner.robot
        self._stages: dict[str, Stage | None] = {}

    def replan(self, q: NDArray[np.float64]) -> tuple[Stage, ...]:
        """The stages from ``q`` to the goal, or ``()`` when there are none."""
        q = np.asarray(q, dtype=float)
        state, position = self.abstraction.alpha(q), self.abstraction.position(q)
        if state < 0:
            return ()
        usable = {key: entry for key, entry in self.library.items() if self._usable(entry)}
        plan = plan_options(
            [o for o in self.options if o.id in usable],
            start_state=state,
            goal_state=self.goal_state,
            start_position=position,
            goal_position=self.goal_position,
            costs={k: planning_cost(e, self.failure_cost) for k, e in usable.items()},
            step_length=self.kind.estimate_step(self.robot),
            interfaces=self.abstraction.interfaces if self.legs.interface else None,
        )
        if plan is None:
            return ()
        chain = task_chain(self.legs, plan, position, state, self.goal_position, self.goal_state)
        first = chain[0]
        chain[0] = renamed(first, "recover" + first.id.removeprefix("start"))
        stages: list[Stage] = []
        for option in chain:
            stage = self._stage(option, q if option is chain[0] else None)
            if stage is None:
                return ()
            if stages:
                stage = self.refiner.stored_handover(stages[-1], stage)
            stages.append(stage)
        return tuple(stages)

    def _usable(self, entry: LibraryEntry) -> bool:
        """Learned, at ``min_success`` or above."""
        return entry.status == "learned" and entry.success_rate >= self.min_success

    def _stage(self, option: Option, start: NDArray[np.float64] | None) -> Stage | None:
        """The library's stage of ``option`` where it holds one, else the guide follower on a
        guide planned now (a task leg only; ``None`` without a guide)."""
        if option.id in self._stages:
            return self._stages[option.id]
        entry = self.library.get(option.id)
        stage: Stage | None = None
        if entry is not None and self._usable(entry):
            stage = self.refiner.stored_stage(option, entry)
        elif option.kind in ("initial", "final"):
            planner = self.refiner.guides
            if start is not None:
                self.kind.start_guides_at(planner, start)
            guide = planner.plan(option, seed=derive_seed(self.seed, f"recover:{option.id}"))
            if guide is not None:
                self.recorder.emit(GuideComputed(option.id, guide.points))
                stage = Stage(
                    option,
                    PseudoReward(option, guide, **self.refiner.reward_kwargs),
                    ConstantPolicy(np.zeros(self.robot.dim)),
                    residual=True,
                )
        self._stages[option.id] = stage
        return stage


__all__ = ["LibraryRecovery"]
