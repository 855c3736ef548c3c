"""Learning profiles: how an option policy is learned (paper Sec. 3.3, Alg. 1 line 22).

A :class:`LearningProfile` fixes the network, the update-to-data ratio, the evaluation cadence and
the stopping rule; :data:`PROFILES` names them and :func:`profile` returns one by name, with
fields replaced. ``paper`` is the paper's setting ([256, 256], evaluation every 10k steps, stop at
mean evaluation reward >= 500 or 150k steps). ``fast`` is tuned for a 2-core CPU (measurements in
``docs/option_learning.md``): a [64, 64] network, frequent evaluations, a stop at >= 90 %
evaluation success, and a replay buffer seeded with noisy guide-following experience instead of
uniformly random actions. :mod:`sharp_mj.learning.policy` learns with them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

from sharp_mj.core.exceptions import ArgumentError, UnknownNameError

# Critic updates before fine-tuning a policy (:func:`sharp_mj.learning.critic_fit.settle`).
SETTLE_CRITIC_STEPS = 1000


@dataclass(frozen=True)
class LearningProfile:
    """How an option policy is learned.

    Attributes:
        name: Profile name.
        net_arch: Hidden layer sizes of actor and critics.
        batch_size: SAC minibatch size.
        learning_rate: Adam step size.
        gamma: Discount factor.
        train_freq: Environment steps between gradient phases.
        gradient_steps: Gradient updates per phase (UTD = gradient_steps / train_freq).
        warmup_steps: Steps collected before learning starts.
        warmup: ``"random"`` (uniform actions, SB3's default) or ``"guided"`` (noisy
            guide-following actions mixed with random ones).
        action: ``"direct"`` (the policy's action is the intended change, as in the paper) or
            ``"residual"`` (the policy learns a correction added to the guide follower's action).
        eval_every: Steps between evaluations.
        eval_episodes: Episodes per evaluation.
        stop_on: ``"success"`` (evaluation success rate >= ``threshold``) or ``"reward"`` (mean
            evaluation return >= ``threshold``).
        threshold: The stopping threshold.
        max_steps: Step cap.
        patience: Stop when this many evaluations in a row did not raise the best success rate
            so far (``None``: never); the best policy is kept.
        observation: ``"paper"`` (the paper's option observation), ``"motion"`` (the paper's with
            the measured velocity) or ``"local"`` (the robot-frame observation of
            :mod:`sharp_mj.options.local_observation`).
        prior: Start every option from the robot's option prior (:mod:`sharp_mj.learning.prior`,
            ``"local"`` observation): used as it is where its evaluation meets the criterion,
            else fine-tuned with the same stopping rule.
        prior_first: With ``prior``: the prior is evaluated before the guide follower (with
            the prior's critics), so that it is used as it is wherever it is flawless. ``False``:
            the follower first, the prior where the follower is not flawless. Either way the
            best start is used or learned from (:func:`~sharp_mj.learning.policy.learn_option`).
        give_up_after: Stop once this many SAC steps have not brought any evaluation to
            ``give_up_below`` success, or above the success of the policy learning started from
            (``None``: never). A solve plans around an option below its ``min_success`` (0.5)
            anyway; SAC seldom lifts one from there to the criterion within the step cap. From a
            residual start (the follower or the prior) SAC first undoes the policy and seldom gets
            back past it; on a large map those runs are most of the budget.
        give_up_below: See ``give_up_after``.
        hopeless_below: No SAC at all from a starting policy (the follower, the prior, a
            pair's successor) that evaluates below this success (``None``: always learn): in
            every measured run SAC took none of the Husky's options that started below 25 %
            even to 50 % within 4k steps (docs/option_learning.md), which a solve then plans
            around anyway. Mobile bases only: an arm's SAC does lift such options, and without
            them no plan of M1's tasks 1-4 is left (docs/option_learning.md).
        settle_steps: Critic updates that fit a starting policy's critics to its warm-up
            transitions before SAC goes on from it (:func:`~sharp_mj.learning.critic_fit.settle`).
        critic_burn_in: SAC's first steps in which the critics alone learn, the actor and the
            entropy coefficient held, after the critics are settled on the warm-up data (a new
            policy too, then): the actor moves only once the critics rate the starting
            policy's actions (residual RL's critic burn-in, Johannink et al. 2019).
        n_critics: Critics whose lowest value is the policy's (SAC's twin critics: 2); more
            of them rate actions away from the data lower (REDQ's ensemble, Chen et al. 2021),
            where the reference's action, which the data hold, stays well rated.
        confirm: An evaluation that meets the criterion after SAC steps is confirmed on
            ``eval_episodes`` more (fresh) episodes, and learning stops only where the pooled
            evaluation meets it too (else it goes on, the pooled evaluation in its history).
            SAC is evaluated every ``eval_every`` steps and stops at the first evaluation that
            passes, so that one tends to overstate the policy (docs/option_learning.md).
        confirm_episodes: With ``confirm``, the fresh episodes a pass is confirmed on alone,
            the passing evaluation left out, and a start's pass too unless it is flawless (a
            start is often the best of several, and 18 of 20 passes a policy that succeeds
            in 80 % one time in five); 0: the pooled confirmation above, after SAC steps only.
        residual_scale: The largest correction of the follower by a residual policy, in step
            bounds (``None``: the observation's own; a planar ``"paper"`` residual is then
            unbounded, the arm's and the ``"local"`` one 0.3).
        reference: Learn with :class:`~sharp_mj.learning.reference_sac.ReferenceSAC`: the
            follower (a zero correction) competes with the actor's action by the critics'
            value when acting, in the TD target and when the policy is used.
        anchor: With ``reference``, the weight of the actor's pull toward the reference (a zero
            correction), relative to the critics' mean magnitude (``0``: SAC's actor update).
        n_steps: The critics' TD targets sum this many rewards before they bootstrap (SB3's
            n-step returns): an option's termination reward then reaches the states before it in
            ``1 / n_steps`` of the updates.
        reward: The pseudo-reward variant the profile learns with (``None``: the solver's
            default, ``"paper"``, or ``"potential"`` for a profile with ``prior``).
        update: How a new policy's SAC updates run: ``"sb3"`` (SB3's ``SAC.train``),
            ``"fused"`` (:mod:`sharp_mj.learning.fused_sac`: the same losses with ensemble
            critics and one backward pass per update) or ``"array"``
            (:mod:`sharp_mj.learning.array_sac`: the fused losses computed in NumPy);
            docs/benchmarks.md has their speed.
        critic_layer_norm: Normalise the critics' hidden layers (RLPD's LayerNorm critics, which
            keep an update-to-data ratio above one stable); needs ``update="fused"`` or
            ``"array"``.
    """

    name: str
    net_arch: tuple[int, ...]
    batch_size: int
    learning_rate: float
    gamma: float
    train_freq: int
    gradient_steps: int
    warmup_steps: int
    warmup: Literal["random", "guided"]
    action: Literal["direct", "residual"]
    eval_every: int
    eval_episodes: int
    stop_on: Literal["success", "reward"]
    threshold: float
    max_steps: int
    patience: int | None = None
    observation: Literal["paper", "motion", "local"] = "paper"
    prior: bool = False
    prior_first: bool = True
    give_up_after: int | None = None
    give_up_below: float = 0.5
    hopeless_below: float | None = None
    settle_steps: int = SETTLE_CRITIC_STEPS
    confirm: bool = False
    confirm_episodes: int = 0
    residual_scale: float | None = None
    reference: bool = False
    anchor: float = 0.0
    n_steps: int = 1
    reward: str | None = None
    update: Literal["sb3", "fused", "array"] = "sb3"
    critic_layer_norm: bool = False
    critic_burn_in: int = 0
    n_critics: int = 2

    def __post_init__(self) -> None:
        if self.n_critics < 1:
            raise ArgumentError(
                f"learning profile {self.name!r}: n_critics must be >= 1, not {self.n_critics}"
            )
        if self.critic_burn_in < 0:
            raise ArgumentError(
                f"learning profile {self.name!r}: critic_burn_in must be >= 0, not "
                f"{self.critic_burn_in}"
            )
        if self.confirm_episodes < 0:
            raise ArgumentError(
                f"learning profile {self.name!r}: confirm_episodes must be >= 0, not "
                f"{self.confirm_episodes}"
            )
        if self.critic_layer_norm and self.update == "sb3":
            raise ArgumentError(
                f"learning profile {self.name!r}: critic_layer_norm needs update='fused' or 'array'"
            )


PROFILES: dict[str, LearningProfile] = {
    "paper": LearningProfile(
        name="paper",
        net_arch=(256, 256),
        batch_size=256,
        learning_rate=3e-4,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        warmup_steps=1000,
        warmup="random",
        action="direct",
        eval_every=10_000,
        eval_episodes=20,
        stop_on="reward",
        threshold=500.0,
        max_steps=150_000,
    ),
    "fast": LearningProfile(
        name="fast",
        net_arch=(64, 64),
        batch_size=128,
        learning_rate=3e-4,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        warmup_steps=3000,
        warmup="guided",
        action="residual",
        eval_every=2000,
        eval_episodes=20,
        stop_on="success",
        threshold=0.9,
        max_steps=30_000,
        patience=5,
        give_up_after=4000,
        hopeless_below=0.25,
        confirm=True,
    ),
}
# ``fast`` with the paper's direct actions: the comparison point for the residual policies
# (learned from nothing, so not given up early).
PROFILES["fast-direct"] = replace(
    PROFILES["fast"], name="fast-direct", action="direct", give_up_after=None, hopeless_below=None
)
# ``fast``, every option starting from the guide follower or the robot's option prior, whichever
# is better; the follower first, as it is the better start per option (docs/option_prior.md).
PROFILES["prior"] = replace(
    PROFILES["fast"], name="prior", observation="local", prior=True, prior_first=False
)
# The prior first, so that it is used as it is wherever it is flawless.
PROFILES["prior-zero-shot"] = replace(PROFILES["prior"], name="prior-zero-shot", prior_first=True)
# ``fast`` with the follower kept as a reference (ReferenceSAC), a bounded residual and the
# potential-based pseudo-reward: an experiment against fine-tuning that undoes the follower
# (docs/option_learning.md, "Fine-tuning from the follower").
PROFILES["fast-reference"] = replace(
    PROFILES["fast"], name="fast-reference", reference=True, residual_scale=0.3, reward="potential"
)
# ``fast-reference`` with the actor anchored to the follower (TD3+BC's weight 1 / 2.5).
PROFILES["fast-anchored"] = replace(PROFILES["fast-reference"], name="fast-anchored", anchor=0.4)
# ``fast-reference`` with 10-step TD targets.
PROFILES["fast-nstep"] = replace(PROFILES["fast-reference"], name="fast-nstep", n_steps=10)
# ``fast-nstep`` with every pass but a flawless start's confirmed on 40 fresh episodes alone.
PROFILES["fast-nstep-confirmed"] = replace(
    PROFILES["fast-nstep"], name="fast-nstep-confirmed", confirm_episodes=40
)
# ``fast-nstep`` with the fused SAC update.
PROFILES["fast-fused"] = replace(PROFILES["fast-nstep"], name="fast-fused", update="fused")
# ``fast-fused`` with LayerNorm critics and a critic burn-in of 2k SAC steps: on the hard-option
# benchmark the pair keeps every option near or above its follower (docs/option_learning.md).
PROFILES["fast-ln-burn-in"] = replace(
    PROFILES["fast-fused"], name="fast-ln-burn-in", critic_layer_norm=True, critic_burn_in=2000
)
# ``fast-ln-burn-in`` with the same losses computed in NumPy (docs/benchmarks.md has its speed).
PROFILES["fast-ln-array"] = replace(
    PROFILES["fast-ln-burn-in"], name="fast-ln-array", update="array"
)


def profile(name: str, **overrides: Any) -> LearningProfile:
    """A named profile, optionally with fields replaced."""
    if name not in PROFILES:
        raise UnknownNameError("learning profile", name, PROFILES)
    return replace(PROFILES[name], **overrides) if overrides else PROFILES[name]
