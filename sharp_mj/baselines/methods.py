"""The methods ``sharp solve`` and ``sharp bench`` compare, behind one entry point.

* ``sharp``: SHARP, Algorithm 1 (:class:`sharp_mj.planning.solver.Solver`).
* ``sharp-prior``: SHARP whose new options start from the robot's option prior (learning
  profile ``prior``, :mod:`sharp_mj.learning.prior`), whatever profile the settings name.
* ``sac``: flat SAC, one policy for the whole task (:mod:`sharp_mj.baselines.flat_sac`).
* ``rrt-replan``: OMPL RRT with replanning (:mod:`sharp_mj.baselines.rrt_replan`), executed by
  the closed-loop path follower that SHARP's guide follower shares.
* ``rrt-replan-paper``: the same, the plan's configurations handed to the controller in sequence,
  as the paper describes it.

All three take the same :class:`~sharp_mj.planning.solver.SolveSettings` (budget, executions, seed,
learning profile; SHARP's own knobs are ignored by the baselines) and return the same
:class:`~sharp_mj.planning.result.SolveResult`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Final

from sharp_mj.core.events import NULL_RECORDER, Recorder
from sharp_mj.core.exceptions import UnknownNameError
from sharp_mj.planning.result import SolveResult
from sharp_mj.planning.solver import Solver, SolveSettings
from sharp_mj.tasks.environment import SharpEnvironment

METHODS: Final[tuple[str, ...]] = ("sharp", "sharp-prior", "sac", "rrt-replan", "rrt-replan-paper")


def solve(
    method: str,
    env: SharpEnvironment,
    settings: SolveSettings,
    *,
    recorder: Recorder = NULL_RECORDER,
    progress: Callable[[str], None] | None = None,
) -> SolveResult:
    """Run ``method`` on ``env``'s task under ``settings``."""
    if method not in METHODS:
        raise UnknownNameError("method", method, METHODS)
    if method == "sharp":
        return Solver(env, settings, recorder=recorder, progress=progress).solve()
    if method == "sharp-prior":
        with_prior = replace(settings, profile="prior")
        return Solver(env, with_prior, recorder=recorder, progress=progress).solve()
    if method == "sac":
        from sharp_mj.baselines.flat_sac import solve_flat_sac

        return solve_flat_sac(
            env,
            budget_s=settings.budget_s,
            learning_profile=settings.profile or "fast",
            executions=settings.executions,
            seed=settings.seed,
            recorder=recorder,
            progress=progress,
        )
    from sharp_mj.baselines.rrt_replan import ReplanSettings, RRTReplan

    return RRTReplan(
        env,
        budget_s=settings.budget_s,
        executions=settings.executions,
        seed=settings.seed,
        settings=(
            ReplanSettings(execution="sequence")
            if method == "rrt-replan-paper"
            else ReplanSettings()
        ),
        recorder=recorder,
        progress=progress,
    ).solve()
