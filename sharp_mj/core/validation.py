"""Argument checks that name the argument and what was wrong with it, in the project's own error.

Bad input reaches the library from the command line, from files and from user code; each check
raises :class:`~sharp_mj.core.exceptions.ArgumentError` (or the error type given) with one line saying
which argument, what it must be and what it was, instead of a bare ``ValueError`` from deep inside
numpy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sharp_mj.core.exceptions import ArgumentError, SharpError, UnknownNameError


def float_array(
    value: Any, what: str, *, error: type[SharpError] = ArgumentError, copy: bool = True
) -> NDArray[np.float64]:
    """``value`` as a float array, a copy unless ``copy=False`` (``error`` if it holds something
    that is not a number)."""
    try:
        return np.array(value, dtype=float) if copy else np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{what} must hold numbers, got {value!r}") from None


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    """``value`` is one of ``choices`` (an :class:`UnknownNameError` listing them otherwise)."""
    if value not in choices:
        raise UnknownNameError(name, value, choices)


def check_number(
    name: str,
    value: object,
    *,
    low: float,
    high: float = math.inf,
    open_low: bool = False,
    none: bool = False,
) -> None:
    """``value`` is a finite real in ``[low, high]`` (``(low, high]`` with ``open_low``), or
    ``None`` where ``none``."""
    if value is None and none:
        return
    number = value if isinstance(value, int | float) and not isinstance(value, bool) else None
    if (
        number is None
        or not math.isfinite(number)
        or number < low
        or (open_low and number == low)
        or number > high
    ):
        bounds = f"{'>' if open_low else '>='} {low:g}"
        if high < math.inf:
            bounds += f" and <= {high:g}"
        raise ArgumentError(
            f"{name} must be a finite number {bounds}{' or None' if none else ''}, got {value!r}"
        )


def check_count(name: str, value: object, *, low: int) -> None:
    """``value`` is an int (not a bool) of at least ``low``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ArgumentError(f"{name} must be an int >= {low}, got {value!r}")


__all__ = ["check_choice", "check_count", "check_number", "float_array"]
