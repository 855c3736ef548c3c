"""The high-level plan: A* over options (paper Sec. 3.3, Alg. 1 line 10).

Options are the edges of a graph searched with :func:`networkx.astar_path`. With centroid options
the nodes are abstract states and option ``o_ij`` joins ``s_i`` to ``s_j``. With interface
options the nodes are directed interface regions ``(s_i, s_j)`` and option ``o_ijk`` joins
``(s_i, s_j)`` to ``(s_j, s_k)``; a start node links to the interfaces around the start's state
and the interfaces around the goal's state link to a goal node (the task-specific ``pi_0`` and
``pi_{n+1}``). Edge weights are option costs in control steps: before an option is learned, the
Euclidean distance between its set centres divided by the robot's step length; after, the mean
number of steps of its successful evaluation rollouts. The heuristic is the Euclidean distance
from a node to the goal, in the same unit. Infeasible options are left out of the graph.

An estimate is a lower bound that learned costs exceed by a factor (about 2 for the Husky: it
turns and slows down near walls), so once some options are learned a route through unlearned
ones looks cheaper than it is. ``estimate_scale`` multiplies the estimates (not the heuristic,
which stays a lower bound); :func:`estimate_scale` measures it from the learned options.
``estimate_offset`` adds steps to every estimate: the expected failure cost of an option not
learned yet, where learned options carry theirs (:class:`~sharp_mj.planning.solver.SolveSettings`,
``failure_cost``).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike

from sharp_mj.core.exceptions import PlanningError
from sharp_mj.options.endpoints import Option

_START, _GOAL = "start", "goal"
MIN_LEARNED_FOR_SCALE = 3  # learned options below which estimates are used as they are


@dataclass(frozen=True)
class HighLevelPlan:
    """Options ``o_1..o_n`` in order (possibly none) and the plan's estimated cost [steps].

    Attributes:
        options: The abstract options of the plan.
        cost: Sum of edge weights along the plan, task-specific legs included [steps].
        nodes: The graph nodes visited: abstract states (centroid options) or directed
            interface pairs ``(i, j)`` (interface options). ``nodes[0]`` / ``nodes[-1]`` are the
            start's and goal's states for centroid plans; for interface plans the first and last
            interface pairs say where ``pi_0`` ends and ``pi_{n+1}`` begins.
    """

    options: tuple[Option, ...]
    cost: float
    nodes: tuple[object, ...] = ()


def _distance(a: ArrayLike, b: ArrayLike) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.linalg.norm(a[: len(b)] - b[: len(a)]))


def plan_options(
    options: Sequence[Option],
    *,
    start_state: int,
    goal_state: int,
    start_position: ArrayLike,
    goal_position: ArrayLike,
    costs: Mapping[str, float],
    excluded: Collection[str] = (),
    step_length: float,
    interfaces: Mapping[tuple[int, int], tuple[float, ...]] | None = None,
    estimate_scale: float = 1.0,
    estimate_offset: float = 0.0,
    first_states: Mapping[int, float | None] | None = None,
    last_states: Mapping[int, float | None] | None = None,
) -> HighLevelPlan | None:
    """The cheapest sequence of options from ``start_state`` to ``goal_state``, or ``None``.

    ``costs`` maps option ids to their current cost in steps (missing ids use the Euclidean
    estimate). ``excluded`` options (infeasible) are not used. For interface options,
    ``interfaces`` (pair ``(i, j)``, ``i < j``, to its border point) adds the interface nodes of
    every neighbouring pair, so a start and goal in neighbouring states are joined even when no
    interface option touches their border. Estimates are multiplied by ``estimate_scale``
    (at least 1), and options' estimates get ``estimate_offset`` steps more (at least 0).

    A centroid plan begins at one of ``first_states`` and ends at one of ``last_states``
    (:class:`PlanEnds`), each mapped to the cost of the task's leg to or from its centroid in
    steps (``None``: the leg's estimate, as for an option not learned yet). The default, the
    start's and the goal's own states at no cost, is the paper's plan.
    """
    if not (np.isfinite(estimate_scale) and estimate_scale >= 1.0):
        raise PlanningError(f"estimate_scale must be a number >= 1, got {estimate_scale!r}")
    if not (np.isfinite(estimate_offset) and estimate_offset >= 0.0):
        raise PlanningError(f"estimate_offset must be a number >= 0, got {estimate_offset!r}")
    usable = [o for o in options if o.id not in excluded]
    estimate = _Estimate(step_length / estimate_scale, estimate_offset)
    if all(o.kind == "centroid" for o in usable) and interfaces is None:
        return _plan_centroid(
            usable,
            (start_state, goal_state),
            {start_state: 0.0} if first_states is None else first_states,
            {goal_state: 0.0} if last_states is None else last_states,
            (start_position, goal_position),
            costs,
            estimate,
            step_length,
        )
    return _plan_interface(
        usable,
        start_state,
        goal_state,
        start_position,
        goal_position,
        costs,
        estimate,
        step_length,
        interfaces or {},
    )


def estimate_scale(
    options: Sequence[Option], costs: Mapping[str, float], step_length: float
) -> float:
    """The median ratio of learned cost to estimate over the ``options`` with a cost in
    ``costs`` (mean steps), at least 1; 1 with fewer than :data:`MIN_LEARNED_FOR_SCALE` of
    them (the median, as one detour's ratio can be several times the others'; docs/planning.md)."""
    ratios = [
        costs[o.id] * step_length / o.euclidean_cost
        for o in options
        if o.id in costs and np.isfinite(costs[o.id]) and o.euclidean_cost > 0
    ]
    if len(ratios) < MIN_LEARNED_FOR_SCALE:
        return 1.0
    return max(1.0, float(np.median(ratios)))


@dataclass(frozen=True)
class _Estimate:
    step: float  # the step length estimates are made with [m]
    offset: float  # steps added to an option's estimate


def _cost(option: Option, costs: Mapping[str, float], estimate: _Estimate) -> float:
    value = costs.get(option.id)
    if value is None or not np.isfinite(value):
        return option.euclidean_cost / estimate.step + estimate.offset
    return float(value)


@dataclass(frozen=True)
class PlanEnds:
    """Where a centroid plan may begin and end.

    The task's first leg ``pi_0`` runs from the start to the centroid of the plan's first state,
    and its last leg from the centroid of the plan's last state to the goal. These are the
    start's and the goal's own states (the paper's plan), unless the leg to or from such a
    centroid cannot be refined or is learned below its target (a centroid squeezed against its
    state's border, beside an obstacle): the leg may then also run to or from the centroid of a
    neighbouring state, through both states
    (:class:`~sharp_mj.planning.replanning.Replanning`).

    Attributes:
        start: The start's abstract state.
        goal: The goal's abstract state.
        first: The states a plan may begin at.
        last: The states a plan may end at.
    """

    start: int
    goal: int
    first: frozenset[int]
    last: frozenset[int]

    @classmethod
    def of(cls, start: int, goal: int) -> PlanEnds:
        """The paper's ends: the start's and the goal's own states."""
        return cls(start, goal, frozenset({start}), frozenset({goal}))


def _plan_centroid(
    options: Sequence[Option],
    states: tuple[int, int],
    first: Mapping[int, float | None],
    last: Mapping[int, float | None],
    positions: tuple[ArrayLike, ArrayLike],
    costs: Mapping[str, float],
    estimate: _Estimate,
    step_length: float,
) -> HighLevelPlan | None:
    start, goal = states
    if start == goal and start in first and goal in last:
        return HighLevelPlan((), 0.0, (start,))
    graph = nx.DiGraph()
    centre: dict[object, tuple[float, ...]] = {
        _START: tuple(np.asarray(positions[0], float)),
        _GOAL: tuple(np.asarray(positions[1], float)),
    }
    for o in options:
        graph.add_edge(o.states[0], o.states[1], weight=_cost(o, costs, estimate), option=o)
        centre[o.states[0]] = o.initiation.center
        centre[o.states[1]] = o.termination.center

    def leg(a: object, b: object, cost: float | None) -> float:
        if cost is not None:
            return float(cost)
        return _distance(centre[a], centre[b]) / estimate.step + estimate.offset

    for state, cost in first.items():
        if state in centre:
            graph.add_edge(_START, state, weight=leg(_START, state, cost))
    for state, cost in last.items():
        if state in centre:
            graph.add_edge(state, _GOAL, weight=leg(state, _GOAL, cost))
    if _START not in graph or _GOAL not in graph:
        return None

    def heuristic(node: object, _target: object) -> float:
        return 0.0 if node == _GOAL else _distance(centre[node], centre[_GOAL]) / step_length

    try:
        nodes = nx.astar_path(graph, _START, _GOAL, heuristic=heuristic, weight="weight")
    except nx.NetworkXNoPath:
        return None
    pairs = list(zip(nodes, nodes[1:], strict=False))
    chosen = tuple(graph.edges[a, b]["option"] for a, b in pairs if "option" in graph.edges[a, b])
    weight = float(sum(graph.edges[a, b]["weight"] for a, b in pairs))
    return HighLevelPlan(chosen, weight, tuple(nodes[1:-1]))


def _plan_interface(
    options: Sequence[Option],
    start: int,
    goal: int,
    start_position: ArrayLike,
    goal_position: ArrayLike,
    costs: Mapping[str, float],
    estimate: _Estimate,
    step_length: float,
    interfaces: Mapping[tuple[int, int], tuple[float, ...]],
) -> HighLevelPlan | None:
    if start == goal:
        return HighLevelPlan((), 0.0, (start,))
    graph = nx.DiGraph()
    point: dict[object, tuple[float, ...]] = {
        _START: tuple(np.asarray(start_position, float)),
        _GOAL: tuple(np.asarray(goal_position, float)),
    }
    for (i, j), p in interfaces.items():
        point[(i, j)] = point[(j, i)] = tuple(p)
    for o in options:
        i, j, k = o.states
        a, b = (i, j), (j, k)
        point[a], point[b] = o.initiation.center, o.termination.center
        graph.add_edge(a, b, weight=_cost(o, costs, estimate), option=o)
    # Interface nodes are directed: (i, j) is "at the border of s_i and s_j, entering s_j".
    for node in list(point):
        if not isinstance(node, tuple) or len(node) != 2 or not isinstance(node[0], int):
            continue
        i, j = node
        if i == start:
            graph.add_edge(
                _START, node, weight=_distance(point[_START], point[node]) / estimate.step
            )
        if j == goal:
            graph.add_edge(node, _GOAL, weight=_distance(point[node], point[_GOAL]) / estimate.step)
    if _START not in graph or _GOAL not in graph:
        return None

    def heuristic(node: object, _target: object) -> float:
        return _distance(point[node], goal_position) / step_length

    try:
        nodes = nx.astar_path(graph, _START, _GOAL, heuristic=heuristic, weight="weight")
    except nx.NetworkXNoPath:
        return None
    pairs = list(zip(nodes, nodes[1:], strict=False))
    chosen = tuple(graph.edges[a, b]["option"] for a, b in pairs if "option" in graph.edges[a, b])
    weight = float(sum(graph.edges[a, b]["weight"] for a, b in pairs))
    return HighLevelPlan(chosen, weight, tuple(nodes[1:-1]))
