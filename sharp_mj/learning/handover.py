"""Handover between consecutive options of a composed policy.

An option is learned and evaluated from configurations at rest anywhere in its initiation set.
In a composed policy it starts where its predecessor hands the robot over instead: at the rim of
the set, still moving, heading the way the predecessor's guide came in. Where the successor's
guide leaves in another direction, those states are few in its own start distribution and hard
(a wheeled base turning next to a door jamb), so an option that evaluates at 95 % can fail most
handovers.

:func:`arrival_states` collects the states a predecessor delivers, by running its policy in its
own option task until it reaches its termination set (an option's evaluation keeps the same
states of its successful episodes, ``Evaluation.arrivals``, which a solve takes for the options
it has just learned); :func:`check_handover` evaluates the
successor from them and, where it falls short of the learning profile's criterion, fine-tunes a
copy of it on a mix of those arrivals and its own starts (SAC from the successor's policy, the
profile's stopping rule, evaluated from arrivals). The option's own policy is left as it is: the
fine-tuned copy belongs to this pair of options only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3 import SAC

from sharp_mj.learning.evaluation import Evaluator, evaluate, run_episode
from sharp_mj.learning.policy import learn_option
from sharp_mj.learning.policy_action import Policy
from sharp_mj.learning.profile import LearningProfile
from sharp_mj.tasks.environment import SharpEnvironment

ARRIVALS = 20  # arrival states collected per predecessor
ARRIVAL_EPISODES = 40  # most predecessor episodes run to collect them
TRAINING_SHARE = 0.5  # share of fine-tuning episodes that start from an arrival state


@dataclass(frozen=True)
class HandoverCheck:
    """The successor's result from its predecessor's arrival states.

    Attributes:
        predecessor: The option that hands over.
        successor: The option that takes over.
        arrivals: Arrival states collected.
        success_before: Success of the successor's own policy from them (``None`` without
            arrivals).
        success_after: Success of the fine-tuned copy (``None`` when the own policy passed).
        model: The fine-tuned copy (``None`` when the own policy passed).
        mean_steps: Mean steps of the successful evaluation episodes of the policy kept.
        steps: SAC steps of the fine-tuning.
        stopped: How the fine-tuning stopped (``""`` when none ran).
        time_s: Wall time of the check, fine-tuning included [s].
        episodes: Evaluation episodes behind ``success_rate`` (0 without arrivals).
        delivered: Where the policy kept hands over in turn from those arrivals: the end
            states of its evaluation's successful episodes, which the next pair's check of a
            plan starts from (see :mod:`sharp_mj.planning.handover_checks`).
    """

    predecessor: str
    successor: str
    arrivals: int
    success_before: float | None
    success_after: float | None
    model: SAC | None
    mean_steps: float
    steps: int
    stopped: str
    time_s: float
    episodes: int = 0
    delivered: tuple[NDArray[np.float64], ...] = field(default=(), repr=False, compare=False)

    @property
    def success_rate(self) -> float:
        """Success from the arrivals of the policy the composed policy will use (1.0 when the
        predecessor delivered no arrival to check: nothing speaks against the successor)."""
        for value in (self.success_after, self.success_before):
            if value is not None:
                return value
        return 1.0

    def summary(self) -> dict[str, Any]:
        return {
            "arrivals": self.arrivals,
            "success_before": self.success_before,
            "success_after": self.success_after,
            "fine_tuning_steps": self.steps,
            "stopped": self.stopped,
            "time_s": self.time_s,
            "episodes": self.episodes,
        }


def arrival_states(
    env: SharpEnvironment,
    policy: Policy,
    *,
    count: int = ARRIVALS,
    episodes: int = ARRIVAL_EPISODES,
) -> list[NDArray[np.float64]]:
    """Physics states in which ``policy`` reaches the termination set of ``env``'s option.

    Runs at most ``episodes`` episodes of the deterministic policy (under the task's noise) and
    keeps the state of each one that ends in the termination set, up to ``count``.
    """
    states: list[NDArray[np.float64]] = []
    for _ in range(episodes):
        arrival = run_episode(policy, env).arrival
        if arrival is not None:
            states.append(arrival)
            if len(states) >= count:
                break
    return states


def check_handover(
    predecessor: str,
    successor: str,
    arrivals: list[NDArray[np.float64]],
    *,
    model: SAC,
    environment: Callable[[int, float], SharpEnvironment],
    prof: LearningProfile,
    seed: int,
    deadline: float | None = None,
    on_evaluation: Any = None,
    evaluator: Evaluator = evaluate,
) -> HandoverCheck:
    """Evaluate the successor's ``model`` from ``arrivals``; fine-tune it if it falls short.

    Args:
        predecessor: Id of the option that hands over.
        successor: Id of the option that takes over.
        arrivals: States from :func:`arrival_states`.
        model: An independent copy of the successor's model (it is fine-tuned in place).
        environment: ``callable(seed, arrival_share)`` giving an option environment of the
            successor whose episodes start from ``arrivals`` with that share.
        prof: The learning profile (evaluation episodes, criterion, fine-tuning budget).
        seed: Root seed of the check.
        deadline: ``time.monotonic()`` value at which fine-tuning stops.
        on_evaluation: Progress callback, as in :func:`learn_option`.
        evaluator: Runs the evaluations, as in :func:`learn_option`.
    """
    if not arrivals:
        return HandoverCheck(predecessor, successor, 0, None, None, None, math.nan, 0, "", 0.0)
    learned = learn_option(
        environment(seed + 1, TRAINING_SHARE),
        environment(seed, 1.0),
        prof,
        seed=seed + 2,
        deadline=deadline,
        initial_model=model,
        on_evaluation=on_evaluation,
        evaluator=evaluator,
    )
    before = learned.evaluations[0][1]
    passed = learned.steps == 0 and learned.stopped == "criterion"
    return HandoverCheck(
        predecessor,
        successor,
        len(arrivals),
        before,
        None if passed else learned.evaluation.success_rate,
        None if passed else learned.model,
        learned.evaluation.mean_steps,
        learned.steps,
        "" if passed else learned.stopped,
        learned.wall_time_s,
        learned.evaluation.episodes,
        learned.evaluation.arrivals,
    )
