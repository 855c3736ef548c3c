"""The options a plan is executed with: the task's own first leg ``pi_0``, the plan's options and
the last leg ``pi_{n+1}`` (Algorithm 1).

``pi_0`` runs from the task's start to the first option's initiation set, ``pi_{n+1}`` from the
last option's termination set to the goal; with start and goal in one abstract state and no
option between them, ``pi_0`` runs from start to goal. Their ids say where they run, so that the
library tells one task's legs from another's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from sharp_mj.options.endpoints import (
    AnyAbstraction,
    Option,
    Region,
    centroid_region,
    final_option,
    initial_option,
    interface_region,
)
from sharp_mj.planning.high_level_plan import HighLevelPlan


@dataclass(frozen=True, eq=False)
class TaskLegs:
    """What the task's own legs are made of.

    Attributes:
        abstraction: The abstraction the plan was made on.
        radius: The threshold distance ``t`` of the options' sets.
        goal_tolerance: The task's goal region [m].
        interface: Interface options (else centroid options).
        turning_room: The first leg may also visit the neighbours of the state it starts in. A
            car (``turning_radius`` > 0) cannot turn in place: where the task, or a drift
            before a recovery, leaves it by a border facing away from the leg's target, its
            turn crosses that border, which would otherwise end the leg as a drift.
    """

    abstraction: AnyAbstraction
    radius: float
    goal_tolerance: float
    interface: bool = False
    turning_room: bool = False


def task_chain(
    legs: TaskLegs,
    plan: HighLevelPlan,
    start_p: np.ndarray,
    s_i: int,
    goal_p: np.ndarray,
    s_g: int,
    *,
    start_room: Sequence[int] = (),
) -> list[Option]:
    """``pi_0, o_1..o_n, pi_{n+1}`` for ``plan`` from position ``start_p`` in state ``s_i`` to
    ``goal_p`` in ``s_g``; ``pi_0`` may also visit the states of ``start_room`` (those the task's
    start perturbation can put the robot in: a start jittered across a border is no drift)."""
    t, abstraction = legs.radius, legs.abstraction
    # Start to goal in one leg: one state, and the plan has not moved its ends elsewhere.
    direct = s_i == s_g and not plan.options and plan.nodes in ((), (s_i,))
    if plan.options:
        first, last = plan.options[0].initiation, plan.options[-1].termination
    elif legs.interface and plan.nodes and isinstance(plan.nodes[0], tuple):
        node = plan.nodes[0]
        first = last = interface_region(abstraction, int(node[0]), int(node[1]), t)
    elif direct:
        first = last = Region(tuple(goal_p.tolist()), legs.goal_tolerance, (s_g,))
    else:  # the plan's one state, whose centroid the first leg ends at and the last leaves
        state = plan.nodes[0] if plan.nodes else s_g
        assert isinstance(state, int | np.integer)
        first = last = centroid_region(abstraction, int(state), t)
    room = (*(abstraction.neighbours_of(s_i) if legs.turning_room else ()), *start_room)
    pi_0 = renamed(initial_option(start_p, s_i, first, t, room=room), _first_name(start_p, first))
    chain = [pi_0, *plan.options]
    if direct:
        goal_region = Region(tuple(goal_p.tolist()), legs.goal_tolerance, (s_g,))
        pi_0 = initial_option(start_p, s_i, goal_region, t, room=room)
        chain[0] = renamed(pi_0, f"{_start_key(start_p)}>{_goal_key(goal_p)}")
        return chain
    pi_n1 = final_option(last, goal_p, s_g, legs.goal_tolerance)
    chain.append(renamed(pi_n1, _last_name(last, goal_p)))
    return chain


def first_leg_id(legs: TaskLegs, start_p: np.ndarray, state: int) -> str:
    """The id of the first leg of a centroid plan that begins at ``state``."""
    return _first_name(start_p, centroid_region(legs.abstraction, state, legs.radius))


def last_leg_id(legs: TaskLegs, state: int, goal_p: np.ndarray) -> str:
    """The id of the last leg of a centroid plan that ends at ``state``."""
    return _last_name(centroid_region(legs.abstraction, state, legs.radius), goal_p)


def _first_name(start_p: np.ndarray, first: Region) -> str:
    return f"{_start_key(start_p)}>{region_key(first)}"


def _last_name(last: Region, goal_p: np.ndarray) -> str:
    return f"{region_key(last)}>{_goal_key(goal_p)}"


def _start_key(start_p: np.ndarray) -> str:
    """Every coordinate of the start's position: an arm's starts on shelves one above the
    other share their ``(x, y)`` (Fetch M1 tasks 2 and 3), and a leg of one is no leg of the
    other."""
    return f"start[{_coordinates(start_p)}]"


def _goal_key(goal_p: np.ndarray) -> str:
    return f"goal[{_coordinates(goal_p)}]"


def _coordinates(p: np.ndarray) -> str:
    return ",".join(f"{v:.2f}" for v in np.asarray(p, dtype=float).ravel())


def region_key(region: Region) -> str:
    """``<states>@<centre>``: a region's name in the ids of the task's legs."""
    states = "-".join(str(s) for s in region.states)
    return states + "@" + ",".join(f"{v:.2f}" for v in region.center)


def renamed(option: Option, new_id: str) -> Option:
    """``option`` under another id."""
    return replace(option, id=new_id)


__all__ = ["TaskLegs", "first_leg_id", "last_leg_id", "region_key", "renamed", "task_chain"]
