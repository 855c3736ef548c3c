"""A map's first options with their guides, as benchmarks of option episodes take them.

The guides are planned with a solve's seeds (``derive_seed(0, "guide:<option id>")``), so a
benchmark's option episodes are those a solve of the map would run.
"""

from __future__ import annotations

from sharp_mj import tasks
from sharp_mj.abstraction.planar import Abstraction, build_abstraction
from sharp_mj.core.exceptions import ArgumentError
from sharp_mj.core.seeding import derive_seed
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.tasks.environment import SharpEnvironment


def first_options(
    robot: str, env_name: str, count: int, *, variant: str = "paper"
) -> tuple[SharpEnvironment, Abstraction, list[PseudoReward]]:
    """Task 0 of ``robot`` on ``env_name``, its abstraction, and the pseudo-rewards (of
    ``variant``) of its first ``count`` centroid options that have a guide."""
    env = tasks.load(robot, env_name, task_kwargs={"task_id": 0})
    world = env.physics.world
    if world.scene.occupancy is None:
        raise ArgumentError(
            f"{env_name!r} has no occupancy map: option benchmarks need a base's map"
        )
    abstraction = build_abstraction(robot=world.robot, env=world.scene.occupancy)
    planner = PlanarGuidePlanner(abstraction, world.robot, world=world)
    rewards: list[PseudoReward] = []
    for option in centroid_options(abstraction, 0.5):
        guide = planner.plan(option, seed=derive_seed(0, f"guide:{option.id}"))
        if guide is not None:
            rewards.append(PseudoReward(option, guide, variant=variant))
        if len(rewards) == count:
            break
    return env, abstraction, rewards
