"""The settings of a SHARP solve (:class:`SolveSettings`), checked when they are made."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.validation import check_choice, check_count, check_number
from sharp_mj.learning.profile import profile


@dataclass(frozen=True)
class SolveSettings:
    """Knobs of :class:`Solver`.

    Attributes:
        options: ``"centroid"`` or ``"interface"``.
        radius: Threshold distance ``t`` of the initiation and termination sets [m] (``None``:
            0.5 m for a base, :data:`~sharp_mj.options.arm_guide.ARM_RADIUS` for an arm's end effector).
        profile: Learning profile, a name of :data:`~sharp_mj.learning.profile.PROFILES`
            (``None``: the robot's ``learning_profile``, else its kind's ``default_profile``).
        reward: Pseudo-reward variant (``"paper"``, ``"arc_length"`` or ``"potential"``;
            ``None``: ``"paper"``, or, for a profile that starts from an option prior, the
            variant the priors are trained with, ``"potential"``).
        epsilon: Clearance of option guides beyond the robot's inscribed radius [m] (``None``:
            0.15 m for a base, :data:`~sharp_mj.options.arm_guide.ARM_EPSILON` for an arm).
        budget_s: Wall-clock budget for reaching a policy [s] (``None``: unlimited).
        executions: Noisy executions of the composed policy after it is built.
        seed: Root seed for guide planning and learning.
        library_dir: Root folder of option libraries.
        use_cache: Use the abstraction cache.
        weights: Critical-region predictor weights (``None``: the shipped ones).
        min_success: An option whose learned policy succeeds less often in its evaluation is
            treated like an option without a guide: left out of the plan, which is recomputed.
        handover: Check every option of the plan from the states its predecessor hands over
            and fine-tune it where it falls short (:mod:`sharp_mj.learning.handover`).
        workers: Processes that learn the options of a plan concurrently (1: one after the
            other, in this process, with progress for every evaluation and recorded training).
        failure_cost: A* charges a learned option ``failure_cost * -ln(success)`` steps on top
            of its mean steps (success: the lowest of its evaluation and those from its
            predecessors' handovers), and an option learned below 90 % triggers a new plan
            with that cost, so that a route through reliable options wins over a slightly
            shorter one through an unreliable option (0: the paper's costs, mean steps only).
        calibrate_estimates: A* costs an option not learned yet like the map's learned ones:
            its Euclidean estimate times their median ratio of mean steps to estimate
            (:func:`~sharp_mj.planning.costs.unlearned_estimate`), plus their mean failure cost
            (``failure_cost * -ln(reliability)`` over the options a plan may use), once three
            are learned. ``False``: the paper's estimates, which learned costs exceed about
            twofold and which carry no failure cost, so that a new plan made with learned
            costs goes through options nobody has learned.
        defer_learning: A new option whose best starting policy (the follower, the prior)
            falls short of the criterion but reaches ``min_success`` is not learned at once:
            A* plans again with its measured success, and SAC runs only where the new plan
            keeps it (with ``failure_cost`` > 0; not for the task's own first and last legs).
            ``False``: SAC at once, then a new plan if it stays below 90 %.
        prior: The option prior for a profile that starts options from one (``None``: the
            robot's shipped prior, :func:`sharp_mj.learning.prior.prior_path`).
        evaluation_workers: Worker processes that run part of each evaluation's episodes
            (:class:`~sharp_mj.learning.evaluation.EvaluationPool`; the evaluations are the same
            as in one process). 0: every episode here. Planar robots only: an arm's handover
            test holds the guide planner's targets, which a worker does not have.
        backend: Where ``workers`` learn: ``"local"`` processes or ``"ray"`` (the ``ray``
            extra; a local Ray with ``workers`` CPUs, or the cluster at ``ray_address``).
        ray_address: Address of a running Ray cluster, with ``backend="ray"``.
        recoveries: How often one execution of the composed policy may plan again from where
            the robot is, after a drift or an option without progress, over the library's
            options (:mod:`sharp_mj.planning.recovery`). 0: never, the paper's composed policy.
        plan_success: The success wanted of the whole composed policy. Each leg of a plan of
            ``L`` legs is then held to ``plan_success ** (1 / L)``
            (:mod:`sharp_mj.planning.reliability`): learning and handover fine-tuning stop
            only at that success, an option learned or reused below it (by its estimate's
            mean) calls for a new plan, and a flawless evaluation is extended until it can
            show it (up to ``max_evaluation_episodes``). ``None``: every option is held to
            the profile's criterion and 90 % (:data:`~sharp_mj.planning.costs.RELIABLE_SUCCESS`),
            whatever the plan's length.
        max_evaluation_episodes: The most episodes an option's evaluation is extended to for
            ``plan_success``.
    """

    options: str = "centroid"
    radius: float | None = None
    profile: str | None = None
    reward: str | None = None
    epsilon: float | None = None
    budget_s: float | None = None
    executions: int = 20
    seed: int = 0
    library_dir: Path = Path("runs/library")
    use_cache: bool = True
    weights: Path | None = None
    min_success: float = 0.5
    handover: bool = True
    workers: int = 1
    evaluation_workers: int = 0
    failure_cost: float = 1000.0
    calibrate_estimates: bool = True
    defer_learning: bool = True
    prior: Path | None = None
    backend: str = "local"
    ray_address: str | None = None
    recoveries: int = 3
    plan_success: float | None = None
    max_evaluation_episodes: int = 100

    def __post_init__(self) -> None:
        """Refuse settings out of range (:class:`~sharp_mj.core.exceptions.ArgumentError`, naming the
        field); paths given as strings become :class:`~pathlib.Path`."""
        for name in ("library_dir", "weights", "prior"):
            value = getattr(self, name)
            if isinstance(value, str):
                object.__setattr__(self, name, Path(value))
        check_choice("options", self.options, ("centroid", "interface"))
        check_choice("backend", self.backend, ("local", "ray"))
        if self.profile is not None:
            profile(self.profile)  # an UnknownNameError listing the profiles
        for name in ("radius", "budget_s"):
            check_number(name, getattr(self, name), low=0.0, open_low=True, none=True)
        check_number("epsilon", self.epsilon, low=0.0, none=True)
        check_number("min_success", self.min_success, low=0.0, high=1.0)
        check_number("failure_cost", self.failure_cost, low=0.0)
        check_count("executions", self.executions, low=0)
        check_count("seed", self.seed, low=0)
        check_count("workers", self.workers, low=1)
        check_count("evaluation_workers", self.evaluation_workers, low=0)
        check_count("recoveries", self.recoveries, low=0)
        check_number("plan_success", self.plan_success, low=0.0, high=1.0, open_low=True, none=True)
        if self.plan_success == 1.0:
            raise ArgumentError("plan_success must lie below 1 (no evaluation shows certainty)")
        check_count("max_evaluation_episodes", self.max_evaluation_episodes, low=1)


__all__ = ["SolveSettings"]
