"""Value types of geometric motion planning: spaces, validity functions, statuses and results.

These types hold plain numpy data and import no planning library; :mod:`sharp_mj.motion.ompl_adapter`
answers queries with OMPL. Configurations are numpy vectors: ``(x, y)`` or ``(q1, ..., qn)`` in a
real vector space and ``(x, y, yaw)`` in the SE(2) family, with yaw wrapped into ``[-pi, pi)``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Final, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import PlanningError, UnknownNameError

SpaceKind = Literal["real_vector", "se2", "reeds_shepp", "dubins"]
SPACE_KINDS: Final[tuple[SpaceKind, ...]] = ("real_vector", "se2", "reeds_shepp", "dubins")

Validity = Callable[[NDArray[np.float64]], bool]
"""A validity function: ``True`` when configuration ``q`` is allowed (collision-free, in region)."""


class PlanStatus(enum.Enum):
    """How a planning query ended. Compare with ``is``; a status has no truth value."""

    EXACT = "exact"
    """A path that reaches the goal within the goal tolerance."""
    APPROXIMATE = "approximate"
    """The path that got closest to the goal (only with ``accept_approximate=True``)."""
    NO_SOLUTION = "no_solution"
    """The time limit passed without a path to the goal."""
    INVALID_START = "invalid_start"
    """The start fails the validity function or lies outside the bounds."""
    INVALID_GOAL = "invalid_goal"
    """The goal fails the validity function or lies outside the bounds."""

    def __bool__(self) -> bool:
        raise TypeError("a PlanStatus has no truth value; compare it with PlanStatus.EXACT")


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64]:
    """Angles [rad] wrapped into ``[-pi, pi)``."""
    wrapped = np.mod(np.asarray(angle, dtype=float) + math.pi, 2 * math.pi) - math.pi
    return np.where(wrapped >= math.pi, wrapped - 2 * math.pi, wrapped)


@dataclass(frozen=True)
class PlanningSpace:
    """A configuration space to plan in.

    Use the constructors :meth:`real_vector`, :meth:`se2`, :meth:`reeds_shepp` and
    :meth:`dubins` rather than the fields.

    Attributes:
        kind: ``"real_vector"`` (``q = (q1..qn)``, straight segments) or one of the SE(2) family
            ``"se2"`` (straight segments in ``(x, y)``, shortest rotation in yaw),
            ``"reeds_shepp"`` (car that drives both ways) and ``"dubins"`` (forward-only car).
        low: Lower bounds, per dimension for real vectors, ``(xmin, ymin)`` for SE(2) [m].
        high: Upper bounds, same layout as ``low``.
        turning_radius: Minimum turning radius [m] of the Reeds-Shepp and Dubins cars.
    """

    kind: SpaceKind
    low: tuple[float, ...]
    high: tuple[float, ...]
    turning_radius: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in SPACE_KINDS:
            raise UnknownNameError("planning space kind", self.kind, SPACE_KINDS)
        low = tuple(float(v) for v in self.low)
        high = tuple(float(v) for v in self.high)
        if len(low) != len(high) or not low:
            raise PlanningError(f"low and high need the same non-zero length, got {low}, {high}")
        if self.kind != "real_vector" and len(low) != 2:
            raise PlanningError(f"a {self.kind} space takes (x, y) bounds, got {len(low)} values")
        if not all(math.isfinite(v) for v in low + high):
            raise PlanningError(f"bounds must be finite, got low={low}, high={high}")
        if not all(lo < hi for lo, hi in zip(low, high, strict=True)):
            raise PlanningError(f"need low < high in every dimension, got low={low}, high={high}")
        needs_radius = self.kind in ("reeds_shepp", "dubins")
        r = self.turning_radius
        if needs_radius and (r is None or not math.isfinite(r) or r <= 0):
            raise PlanningError(f"a {self.kind} space needs a turning_radius > 0, got {r}")
        if not needs_radius and r is not None:
            raise PlanningError(f"a {self.kind} space takes no turning_radius, got {r}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "turning_radius", None if r is None else float(r))

    @classmethod
    def real_vector(cls, low: ArrayLike, high: ArrayLike) -> PlanningSpace:
        """``R^n`` with per-dimension bounds ``low[i] < high[i]``."""
        lo = np.atleast_1d(np.asarray(low, dtype=float))
        hi = np.atleast_1d(np.asarray(high, dtype=float))
        return cls("real_vector", tuple(lo.tolist()), tuple(hi.tolist()))

    @classmethod
    def se2(cls, xmin: float, xmax: float, ymin: float, ymax: float) -> PlanningSpace:
        """SE(2): position bounds in [m], yaw unbounded (wrapped)."""
        return cls("se2", (xmin, ymin), (xmax, ymax))

    @classmethod
    def reeds_shepp(
        cls, xmin: float, xmax: float, ymin: float, ymax: float, *, turning_radius: float
    ) -> PlanningSpace:
        """SE(2) with Reeds-Shepp curves of the given turning radius [m] as segments."""
        return cls("reeds_shepp", (xmin, ymin), (xmax, ymax), turning_radius)

    @classmethod
    def dubins(
        cls, xmin: float, xmax: float, ymin: float, ymax: float, *, turning_radius: float
    ) -> PlanningSpace:
        """SE(2) with forward-only Dubins curves of the given turning radius [m] as segments."""
        return cls("dubins", (xmin, ymin), (xmax, ymax), turning_radius)

    @property
    def is_se2(self) -> bool:
        """Whether configurations are ``(x, y, yaw)``."""
        return self.kind != "real_vector"

    @property
    def dim(self) -> int:
        """Length of a configuration vector."""
        return 3 if self.is_se2 else len(self.low)

    def normalize(self, q: ArrayLike, *, what: str = "configuration") -> NDArray[np.float64]:
        """``q`` as a float vector with yaw wrapped; raises :class:`PlanningError` if malformed."""
        arr = np.array(q, dtype=float).reshape(-1) if np.ndim(q) <= 1 else None
        if arr is None or arr.shape != (self.dim,):
            raise PlanningError(
                f"{what} must be a vector of length {self.dim} for a {self.kind} space, "
                f"got shape {np.shape(q)}"
            )
        if not np.all(np.isfinite(arr)):
            raise PlanningError(f"{what} holds NaN or infinite values: {arr}")
        if self.is_se2:
            arr[2] = float(wrap_angle(arr[2]))
        return arr

    def normalize_path(self, path: ArrayLike) -> NDArray[np.float64]:
        """``path`` as an ``(n, dim)`` float array with yaw wrapped."""
        arr = np.array(path, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != self.dim:
            raise PlanningError(
                f"a path must be an (n, {self.dim}) array for a {self.kind} space, "
                f"got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise PlanningError("the path holds NaN or infinite values")
        if self.is_se2:
            arr[:, 2] = wrap_angle(arr[:, 2])
        return arr

    def contains(self, q: ArrayLike) -> bool:
        """Whether ``q`` lies inside the position bounds (inclusive)."""
        pos = np.asarray(q, dtype=float)[: len(self.low)]
        return bool(np.all(pos >= self.low) and np.all(pos <= self.high))


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The outcome of one planning query.

    Attributes:
        status: How the query ended.
        path: ``(n, dim)`` configurations from start to goal, read-only; ``(0, dim)`` without one.
        planning_time_s: Wall-clock time [s] of the whole call: checks, solve, simplification
            and interpolation.
        validity_checks: Number of calls to the validity function during the call.
        path_length: Length of ``path`` in the space's distance, 0 without a path: [m] in
            ``R^2``; in SE(2) the position distance [m] plus 0.5 per [rad] of rotation; the
            car's curve length [m] for Reeds-Shepp and Dubins.
    """

    status: PlanStatus
    path: NDArray[np.float64] = field(repr=False)
    planning_time_s: float
    validity_checks: int
    path_length: float

    @property
    def solved(self) -> bool:
        """``True`` only for an exact solution."""
        return self.status is PlanStatus.EXACT


def restrict_to_regions(is_valid: Validity, *regions: Validity) -> Validity:
    """``is_valid`` AND "inside at least one of ``regions``".

    This keeps a plan inside a union of regions beyond avoiding obstacles, e.g. an option guide
    inside its two abstract states: ``restrict_to_regions(checker.is_free, in_a, in_b)``.
    """
    if not regions:
        raise PlanningError("restrict_to_regions needs at least one region")

    def restricted(q: NDArray[np.float64]) -> bool:
        return bool(is_valid(q)) and any(bool(region(q)) for region in regions)

    return restricted


__all__ = [
    "SPACE_KINDS",
    "PlanResult",
    "PlanStatus",
    "PlanningSpace",
    "SpaceKind",
    "Validity",
    "restrict_to_regions",
    "wrap_angle",
]
