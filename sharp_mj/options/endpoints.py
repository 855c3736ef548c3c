"""Options and their endpoints (paper Sec. 3.2.1, Def. 4-7).

An option ``o = <I_o, beta_o, G_o, pi_o>`` moves the robot from its initiation set to its
termination set. Both sets are balls of radius ``t`` around a centre, restricted to given abstract
states:

* a **centroid option** ``o_ij`` (Def. 5) goes from the centroid region of state ``s_i`` (the
  points of ``s_i`` within ``t`` of its region centroid, Def. 4) to that of a neighbour ``s_j``;
* an **interface option** ``o_ijk`` (Def. 7) goes from the interface region of ``(s_i, s_j)``
  (points of ``s_i`` or ``s_j`` within ``t`` of their border point, Def. 6) to that of
  ``(s_j, s_k)``.

The option may visit only the abstract states its endpoints touch (``allowed``): leaving them is
a drift (pseudo-reward ``r_p``, App. C). The task-specific options ``pi_0`` (start to the first
initiation set) and ``pi_{n+1}`` (last termination set to the goal) are :class:`Option` too, of
kind ``"initial"`` and ``"final"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.abstraction.planar import Abstraction
from sharp_mj.abstraction.workspace_abstraction import WorkspaceAbstraction
from sharp_mj.core.exceptions import UnknownNameError

OptionKind = Literal["centroid", "interface", "initial", "final"]
ENDPOINT_KINDS = ("centroid", "interface")
DEFAULT_RADIUS = 0.5  # [m], the threshold distance t
AnyAbstraction = Abstraction | WorkspaceAbstraction  # a base's map or an arm's workspace


class StateAbstraction(Protocol):
    """What the option machinery needs from an abstraction (planar or workspace)."""

    def alpha(self, x: ArrayLike) -> int: ...

    def position(self, x: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class Region:
    """A ball of ``radius`` around ``center`` (positions), restricted to abstract ``states``."""

    center: tuple[float, ...]
    radius: float
    states: tuple[int, ...]

    def contains(self, position: ArrayLike, state: int) -> bool:
        """Whether a position in abstract state ``state`` lies in the region."""
        if state not in self.states:
            return False
        p = np.asarray(position, dtype=float)[: len(self.center)]
        return float(np.linalg.norm(p - np.asarray(self.center))) < self.radius


@dataclass(frozen=True)
class Option:
    """One option's endpoints (its guide and policy live in the option library).

    Attributes:
        id: Stable identifier: ``"c3-5"``, ``"i3-5-7"``, ``"start"``, ``"goal"``.
        kind: Centroid, interface, initial or final.
        states: The abstract states named by the option (``(i, j)`` or ``(i, j, k)``).
        initiation: The initiation set ``I_o``.
        termination: The termination set ``beta_o``.
        allowed: Abstract states the option may visit; any other is a drift.
    """

    id: str
    kind: OptionKind
    states: tuple[int, ...]
    initiation: Region
    termination: Region
    allowed: tuple[int, ...]

    @property
    def source(self) -> int:
        """The abstract state the option leaves from (for A*)."""
        return self.states[0]

    @property
    def target(self) -> int:
        """The abstract state the option ends in (for A*): ``s_j`` or, for interface options, the
        node ``(s_j, s_k)`` is represented by ``states[1:]``."""
        return self.states[-1]

    @property
    def euclidean_cost(self) -> float:
        """Initial cost estimate: the distance between the two set centres (Alg. 1, Sec. 3.3)."""
        a = np.asarray(self.initiation.center)
        b = np.asarray(self.termination.center)
        return float(np.linalg.norm(a - b))


def centroid_region(abstraction: AnyAbstraction, i: int, t: float) -> Region:
    """Def. 4: points of ``s_i`` within ``t`` of its region centroid."""
    return Region(tuple(float(v) for v in abstraction.centroids[i]), t, (i,))


def interface_region(abstraction: AnyAbstraction, i: int, j: int, t: float) -> Region:
    """Def. 6: points of ``s_i`` or ``s_j`` within ``t`` of their interface point."""
    return Region(tuple(abstraction.interface(i, j)), t, (min(i, j), max(i, j)))


def centroid_options(abstraction: AnyAbstraction, t: float = DEFAULT_RADIUS) -> list[Option]:
    """Def. 5: one option per ordered pair of neighbouring states."""
    options = []
    for a, b in abstraction.neighbours:
        for i, j in ((a, b), (b, a)):
            options.append(
                Option(
                    id=f"c{i}-{j}",
                    kind="centroid",
                    states=(i, j),
                    initiation=centroid_region(abstraction, i, t),
                    termination=centroid_region(abstraction, j, t),
                    allowed=tuple(sorted((i, j))),
                )
            )
    return options


def interface_options(abstraction: AnyAbstraction, t: float = DEFAULT_RADIUS) -> list[Option]:
    """Def. 7: one option per chain ``(s_i, s_j, s_k)`` of neighbours with ``i != k``."""
    options = []
    for j in abstraction.states:
        around = abstraction.neighbours_of(j)
        for i in around:
            for k in around:
                if i == k:
                    continue
                options.append(
                    Option(
                        id=f"i{i}-{j}-{k}",
                        kind="interface",
                        states=(i, j, k),
                        initiation=interface_region(abstraction, i, j, t),
                        termination=interface_region(abstraction, j, k, t),
                        allowed=tuple(sorted({i, j, k})),
                    )
                )
    return options


def synthesize_options(
    abstraction: AnyAbstraction, kind: str, t: float = DEFAULT_RADIUS
) -> list[Option]:
    """The task-independent options of ``kind`` (``"centroid"`` or ``"interface"``)."""
    if kind == "centroid":
        return centroid_options(abstraction, t)
    if kind == "interface":
        return interface_options(abstraction, t)
    raise UnknownNameError("option kind", kind, ENDPOINT_KINDS)


def initial_option(
    start_position: ArrayLike,
    start_state: int,
    first: Region,
    t: float,
    *,
    room: Sequence[int] = (),
) -> Option:
    """``pi_0``: from the start configuration to the first option's initiation set, visiting
    the states of both and those of ``room`` (where a car may turn to its first heading)."""
    start = tuple(float(v) for v in np.asarray(start_position, dtype=float))
    allowed = tuple(sorted({start_state, *first.states, *room}))
    return Option(
        id="start",
        kind="initial",
        states=(start_state,),
        initiation=Region(start, t, (start_state,)),
        termination=first,
        allowed=allowed,
    )


def final_option(
    last: Region, goal_position: ArrayLike, goal_state: int, tolerance: float
) -> Option:
    """``pi_{n+1}``: from the last termination set to the goal region."""
    goal = tuple(float(v) for v in np.asarray(goal_position, dtype=float))
    allowed = tuple(sorted({goal_state, *last.states}))
    return Option(
        id="goal",
        kind="final",
        states=(goal_state,),
        initiation=last,
        termination=Region(goal, tolerance, (goal_state,)),
        allowed=allowed,
    )
