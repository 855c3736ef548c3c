"""What differs between a planar base and an arm, chosen once per robot: :func:`kind_of`.

A base's abstraction is the RBVD of its map, its options' sets are 0.5 m discs of the base's
position and its guides are planned in the plane and lifted to its configuration space; an arm's
abstraction is the RBVD of its end effector's reachable voxels, its sets are 0.1 m balls of the
end effector and its guides are planned in the joint box between IK targets. The solver and the
learning ask the robot's :class:`RobotKind` instead of testing ``robot.kind``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from pathlib import Path
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from sharp_mj.abstraction.planar import Abstraction, build_abstraction
from sharp_mj.abstraction.workspace_abstraction import (
    WorkspaceAbstraction,
    build_workspace_abstraction,
)
from sharp_mj.core.exceptions import ModelError, TaskError
from sharp_mj.core.robot import Robot
from sharp_mj.core.world import World
from sharp_mj.options.arm_guide import (
    ARM_EE_STEP,
    ARM_EPSILON,
    ARM_RADIUS,
    ARM_TARGET_TOLERANCE,
    ArmGuidePlanner,
)
from sharp_mj.options.endpoints import DEFAULT_RADIUS, AnyAbstraction
from sharp_mj.options.guide import DEFAULT_EPSILON, GuidePlanner, PlanarGuidePlanner
from sharp_mj.options.termination import arm_guide_planner


class RobotKind(ABC):
    """The choices that depend on whether the robot is a planar base or an arm.

    Attributes:
        name: ``Robot.kind``.
        radius: Default threshold distance ``t`` of the options' sets [m].
        epsilon: Default clearance of option guides [m].
        termination: The termination rule's name, part of the option library's setting.
        workers_evaluate: Evaluations may run on worker processes (an arm's handover test holds
            the guide planner's IK targets, which a worker does not have).
        hopeless_bar: The learning profile's ``hopeless_below`` applies (an arm's SAC does lift
            options that start below it; docs/option_learning.md).
        default_profile: The learning profile a solve uses unless told otherwise (the one
            measured best for the kind; docs/option_learning.md).
    """

    name: ClassVar[str]
    radius: ClassVar[float]
    epsilon: ClassVar[float]
    termination: ClassVar[str]
    workers_evaluate: ClassVar[bool]
    hopeless_bar: ClassVar[bool]
    default_profile: ClassVar[str]

    @abstractmethod
    def estimate_step(self, robot: Robot) -> float:
        """Distance one control step covers in the abstraction's space, for A*'s estimates."""

    @abstractmethod
    def build_abstraction(
        self, world: World, robot: Robot, *, use_cache: bool, weights: Path | None
    ) -> AnyAbstraction:
        """The robot's abstraction of ``world`` (predicted critical regions, then the RBVD)."""

    @abstractmethod
    def guide_planner(
        self,
        abstraction: AnyAbstraction,
        world: World,
        robot: Robot,
        *,
        epsilon: float,
        start: ArrayLike,
        goal: ArrayLike,
    ) -> GuidePlanner:
        """The planner of the option guides for a task from ``start`` to ``goal``."""

    def start_guides_at(self, planner: GuidePlanner, q: ArrayLike) -> None:  # noqa: B027
        """Let ``planner`` start the guide of a leg that begins at configuration ``q`` there (a
        base's guides start at a region's centre whatever the configuration: nothing to do)."""


class PlanarKind(RobotKind):
    """A base on a map: the point robot, the Husky, the Limo."""

    name = "planar"
    radius = DEFAULT_RADIUS
    epsilon = DEFAULT_EPSILON
    termination = "handover-test"
    workers_evaluate = True
    hopeless_bar = True
    # n-step targets with the follower as a reference: residual SAC from the follower stops
    # collapsing on the Limo's hard options, and whole solves are as good or better.
    default_profile = "fast-nstep"

    def estimate_step(self, robot: Robot) -> float:
        return float(robot.step_bound[0])

    def build_abstraction(
        self, world: World, robot: Robot, *, use_cache: bool, weights: Path | None
    ) -> AnyAbstraction:
        occupancy = world.scene.occupancy
        if occupancy is None:
            raise TaskError("this solver handles arms and map-based (navigation) environments")
        return build_abstraction(robot=robot, env=occupancy, use_cache=use_cache, weights=weights)

    def guide_planner(
        self,
        abstraction: AnyAbstraction,
        world: World,
        robot: Robot,
        *,
        epsilon: float,
        start: ArrayLike,
        goal: ArrayLike,
    ) -> GuidePlanner:
        if not isinstance(abstraction, Abstraction):
            raise ModelError(f"a base plans its guides on a map's abstraction, not {abstraction}")
        return PlanarGuidePlanner(abstraction, robot, world=world, epsilon=epsilon)


class ArmKind(RobotKind):
    """An arm on a fixed base: the Fetch."""

    name = "arm"
    radius = ARM_RADIUS
    epsilon = ARM_EPSILON
    termination = f"arm-target-{ARM_TARGET_TOLERANCE}"
    workers_evaluate = False
    hopeless_bar = False
    # fast-nstep did not lift M1's c3-4 (0 % after 4k steps; fast: 95 % after 2k).
    default_profile = "fast"

    def estimate_step(self, robot: Robot) -> float:
        return ARM_EE_STEP

    def build_abstraction(
        self, world: World, robot: Robot, *, use_cache: bool, weights: Path | None
    ) -> AnyAbstraction:
        return build_workspace_abstraction(
            robot=robot, scene=world.scene, use_cache=use_cache, weights=weights
        )

    def guide_planner(
        self,
        abstraction: AnyAbstraction,
        world: World,
        robot: Robot,
        *,
        epsilon: float,
        start: ArrayLike,
        goal: ArrayLike,
    ) -> GuidePlanner:
        if not isinstance(abstraction, WorkspaceAbstraction):
            raise ModelError(
                f"an arm plans its guides on a workspace abstraction, not {abstraction}"
            )
        planner = arm_guide_planner(abstraction, world, epsilon=epsilon)
        planner.pin(np.asarray(start, dtype=float))  # pi_0 starts at the task's own start ...
        planner.pin(np.asarray(goal, dtype=float))  # ... and pi_{n+1} ends at its goal
        return planner

    def start_guides_at(self, planner: GuidePlanner, q: ArrayLike) -> None:
        """An arm's guide runs between configurations: the leg starts at ``q`` itself."""
        if not isinstance(planner, ArmGuidePlanner):
            raise ModelError(f"an arm's guides come from an arm guide planner, not {planner}")
        planner.pin(np.asarray(q, dtype=float))


KINDS: dict[str, RobotKind] = {kind.name: kind for kind in (PlanarKind(), ArmKind())}


def kind_of(robot: Robot) -> RobotKind:
    """The robot's kind (:class:`ModelError` for one no stage knows)."""
    try:
        return KINDS[robot.kind]
    except KeyError:
        raise ModelError(
            f"robot {robot.name!r} is of kind {robot.kind!r}; known kinds: {', '.join(KINDS)}"
        ) from None


def default_profile(robot: Robot) -> str:
    """The learning profile a solve of ``robot`` uses unless told otherwise: the robot's own
    where one was measured better for it (``Robot.learning_profile``), else its kind's."""
    return robot.learning_profile or kind_of(robot).default_profile


__all__ = ["KINDS", "ArmKind", "PlanarKind", "RobotKind", "default_profile", "kind_of"]
