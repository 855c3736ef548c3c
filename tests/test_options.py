"""Options: endpoints (Def. 4-7), guides (Def. 8), the pseudo-reward (Def. 9), A*."""

from __future__ import annotations

import numpy as np
import pytest

from sharp_mj.core.exceptions import UnknownNameError
from sharp_mj.options.endpoints import centroid_options, interface_options, synthesize_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward, RewardEvent
from sharp_mj.planning.high_level_plan import plan_options
from sharp_mj.robots_xml import get_robot
from tests.planner_maps import state_of_room, three_room_abstraction


@pytest.fixture(scope="module")
def abstraction():
    return three_room_abstraction()


def test_three_rooms_give_a_chain_of_states(abstraction) -> None:
    assert abstraction.n_states == 3
    left, middle, right = (state_of_room(abstraction, x) for x in (2.0, 6.0, 10.0))
    assert len({left, middle, right}) == 3
    pairs = {tuple(sorted(p)) for p in abstraction.neighbours}
    assert pairs == {tuple(sorted((left, middle))), tuple(sorted((middle, right)))}


def test_centroid_options_one_per_ordered_neighbour_pair(abstraction) -> None:
    options = centroid_options(abstraction, 0.5)
    assert len(options) == 2 * len(abstraction.neighbours) == 4
    for o in options:
        i, j = o.states
        assert abstraction.are_neighbours(i, j)
        np.testing.assert_allclose(o.initiation.center, abstraction.centroids[i])
        np.testing.assert_allclose(o.termination.center, abstraction.centroids[j])
        assert set(o.allowed) == {i, j}
        # Def. 4: the centroid region holds the centroid and only points of its state.
        c = abstraction.centroids[i]
        assert o.initiation.contains(c, abstraction.alpha(c))
        assert not o.initiation.contains(c + [0.6, 0.0], abstraction.alpha(c + [0.6, 0.0]))


def test_interface_options_for_every_chain(abstraction) -> None:
    options = interface_options(abstraction, 0.5)
    left, middle, right = (state_of_room(abstraction, x) for x in (2.0, 6.0, 10.0))
    assert sorted(o.states for o in options) == sorted(
        [(left, middle, right), (right, middle, left)]
    )
    o = next(o for o in options if o.states == (left, middle, right))
    np.testing.assert_allclose(o.initiation.center, abstraction.interface(left, middle))
    np.testing.assert_allclose(o.termination.center, abstraction.interface(middle, right))
    # The interface points lie in the doors (x = 4 m and 8 m), the most open border cells.
    assert abs(o.initiation.center[0] - 4.0) < 0.3 and abs(o.termination.center[0] - 8.0) < 0.3
    with pytest.raises(UnknownNameError, match="centroid"):
        synthesize_options(abstraction, "corner")


@pytest.mark.parametrize("kind", ["centroid", "interface"])
def test_guides_stay_in_their_states_and_respect_spacing(abstraction, kind: str) -> None:
    planner = PlanarGuidePlanner(abstraction, get_robot("point"), epsilon=0.1)
    for option in synthesize_options(abstraction, kind, 0.5):
        guide = planner.plan(option, seed=1)
        assert guide is not None, option.id
        pts = guide.points
        np.testing.assert_allclose(pts[0], option.initiation.center)
        np.testing.assert_allclose(pts[-1], option.termination.center)
        assert set(abstraction.alpha_many(pts).tolist()) <= set(option.allowed)
        assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() < 0.5  # closer than t
        clearance = np.array([planner.clearance_at(p) for p in pts])
        assert clearance.min() >= get_robot("point").footprint.inscribed_radius


def test_guides_are_planned_in_the_box_of_their_states_the_same_for_a_seed(abstraction) -> None:
    planner = PlanarGuidePlanner(abstraction, get_robot("point"), epsilon=0.1)
    occ = abstraction.occupancy
    rows, cols = np.indices(abstraction.labels.shape)
    xy = occ.center_of(np.stack([rows, cols], axis=-1))
    for option in centroid_options(abstraction, 0.5):
        xmin, xmax, ymin, ymax = planner.allowed_bounds(option.allowed)
        mine = np.isin(abstraction.labels, option.allowed)
        inside = (
            (xy[..., 0] > xmin) & (xy[..., 0] < xmax) & (xy[..., 1] > ymin) & (xy[..., 1] < ymax)
        )
        assert inside[mine].all()  # every cell of the option's states
        assert not inside[abstraction.labels >= 0].all()  # not the whole map: a third room
        guide = planner.plan(option, seed=5)
        assert guide is not None
        np.testing.assert_array_equal(guide.points, planner.plan(option, seed=5).points)


def test_an_option_without_a_guide_is_infeasible(abstraction) -> None:
    from dataclasses import replace

    planner = PlanarGuidePlanner(abstraction, get_robot("point"), epsilon=0.5, max_checks=2_000)
    option = centroid_options(abstraction, 0.5)[0]
    # 0.2 m radius + 0.5 m exceeds the doors' 0.6 m half-width: the planner falls back to less
    # clearance and still finds a guide.
    guide = planner.plan(option, seed=0)
    assert guide is not None and guide.epsilon < 0.5
    # An option from the left room to the right one that may not enter the middle room.
    left, right = state_of_room(abstraction, 2.0), state_of_room(abstraction, 10.0)
    far = replace(
        option,
        id="c-far",
        initiation=replace(
            option.initiation, center=tuple(abstraction.centroids[left]), states=(left,)
        ),
        termination=replace(
            option.termination, center=tuple(abstraction.centroids[right]), states=(right,)
        ),
        allowed=(left, right),
    )
    assert planner.plan(far, seed=0) is None


def test_a_base_option_without_a_configuration_space_plan_is_infeasible() -> None:
    """On S1 the Husky cannot leave the door at (2.05, 8.55) for the corridor's east end
    without its centre crossing a third state (the state below the corridor reaches up to
    0.5 m under the wall): a disc's position guide exists, the base's lift does not."""
    from sharp_mj import tasks
    from sharp_mj.abstraction.planar import build_abstraction

    env = tasks.load("husky", "s1", task_kwargs={"task_id": 0})
    abstraction = build_abstraction(robot=env.physics.robot, env=env.physics.world.scene.occupancy)
    planner = PlanarGuidePlanner(abstraction, env.physics.robot, world=env.physics.world)
    door, east = abstraction.alpha([2.05, 8.55]), abstraction.alpha([7.25, 7.55])
    by_states = {o.states: o for o in centroid_options(abstraction, 0.5)}
    option = by_states[(door, east)]
    disc = PlanarGuidePlanner(abstraction, env.physics.robot)  # no world: positions only
    assert disc.plan(option, seed=0) is not None
    assert planner.plan(option, seed=0) is None
    # Into the room below from the same door, the base's guide is a configuration-space plan.
    below = abstraction.alpha([2.6, 6.6])
    lifted = planner.plan(by_states[(door, below)], seed=0)
    assert lifted is not None and lifted.configurations is not None


def test_every_reward_case(abstraction) -> None:
    option = centroid_options(abstraction, 0.5)[0]
    guide = PlanarGuidePlanner(abstraction, get_robot("point")).plan(option, seed=0)
    reward = PseudoReward(option, guide)
    i, j = option.states
    end = np.asarray(option.termination.center)
    # r_t in the termination set
    assert reward(end, j) == (1000.0, RewardEvent.TERMINATED)
    # r_p in any other state
    other = next(s for s in abstraction.states if s not in option.allowed)
    assert reward(end, other) == (-100.0, RewardEvent.DRIFTED)
    # -(d(x, n(x)) + d(n(x), p_n)) otherwise
    x = guide.points[3] + [0.0, 0.3]
    value, event = reward(x, i)
    k = reward.nearest(x)
    expected = -(
        np.linalg.norm(x - guide.points[k]) + np.linalg.norm(guide.points[k] - guide.points[-1])
    )
    assert event is RewardEvent.PROGRESS and value == pytest.approx(expected)
    arc = PseudoReward(option, guide, variant="arc_length")
    remaining = np.linalg.norm(np.diff(guide.points[k:], axis=0), axis=1).sum()
    assert arc(x, i)[0] == pytest.approx(-(np.linalg.norm(x - guide.points[k]) + remaining))
    with pytest.raises(UnknownNameError):
        PseudoReward(option, guide, variant="sparse")


def test_astar_picks_the_cheaper_route_and_avoids_infeasible_options(abstraction) -> None:
    options = centroid_options(abstraction, 0.5)
    left, middle, right = (state_of_room(abstraction, x) for x in (2.0, 6.0, 10.0))
    kwargs = dict(
        start_state=left,
        goal_state=right,
        start_position=[1.0, 2.0],
        goal_position=[11.0, 2.0],
        step_length=0.1,
    )
    plan = plan_options(options, costs={}, **kwargs)
    assert [o.states for o in plan.options] == [(left, middle), (middle, right)]
    # Excluding an option on the only route leaves no plan.
    blocked = next(o.id for o in options if o.states == (middle, right))
    assert plan_options(options, costs={}, excluded={blocked}, **kwargs) is None
    assert plan_options(options, costs={}, **{**kwargs, "goal_state": left}).options == ()


def test_astar_chooses_by_learned_cost() -> None:
    from sharp_mj.options.endpoints import Option, Region

    def option(i: int, j: int) -> Option:
        return Option(
            f"c{i}-{j}",
            "centroid",
            (i, j),
            Region((float(i), 0.0), 0.5, (i,)),
            Region((float(j), 0.0), 0.5, (j,)),
            (i, j),
        )

    # 0 -> 1 -> 3 and 0 -> 2 -> 3 are equally long; learned costs decide.
    options = [option(0, 1), option(1, 3), option(0, 2), option(2, 3)]
    kwargs = dict(
        start_state=0, goal_state=3, start_position=[0, 0], goal_position=[3, 0], step_length=1.0
    )
    via1 = plan_options(options, costs={"c0-2": 50.0}, **kwargs)
    via2 = plan_options(options, costs={"c0-1": 50.0}, **kwargs)
    assert [o.id for o in via1.options] == ["c0-1", "c1-3"]
    assert [o.id for o in via2.options] == ["c0-2", "c2-3"]


def test_astar_calibrates_unlearned_options_by_the_learned_ones() -> None:
    from sharp_mj.core.exceptions import PlanningError
    from sharp_mj.options.endpoints import Option, Region
    from sharp_mj.planning.high_level_plan import estimate_scale

    centre = {0: (0.0, 0.0), 1: (1.0, 0.0), 2: (1.5, 1.3), 3: (3.0, 0.0), 4: (0.0, 2.0)}

    def option(i: int, j: int) -> Option:
        return Option(
            f"c{i}-{j}", "centroid", (i, j),
            Region(centre[i], 0.5, (i,)), Region(centre[j], 0.5, (j,)), (i, j),
        )  # fmt: skip

    options = [option(0, 1), option(1, 3), option(0, 2), option(2, 3), option(0, 4)]
    # The learned options took twice their estimate (1, 2 and 2 steps of 1 m); the way
    # through state 2 is unlearned, estimated at 3.97 steps against 6 learned ones.
    costs = {"c0-1": 2.0, "c1-3": 4.0, "c0-4": 4.0}
    assert estimate_scale(options, costs, 1.0) == pytest.approx(2.0)
    assert estimate_scale(options, {"c0-1": 2.0, "c1-3": 4.0}, 1.0) == 1.0  # too few
    assert estimate_scale(options, {k: v / 4 for k, v in costs.items()}, 1.0) == 1.0
    kwargs = dict(
        start_state=0, goal_state=3, start_position=[0, 0], goal_position=[3, 0], step_length=1.0
    )
    plain = plan_options(options, costs=costs, **kwargs)
    assert [o.id for o in plain.options] == ["c0-2", "c2-3"]
    assert plain.cost == pytest.approx(2 * np.hypot(1.5, 1.3))
    scaled = plan_options(options, costs=costs, estimate_scale=2.0, **kwargs)
    assert [o.id for o in scaled.options] == ["c0-1", "c1-3"] and scaled.cost == 6.0
    # The offset is added to every unlearned option's estimate, never to learned costs.
    offset = plan_options(options, costs=costs, estimate_offset=1.1, **kwargs)
    assert [o.id for o in offset.options] == ["c0-1", "c1-3"]
    fresh = plan_options(options, costs={}, estimate_offset=1.1, **kwargs)
    assert fresh.cost == pytest.approx(3.0 + 2 * 1.1)
    for bad in ({"estimate_scale": 0.5}, {"estimate_scale": float("nan")}, {"estimate_offset": -1}):
        with pytest.raises(PlanningError, match="estimate_"):
            plan_options(options, costs=costs, **kwargs, **bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("robot_name", ["husky", "limo"])
def test_wheeled_guides_are_planned_with_the_real_footprint(robot_name: str, tmp_path) -> None:
    from sharp_mj import tasks
    from sharp_mj.core.collision import CollisionChecker
    from sharp_mj.core.maps import save_map
    from tests.planner_maps import three_room_map

    abstraction = three_room_abstraction(robot_name)
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    env = tasks.load(robot_name, path, task_kwargs={"start": (2.0, 2.0), "goal": (10.0, 2.0)})
    world = env.physics.world
    robot = world.robot
    planner = PlanarGuidePlanner(abstraction, robot, world=world)
    exact = CollisionChecker(world)
    for option in centroid_options(abstraction, 0.5):
        guide = planner.plan(option, seed=0)
        assert guide is not None and guide.configurations is not None, option.id
        q = guide.configurations
        assert q.shape == (len(guide.points), 3)
        np.testing.assert_array_equal(q[:, :2], guide.points)
        np.testing.assert_allclose(q[0, :2], option.initiation.center, atol=1e-9)
        np.testing.assert_allclose(q[-1, :2], option.termination.center, atol=1e-9)
        assert all(exact.is_free(c) for c in q), option.id  # the body, not only a disc
        assert set(abstraction.alpha_many(guide.points).tolist()) <= set(option.allowed)
        assert np.linalg.norm(np.diff(guide.points, axis=0), axis=1).max() < 0.5
        # Passing a door along x, the base faces along x (forwards or backwards) in the door.
        door_x = (option.initiation.center[0] + option.termination.center[0]) / 2  # 4 or 8 m
        assert door_x in (pytest.approx(4.0, abs=0.3), pytest.approx(8.0, abs=0.3))
        in_door = np.abs(q[:, 0] - door_x) < 0.15
        assert in_door.any()
        heading = np.abs(np.cos(q[in_door, 2]))
        assert heading.min() > 0.8, (option.id, q[in_door])


def test_option_episodes_start_clear_of_obstacles_with_any_yaw(tmp_path) -> None:
    from sharp_mj import tasks
    from sharp_mj.core.collision import CollisionChecker
    from sharp_mj.core.maps import save_map
    from sharp_mj.options.pseudo_reward import PseudoReward
    from sharp_mj.options.task import make_option_environment
    from sharp_mj.options.termination import START_MARGIN
    from tests.planner_maps import three_room_map

    abstraction = three_room_abstraction("husky")
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load("husky", path, task_kwargs={"start": (2.0, 2.0), "goal": (10.0, 2.0)})
    world = base.physics.world
    option = centroid_options(abstraction, 0.5)[0]
    guide = PlanarGuidePlanner(abstraction, world.robot, world=world).plan(option, seed=0)
    env = make_option_environment(base, abstraction, PseudoReward(option, guide), seed=4)
    clear = CollisionChecker(world, margin=START_MARGIN)
    yaws = []
    for _ in range(40):
        env.reset()
        q = env.physics.configuration()
        assert option.initiation.contains(q[:2], abstraction.alpha(q))
        assert clear.is_free(q)
        yaws.append(q[2])
    # Room centres leave every heading open: the starts cover the circle.
    hist, _ = np.histogram(yaws, bins=4, range=(-np.pi, np.pi))
    assert hist.min() >= 4, hist


def test_a_turning_in_place_base_drives_its_guide_along_the_direction_of_travel() -> None:
    from sharp_mj.options.headings import headings_along_travel

    # An SE(2) plan along a straight line that swings the heading round by 300 degrees.
    n = 20
    path = np.column_stack(
        [
            np.linspace(0.0, 3.8, n),
            np.zeros(n),
            np.remainder(np.linspace(2.2, 2.2 - 5.3, n), 2 * np.pi),
        ]
    )
    free = headings_along_travel(path, lambda q: True)
    np.testing.assert_allclose(free[:, :2], path[:, :2])
    assert np.allclose(np.abs(np.sin(free[:, 2])), 0.0, atol=1e-9)  # along x, either way
    assert len(set(np.round(np.cos(free[:, 2]), 6))) == 1  # one way all along: no half turn
    # Where no heading along the travel is valid, the plan's own is kept.
    blocked = headings_along_travel(
        path, lambda q: not (1.0 < q[0] < 2.0 and abs(np.sin(q[2])) < 0.1)
    )
    inside = (path[:, 0] > 1.0) & (path[:, 0] < 2.0)
    np.testing.assert_allclose(blocked[inside, 2], path[inside, 2])


def test_the_guide_follower_takes_a_heading_and_its_reverse_alike_for_a_base_that_turns_in_place():
    from sharp_mj.options.follower import follow_path

    husky = get_robot("husky")
    path = np.column_stack([np.linspace(0.0, 2.0, 21), np.zeros(21), np.zeros(21)])
    backwards = np.array([0.5, 0.0, np.pi])
    reversible = follow_path(husky, path, backwards, reversible=True)
    assert reversible[0] > 0.05 and abs(reversible[2]) < 1e-9  # drives on, no turn
    strict = follow_path(husky, path, backwards)
    assert abs(strict[2]) == pytest.approx(husky.step_bound[2])  # turns round


def test_an_option_planned_around_stays_out_while_there_is_a_way_without_it() -> None:
    from functools import partial

    from sharp_mj.options.endpoints import Option, Region
    from sharp_mj.planning.costs import plan_avoiding

    def option(i: int, j: int) -> Option:
        return Option(
            f"c{i}-{j}", "centroid", (i, j),
            Region((float(i), 0.0), 0.5, (i,)), Region((float(j), 0.0), 0.5, (j,)), (i, j),
        )  # fmt: skip

    options = [option(0, 1), option(1, 3), option(0, 2), option(2, 3)]
    kwargs = dict(
        start_state=0, goal_state=3, start_position=[0, 0], goal_position=[3, 0], step_length=1.0
    )
    avoided: set[str] = set()
    # c0-1 fell short and called for a new plan; it keeps the cheapest plan: kept, not avoided.
    astar = partial(plan_options, options, costs={"c0-1": 2.0, "c0-2": 9.0}, **kwargs)
    plan = plan_avoiding(astar, set(), avoided, {"c0-1"})
    assert plan is not None and plan.options[0].id == "c0-1" and not avoided
    # Its cost measured higher, the plan goes around it ...
    astar = partial(plan_options, options, costs={"c0-1": 20.0, "c0-2": 9.0}, **kwargs)
    plan = plan_avoiding(astar, set(), avoided, {"c0-1"})
    assert plan is not None and plan.options[0].id == "c0-2" and avoided == {"c0-1"}
    # ... and stays around it when the detour turns out dearer,
    astar = partial(plan_options, options, costs={"c0-1": 20.0, "c0-2": 30.0}, **kwargs)
    plan = plan_avoiding(astar, set(), avoided, {"c0-1"})
    assert plan is not None and plan.options[0].id == "c0-2"
    # unless there is no way without it.
    plan = plan_avoiding(astar, {"c2-3"}, avoided, {"c0-1"})
    assert plan is not None and [o.id for o in plan.options] == ["c0-1", "c1-3"]
    assert plan_avoiding(astar, {"c2-3", "c1-3"}, avoided, {"c0-1"}) is None


def test_the_motion_observation_is_the_papers_with_the_base_velocity_in_its_own_frame(
    tmp_path,
) -> None:
    from sharp_mj import tasks
    from sharp_mj.core.exceptions import ArgumentError
    from sharp_mj.core.maps import save_map
    from sharp_mj.options.observation import option_observation, policy_observation
    from sharp_mj.options.task import make_option_environment
    from tests.planner_maps import three_room_map

    abstraction = three_room_abstraction("husky")
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load("husky", path, task_kwargs={"start": (2.0, 2.0), "goal": (10.0, 2.0)})
    world = base.physics.world
    option = centroid_options(abstraction, 0.5)[0]
    guide = PlanarGuidePlanner(abstraction, world.robot, world=world).plan(option, seed=0)
    reward = PseudoReward(option, guide)
    runs = {}
    for kind in ("paper", "motion"):
        env = make_option_environment(
            base, abstraction, reward, seed=3, residual=True, observation=kind
        )
        ts = env.reset()
        trajectory, observations = [], []
        for _ in range(6):  # the follower itself: a zero correction
            ts = env.step(np.zeros(world.robot.dim))
            trajectory.append(env.physics.configuration())
            observations.append(ts.observation["observation"])
            if ts.last():
                break
        runs[kind] = (env, trajectory, observations)
    env, trajectory, observations = runs["motion"]
    # The observation changes what a policy sees, not what the follower does.
    np.testing.assert_array_equal(np.array(trajectory), np.array(runs["paper"][1]))
    q = env.physics.configuration()
    paper = option_observation(world.robot, abstraction, reward, q)
    *_, forward, lateral, yaw_rate = env.physics.binding.measure(env.physics.data)
    np.testing.assert_allclose(observations[-1][: len(paper)], paper)
    np.testing.assert_allclose(observations[-1][len(paper) :], [forward, lateral, yaw_rate])
    assert abs(forward) > 0.05  # the base is driving along its guide (either way), not at rest
    with pytest.raises(ArgumentError, match="velocity"):
        policy_observation(world.robot, abstraction, reward, q, "motion")
