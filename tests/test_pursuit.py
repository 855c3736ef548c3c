"""Regulated pure pursuit, the opt-in follower of a car: its arc is the one the Limo's
controller drives, it reads the path's direction of travel, and it stops at cusps."""

import math

import numpy as np
import pytest

from robots_xml.limo import Limo
from sharp_mj.options import follower
from sharp_mj.options.pursuit import arc_step, pursue_path, travel_directions


def _line(x0: float, x1: float, yaw: float = 0.0) -> np.ndarray:
    xs = np.linspace(x0, x1, int(round(abs(x1 - x0) / 0.05)) + 1)
    return np.stack([xs, np.zeros_like(xs), np.full_like(xs, yaw)], axis=1)


def test_travel_directions_read_forward_reverse_and_cusps():
    forward = _line(0.0, 1.0)
    path = np.concatenate([forward, forward[::-1][1:]])  # out and back, heading kept: a cusp
    directions = travel_directions(path)
    assert directions[: len(forward) - 1].tolist() == [1.0] * (len(forward) - 1)
    assert directions[len(forward) :].tolist() == [-1.0] * (len(path) - len(forward))


def test_the_step_lies_on_the_arc_the_controller_drives():
    robot = Limo()
    path = _line(0.0, 3.0)
    u = pursue_path(robot, path, np.array([0.0, 0.12, 0.0]), lookahead=0.8)
    ahead, left = float(u[0]), float(u[1])
    # The Limo's controller steers the circle through its target, kappa = 2 left / d**2,
    # and the step's heading change is that curvature times the arc length.
    kappa = 2.0 * left / (ahead * ahead + left * left)
    assert kappa < 0  # toward the path, on the right
    assert u[2] == pytest.approx(kappa * math.hypot(ahead, left), rel=1e-3)
    assert abs(kappa) <= 1.0 / robot.turning_radius + 1e-9


def test_reverse_segments_are_driven_backward_and_the_end_is_not_overshot():
    robot = Limo()
    back = _line(2.0, 0.0)  # heading 0 while x decreases: a reverse segment
    u = pursue_path(robot, back, np.array([2.0, 0.0, 0.0]), lookahead=0.4)
    assert u[0] == pytest.approx(-robot.step_bound[0])
    u = pursue_path(robot, _line(0.0, 1.0), np.array([0.97, 0.0, 0.0]), lookahead=0.4)
    assert u[0] == pytest.approx(0.03, abs=1e-9)


def test_the_arc_step_of_a_straight_and_a_full_circle():
    assert arc_step(0.0, 0.1) == (0.1, 0.0, 0.0)
    ahead, left, turn = arc_step(1.0, math.pi)
    assert (ahead, left, turn) == pytest.approx((0.0, 2.0, math.pi), abs=1e-12)


def test_the_car_follows_by_stepping_unless_pursuit_is_chosen(monkeypatch):
    robot = Limo()
    path = _line(0.0, 3.0)
    q = np.array([0.0, 0.12, 0.0])
    stepped = follower.follow_path(robot, path, q)
    monkeypatch.setattr(follower, "CAR_FOLLOWER", "pursuit")
    pursued = follower.follow_path(robot, path, q)
    assert np.allclose(pursued, pursue_path(robot, path, q, lookahead=follower.FOLLOW_LOOKAHEAD))
    assert not np.allclose(stepped, pursued)
