"""A car's follower on the map: a manoeuvre into a wall is turned round, open space is left alone,
and a car's guide lift prices reversing (the real Limo beside S1's wall at y >= 8.5)."""

import math

import numpy as np

from robots_xml.limo import Limo
from sharp_mj.core.collision import CollisionChecker
from sharp_mj.core.world import build_world, scene_from_map
from sharp_mj.environments.buildings import shipped_map
from sharp_mj.options.maneuver import MARGIN, clear_maneuver, first_contact, footprint_outline
from sharp_mj.options.pursuit import car_path_cost

ROBOT = Limo()
S1 = shipped_map("s1")
# Facing the wall, its front 0.14 m from it (the wall's cells start at y = 8.5).
FACING_WALL = np.array([3.08, 8.2, math.pi / 2])


def _world_step(q: np.ndarray, ahead: float, left: float) -> np.ndarray:
    c, s = math.cos(q[2]), math.sin(q[2])
    return np.array([c * ahead - s * left, s * ahead + c * left, 0.0])


def _body(q: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    c, s = math.cos(q[2]), math.sin(q[2])
    return c * u[0] + s * u[1], -s * u[0] + c * u[1]


def test_a_manoeuvre_into_the_wall_is_turned_round_onto_a_reachable_arc() -> None:
    # A target just behind on the left, inside the tightest circle: the controller would drive
    # forward on right lock (away from the target's side) into the wall.
    u = _world_step(FACING_WALL, -0.02, 0.1)
    outline = footprint_outline(ROBOT)
    top = 1.0 / ROBOT.turning_radius
    assert first_contact(S1, outline, FACING_WALL, curvature=-top, direction=1.0) < 0.2
    assert first_contact(S1, outline, FACING_WALL, curvature=top, direction=-1.0) == math.inf
    out = clear_maneuver(ROBOT, S1, FACING_WALL, u)
    ahead, left = _body(FACING_WALL, out)
    assert ahead < 0 and left > 0  # backs away on left lock, turning toward the target
    assert abs(2 * left / (ahead * ahead + left * left)) <= top  # the controller drives it as is
    # The arc it asks for keeps the real footprint clear in MuJoCo.
    checker = CollisionChecker(build_world(ROBOT, scene_from_map(S1)), margin=MARGIN)
    assert checker.is_free(FACING_WALL + out)


def test_open_space_and_reachable_steps_are_left_alone() -> None:
    open_space = np.array([3.08, 7.0, math.pi / 2])
    u = _world_step(open_space, -0.02, 0.1)
    np.testing.assert_array_equal(clear_maneuver(ROBOT, S1, open_space, u), u)
    ahead = _world_step(FACING_WALL, 0.1, 0.0)  # reachable: no manoeuvre to turn round
    np.testing.assert_array_equal(clear_maneuver(ROBOT, S1, FACING_WALL, ahead), ahead)


def test_a_car_guide_costs_its_reverse_metres_and_cusps_extra() -> None:
    xs = np.linspace(0.0, 1.0, 11)
    forward = np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], axis=1)
    out_and_back = np.concatenate([forward, forward[::-1][1:]])  # heading kept: back in reverse
    cost, reverse = car_path_cost(forward)
    assert reverse == 0.0 and math.isclose(cost, 1.0)
    cost, reverse = car_path_cost(out_and_back)
    assert math.isclose(reverse, 1.0)
    assert math.isclose(cost, 1.0 + 3.0 * 1.0 + 1.0)
