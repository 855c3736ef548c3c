"""Exception hierarchy of sharp-mj.

Every error raised on purpose by the library derives from :class:`SharpError`, so callers can
catch the domain's errors without catching programming errors. Errors about a bad name derive
from :class:`ValueError` as well and list the valid choices; errors about a bad file name the
file and the problem.
"""

from __future__ import annotations

from collections.abc import Iterable


class SharpError(Exception):
    """Base class of every error raised on purpose by sharp-mj."""


class UnknownNameError(SharpError, ValueError):
    """A robot, environment, planner or other named thing does not exist.

    The message lists the valid choices.
    """

    def __init__(self, kind: str, name: object, choices: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.choices = tuple(sorted(choices))
        listed = ", ".join(repr(c) for c in self.choices) or "(none registered)"
        super().__init__(f"unknown {kind} {name!r}; choose one of: {listed}")


class LibraryWarning(UserWarning):
    """Something in an option library was damaged and is learned again or was rebuilt."""


class ArgumentError(SharpError, ValueError, TypeError):
    """An argument is out of its range or of the wrong kind (a negative seed, a NaN target, a
    wrong shape). It is a ``ValueError`` and a ``TypeError`` too, for callers that catch those."""


class PathError(SharpError, ValueError):
    """A path names the wrong kind of thing (a folder where a file belongs, or the reverse), or
    cannot be written."""


class DuplicateNameError(SharpError, ValueError):
    """Something with this name is registered already."""


class MapError(SharpError, ValueError):
    """An occupancy map or its YAML description is missing or malformed."""


class ModelError(SharpError, ValueError):
    """An MJCF model or a robot description is inconsistent (missing names, bad limits)."""


class TaskError(SharpError, ValueError):
    """A task definition is invalid: start or goal in collision, outside the map, bad kwargs."""


class InvalidActionError(SharpError, ValueError):
    """An action has the wrong shape or holds NaN or infinite values."""


class PlanningError(SharpError):
    """A motion planner could not be set up or failed in a way that is not a plain 'no path'."""


class IKError(SharpError):
    """Inverse kinematics found no collision-free configuration that reaches an end-effector target.

    Attributes:
        target: The end-effector target position ``(x, y, z)`` in [m].
        residual: Position error of the best configuration reached, in [m].
        in_collision: Whether that best configuration was in collision.
        orientation_residual: Orientation error of that configuration in [rad]; ``None`` for a
            position-only target.
        free_residual: Position error of the best collision-free configuration reached, in [m];
            ``None`` when every attempt ended in collision.
        attempts: Number of attempts (the initial configuration plus random restarts).
        iterations: Number of IK iterations over all attempts.
    """

    def __init__(
        self,
        message: str,
        *,
        target: tuple[float, ...] = (),
        residual: float = float("inf"),
        in_collision: bool = False,
        orientation_residual: float | None = None,
        free_residual: float | None = None,
        attempts: int = 0,
        iterations: int = 0,
    ) -> None:
        super().__init__(message)
        self.target = target
        self.residual = residual
        self.in_collision = in_collision
        self.orientation_residual = orientation_residual
        self.free_residual = free_residual
        self.attempts = attempts
        self.iterations = iterations


class WeightsError(SharpError):
    """A weights file is missing, truncated or does not match the network it is loaded into."""


class LibraryError(SharpError):
    """An option-library entry on disk is corrupted or does not match its manifest."""


class RecordingError(SharpError):
    """A recording file is truncated, corrupted, or not a recording of this project."""
