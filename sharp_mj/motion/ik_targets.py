"""What an IK solve is asked and what it answers: target checks, attempts, failure messages.

:class:`~sharp_mj.motion.arm_ik.ArmIK` checks every target with these before it solves, and
reports a failed solve through :func:`failure`, which says how close the best attempt came.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sharp_mj.core.exceptions import ArgumentError, IKError
from sharp_mj.core.validation import float_array

ORIENTATION_WEIGHT = 0.1  # [m/rad], weight of the orientation error in an attempt's score
ROTATION_TOLERANCE = 1e-5  # largest |R^T R - I| entry of an accepted rotation matrix


@dataclass(frozen=True)
class Attempt:
    """How one IK attempt ended (its best configuration and its errors)."""

    q: NDArray[np.float64]
    position_error: float
    orientation_error: float | None
    converged: bool
    in_collision: bool
    iterations: int

    def score(self) -> float:
        return self.position_error + ORIENTATION_WEIGHT * (self.orientation_error or 0.0)


def rotation_angle(a: ArrayLike, b: ArrayLike) -> float:
    """Angle in [rad] of the rotation between two 3x3 rotation matrices (``a^T b``), in [0, pi]."""
    rel = np.asarray(a, dtype=float).T @ np.asarray(b, dtype=float)
    sin = 0.5 * math.hypot(rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1])
    cos = 0.5 * (float(np.trace(rel)) - 1.0)
    return math.atan2(sin, cos)


def check_position(position: ArrayLike) -> NDArray[np.float64]:
    """An end-effector target position: three finite numbers."""
    arr = float_array(position, "an IK target position")
    if arr.shape != (3,):
        raise ArgumentError(f"an IK target position must have shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"an IK target position must be finite, got {arr.tolist()}")
    return arr


def check_rotation(rotation: ArrayLike | None) -> NDArray[np.float64] | None:
    """An end-effector target rotation: a finite rotation matrix, or ``None``."""
    if rotation is None:
        return None
    arr = float_array(rotation, "an IK target rotation")
    if arr.shape != (3, 3):
        raise ArgumentError(f"an IK target rotation must be a 3x3 matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"an IK target rotation must be finite, got {arr.tolist()}")
    deviation = float(np.max(np.abs(arr.T @ arr - np.eye(3))))
    if deviation > ROTATION_TOLERANCE or np.linalg.det(arr) <= 0:
        raise ArgumentError(
            f"an IK target rotation must be a rotation matrix (orthonormal, det +1); got "
            f"|R^T R - I| = {deviation:.2g} and det {np.linalg.det(arr):.3g}"
        )
    return arr


def check_options(
    max_attempts: int, max_iterations: int, position_tolerance: float, orientation_tolerance: float
) -> None:
    """The solver's counts and tolerances in range."""
    for label, count in (("max_attempts", max_attempts), ("max_iterations", max_iterations)):
        if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
            raise ArgumentError(f"{label} must be an int >= 1, got {count!r}")
    for label, tol in (
        ("position_tolerance", position_tolerance),
        ("orientation_tolerance", orientation_tolerance),
    ):
        if not (math.isfinite(tol) and tol > 0):
            raise ArgumentError(f"{label} must be a positive finite number, got {tol}")


def failure(
    target: NDArray[np.float64],
    oriented: bool,
    best: Attempt,
    best_free: Attempt | None,
    attempts: int,
    iterations: int,
    position_tolerance: float,
    orientation_tolerance: float,
    margin: float,
) -> IKError:
    """The error of a target no attempt reached: the best residual, and whether in collision."""
    where = "(" + ", ".join(f"{v:.3f}" for v in target) + ") m"
    kind = "position and orientation" if oriented else "position-only"
    residual = f"{best.position_error * 1e3:.1f} mm"
    tolerance = f"{position_tolerance * 1e3:.1f} mm"
    if best.orientation_error is not None:
        residual += f" / {best.orientation_error:.3f} rad"
        tolerance += f" / {orientation_tolerance:.3f} rad"
    clearance = f" (clearance margin {margin * 1e3:.0f} mm)" if margin > 0 else ""
    if best.in_collision:
        state = f"in collision{clearance}"
        if best_free is None:
            state += "; every attempt ended in collision"
        else:
            state += f"; best collision-free residual {best_free.position_error * 1e3:.1f} mm"
    else:
        state = "collision-free"
    message = (
        f"IK found no collision-free configuration for the {kind} end-effector target {where}: "
        f"best residual {residual} (tolerance {tolerance}), {state}; "
        f"{attempts} attempts, {iterations} iterations"
    )
    return IKError(
        message,
        target=tuple(float(v) for v in target),
        residual=best.position_error,
        in_collision=best.in_collision,
        orientation_residual=best.orientation_error,
        free_residual=None if best_free is None else best_free.position_error,
        attempts=attempts,
        iterations=iterations,
    )
