"""Headings along a guide of a wheeled base, and the resampling of a guide's points.

A base that turns in place drives only along its heading, forwards or backwards, so a guide
lifted into SE(2) gets its end headings from the position guide's direction and its inner
headings from the direction of travel (:func:`headings_along_travel`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray


def end_headings(
    position: NDArray[np.float64],
    direction: float,
    valid: Callable[[NDArray[np.float64]], bool],
    *,
    keep: int = 2,
) -> list[NDArray[np.float64]]:
    """Up to ``keep`` valid configurations at ``position``, headings nearest ``direction``.

    Candidates are the 16 headings ``direction + k pi / 8``, ranked by their angle to the line
    of ``direction`` (forwards or backwards, as the wheeled bases drive both ways); where fewer
    of them are valid (a base in a tight spot, free in a narrow range of headings only), the 48
    headings between them, ranked the same way.
    """

    def rank(k: int) -> float:  # k in 64ths of a turn
        return min(k % 32, 32 - k % 32) + 0.1 * (k >= 32) + 100 * (k % 4 != 0)

    found = []
    for k in sorted(range(64), key=rank):
        q = np.array([*position, wrap(direction + k * np.pi / 32)])
        if valid(q):
            found.append(q)
            if len(found) == keep:
                break
    return found


def headings_along_travel(
    path: NDArray[np.float64], valid: Callable[[NDArray[np.float64]], bool]
) -> NDArray[np.float64]:
    """``path`` with the headings a base that turns in place drives it with.

    An SE(2) plan may slide the base sideways and swing its heading round as it goes (one S1
    guide turned it 300 degrees on the way through a door). Such a base only drives along its
    heading, forwards or backwards, so its heading follows the direction of travel, and the
    guide follower, which matches the base's heading against the guide's, then stalls where
    the two part. Each configuration's heading is therefore chosen among the direction of
    travel there, its reverse and the plan's own, by dynamic programming for the least turning
    in all, with every chosen configuration valid and the midpoint of every step between them
    too (the plan's own steps are valid as planned).
    """
    n = len(path)
    if n < 3:
        return np.asarray(path)
    xy = np.asarray(path[:, :2], dtype=float)
    ahead = np.vstack([xy[1:], xy[-1:]]) - np.vstack([xy[:1], xy[:-1]])
    travel = np.arctan2(ahead[:, 1], ahead[:, 0])
    # Candidates per point: the plan's own heading first (always valid), then along and against
    # the direction of travel where valid.
    options: list[list[float]] = []
    for k in range(n):
        own = float(path[k, 2])
        found = [own]
        for yaw in (wrap(float(travel[k])), wrap(float(travel[k]) + np.pi)):
            if valid(np.array([xy[k, 0], xy[k, 1], yaw])):
                found.append(yaw)
        options.append(found)
    cost = np.zeros(len(options[0]))
    back: list[list[int]] = []
    for k in range(1, n):
        here = np.full(len(options[k]), np.inf)
        choice = [0] * len(options[k])
        mid = (xy[k - 1] + xy[k]) / 2
        for j, yaw in enumerate(options[k]):
            for i, before in enumerate(options[k - 1]):
                if not np.isfinite(cost[i]):
                    continue
                turn = wrap(yaw - before)
                total = cost[i] + abs(turn)
                if total >= here[j]:
                    continue
                if (i, j) != (0, 0) and not valid(np.array([mid[0], mid[1], before + turn / 2])):
                    continue
                here[j], choice[j] = total, i
        cost = here
        back.append(choice)
    j = int(np.argmin(cost))
    headings = [options[-1][j]]
    for k in range(n - 1, 0, -1):
        j = back[k - 1][j]
        headings.append(options[k - 1][j])
    out = np.array(path, dtype=float)
    out[:, 2] = headings[::-1]
    return out


def direction(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """The heading [rad] from ``a`` to ``b`` (0 where they coincide)."""
    d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    return float(np.arctan2(d[1], d[0])) if np.any(d) else 0.0


def wrap(angle: float) -> float:
    """``angle`` in ``[-pi, pi)``."""
    return float(np.remainder(angle + np.pi, 2 * np.pi) - np.pi)


def resample(points: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """Points along the polyline ``points``, consecutive ones less than ``step`` apart, ends kept."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    total = float(seg.sum())
    if total == 0.0:
        return np.asarray(points[[0, -1]])
    n = int(np.floor(total / step)) + 2
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, total, n)
    return np.stack([np.interp(t, s, points[:, d]) for d in range(points.shape[1])], axis=1)
