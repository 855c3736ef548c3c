"""Handover between options: physics states, arrival starts, the check and its fine-tuning."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sharp_mj import tasks
from sharp_mj.core.maps import save_map
from sharp_mj.learning.handover import arrival_states, check_handover
from sharp_mj.learning.library import LibraryEntry, OptionLibrary, file_sha256
from sharp_mj.learning.policy import evaluate, learn_option
from sharp_mj.learning.profile import profile
from sharp_mj.options.endpoints import centroid_options
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.options.task import make_option_environment
from tests.planner_maps import three_room_abstraction, three_room_map


def _rooms(tmp_path: Path, robot: str, noise: float):
    abstraction = three_room_abstraction(robot)
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load(
        robot, path, task_kwargs={"start": (1.0, 2.0), "goal": (11.0, 2.0), "noise": noise}
    )
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    by_states = {o.states: o for o in centroid_options(abstraction, 0.5)}
    planner = PlanarGuidePlanner(abstraction, base.physics.robot, world=base.physics.world)
    rewards = [
        PseudoReward(by_states[pair], planner.plan(by_states[pair], seed=0))
        for pair in ((left, middle), (middle, right))
    ]
    return base, abstraction, rewards


def test_a_physics_state_restores_motion_and_restarts_the_clock(tmp_path: Path) -> None:
    env = tasks.load("husky", "s1", task_kwargs={"task_id": 0, "noise": 0.0})
    env.reset()
    for _ in range(5):
        env.step(np.array([0.1, 0.0, 0.0]))
    physics = env.physics
    state, q, v = physics.state(), physics.configuration(), physics.velocity()
    assert np.linalg.norm(v[:2]) > 0.1  # moving
    for _ in range(5):
        env.step(np.array([0.0, 0.1, 0.0]))
    physics.set_state(state)
    np.testing.assert_allclose(physics.configuration(), q)
    np.testing.assert_allclose(physics.velocity(), v)
    assert physics.time() == 0.0
    with pytest.raises(ValueError, match="values"):
        physics.set_state(state[:-1])


def test_option_episodes_start_from_arrival_states_in_their_share(tmp_path: Path) -> None:
    base, abstraction, (first, second) = _rooms(tmp_path, "point", noise=0.0)
    delivering = make_option_environment(base, abstraction, first, seed=3)
    delivering.reset()
    for _ in range(4):
        delivering.step(np.array([0.1, 0.05]))
    arrival = delivering.physics.state()
    q, v = delivering.physics.configuration(), delivering.physics.velocity()

    always = make_option_environment(
        base, abstraction, second, seed=4, arrivals=[arrival], arrival_share=1.0
    )
    for _ in range(3):
        always.reset()
        np.testing.assert_allclose(always.physics.configuration(), q)
        np.testing.assert_allclose(always.physics.velocity(), v)

    def arrival_starts() -> list[bool]:
        half = make_option_environment(
            base, abstraction, second, seed=4, arrivals=[arrival], arrival_share=0.5
        )
        starts = []
        for _ in range(20):
            half.reset()
            starts.append(np.allclose(half.physics.configuration(), q))
        return starts

    starts = arrival_starts()
    assert 3 <= sum(starts) <= 17  # both kinds of start occur
    assert arrival_starts() == starts  # the same seed draws the same starts

    with pytest.raises(ValueError, match="arrival states"):
        make_option_environment(base, abstraction, second, seed=4, arrival_share=0.5)


def _follower_model(base, abstraction, reward):
    """The residual policy before learning (a zero correction of the guide follower)."""
    train, evaluation = (
        make_option_environment(base, abstraction, reward, seed=s, residual=True) for s in (1, 2)
    )
    result = learn_option(train, evaluation, profile("fast", eval_episodes=3), seed=0)
    assert result.steps == 0
    return result.model


def test_arrivals_lie_in_the_termination_set_and_a_good_successor_passes(tmp_path) -> None:
    base, abstraction, (first, second) = _rooms(tmp_path, "point", noise=0.0)
    model = _follower_model(base, abstraction, first)
    delivering = make_option_environment(base, abstraction, first, seed=5, residual=True)
    arrivals = arrival_states(delivering, model, count=4, episodes=6)
    assert len(arrivals) == 4
    physics = delivering.physics
    for state in arrivals:
        physics.set_state(state)
        assert first.option.termination.contains(
            physics.position(), abstraction.alpha(physics.configuration())
        )

    def environment(seed: int, share: float):
        return make_option_environment(
            base, abstraction, second, seed=seed, residual=True, arrivals=arrivals,
            arrival_share=share,
        )  # fmt: skip

    check = check_handover(
        first.option.id,
        second.option.id,
        arrivals,
        model=model,
        environment=environment,
        prof=profile("fast", eval_episodes=4),
        seed=0,
    )
    assert check.success_before == 1.0 and check.success_rate == 1.0
    assert check.model is None and check.steps == 0 and check.success_after is None
    assert len(check.delivered) == 4  # where the successor hands over in turn
    for state in check.delivered:
        physics.set_state(state)
        assert second.option.termination.contains(
            physics.position(), abstraction.alpha(physics.configuration())
        )


def test_a_successor_below_the_criterion_is_fine_tuned_from_the_arrivals(tmp_path) -> None:
    base, abstraction, (first, second) = _rooms(tmp_path, "point", noise=1.0)
    model = _follower_model(base, abstraction, first)
    delivering = make_option_environment(base, abstraction, first, seed=5, residual=True)
    arrivals = arrival_states(delivering, model, count=3, episodes=10)
    assert arrivals

    def environment(seed: int, share: float):
        return make_option_environment(
            base, abstraction, second, seed=seed, residual=True, arrivals=arrivals,
            arrival_share=share,
        )  # fmt: skip

    prof = profile(
        "fast", eval_episodes=3, eval_every=100, max_steps=200, warmup_steps=50, threshold=1.01,
        settle_steps=100,
    )  # fmt: skip
    check = check_handover(
        first.option.id,
        second.option.id,
        arrivals,
        model=model,
        environment=environment,
        prof=prof,
        seed=0,
    )
    assert check.steps == 200 and check.stopped == "step_cap"
    assert check.model is model and check.success_after is not None
    assert check.success_rate == check.success_after  # the kept policy, evaluated again


def test_handover_records_survive_and_a_damaged_handover_policy_is_checked_again(
    tmp_path: Path,
) -> None:
    setting = {"robot": "point", "abstraction": "abc"}
    library = OptionLibrary(tmp_path / "lib", setting)
    policy = library.policy_path("c1-2")
    policy.parent.mkdir(parents=True, exist_ok=True)
    policy.write_bytes(b"policy")
    library.add(
        LibraryEntry(
            "c1-2",
            "learned",
            policy_file=str(policy.relative_to(library.root)),
            policy_sha256=file_sha256(policy),
            success_rate=0.95,
        )
    )
    tuned = library.handover_policy_path("c0-1", "c1-2")
    tuned.write_bytes(b"fine-tuned policy")
    record = {
        "success_rate": 0.9,
        "policy_file": str(tuned.relative_to(library.root)),
        "policy_sha256": file_sha256(tuned),
    }
    library.add_handover("c1-2", "c0-1", record)
    library.add_handover("c1-2", "c3-1", {"success_rate": 1.0})
    again = OptionLibrary(tmp_path / "lib", setting)
    assert again["c1-2"].handovers == {"c0-1": record, "c3-1": {"success_rate": 1.0}}

    tuned.write_bytes(b"changed")
    with pytest.warns(UserWarning, match="handover policy"):
        damaged = OptionLibrary(tmp_path / "lib", setting)
    assert damaged["c1-2"].handovers == {"c3-1": {"success_rate": 1.0}}  # the option stays
    from sharp_mj.core.exceptions import LibraryError

    with pytest.raises(LibraryError, match="sha256"):
        damaged.add_handover("c1-2", "c0-1", record)


def test_an_option_hands_over_only_once_the_base_is_clear_and_free_to_turn(tmp_path) -> None:
    from dataclasses import replace

    from sharp_mj.core.collision import CollisionChecker
    from sharp_mj.options.endpoints import Region
    from sharp_mj.options.pseudo_reward import RewardEvent
    from sharp_mj.options.termination import START_MARGIN, HandoverTest
    from sharp_mj.planning.composed_policy import ComposedPolicy, Stage
    from sharp_mj.tasks.reach import Status

    base, abstraction, (first, second) = _rooms(tmp_path, "husky", noise=0.0)
    world = base.physics.world
    middle = abstraction.alpha([6.0, 2.0])
    # A termination set next to the door at x = 4 (as a region centre close to a door has).
    near_door = Region((4.75, 2.0), 0.5, (middle,))
    option = replace(first.option, termination=near_door)
    reward = PseudoReward(option, first.guide)
    env = make_option_environment(base, abstraction, reward, seed=0)
    free, clear = CollisionChecker(world), CollisionChecker(world, margin=START_MARGIN)
    handover = HandoverTest(world)
    stuck = np.array([4.5, 1.8, 0.3])  # half through the door, turned: free, not clear
    cramped = np.array([4.4, 2.0, 0.0])  # clear, but a jamb within turning distance
    inside = np.array([4.9, 2.0, 0.3])  # well inside the set
    for q in (stuck, cramped, inside):
        assert near_door.contains(q[:2], abstraction.alpha(q))
        assert reward(q[:2], abstraction.alpha(q))[1] is RewardEvent.TERMINATED
    assert free.is_free(stuck) and not clear.is_free(stuck)
    assert clear.is_free(cramped)
    assert [handover(q, near_door) for q in (stuck, cramped, inside)] == [False, False, True]
    # Within half a set's radius of its centre, a base is handed over only if it is about as free
    # as the centre: 0.2 m short of a centre where it could turn, its rear still by the jamb, it
    # is not; where the centre is no freer (a set in a narrow passage), it is.
    short = np.array([4.3, 2.0, 0.0])
    freer, cramped_too = Region((4.5, 2.0), 0.5, (middle,)), Region((4.45, 2.0), 0.5, (middle,))
    assert clear.is_free(short) and all(
        r.contains(short[:2], abstraction.alpha(short)) for r in (freer, cramped_too)
    )
    assert not handover(short, freer) and handover(short, cramped_too)

    env.reset()
    task = env.task
    for q in (stuck, cramped):
        env.physics.set_configuration(q)
        assert task.status(env.physics) is Status.RUNNING
        assert task.get_reward(env.physics) == reward.progress_term(q[:2])
    env.physics.set_configuration(inside)
    assert task.status(env.physics) is Status.REACHED_GOAL
    assert task.get_reward(env.physics) == reward.r_t

    # The composed policy switches to the next option at the same moment.
    successor = replace(second.option, initiation=near_door)
    stages = [Stage(option, reward, None), Stage(successor, second, None)]  # type: ignore[arg-type]
    policy = ComposedPolicy(stages, abstraction, world.robot, settled=handover)
    assert not policy.update(stuck) and not policy.update(cramped) and policy.index == 0
    assert policy.update(inside) and policy.index == 1
    eager = ComposedPolicy(stages, abstraction, world.robot)
    assert eager.update(stuck)


def test_an_evaluation_keeps_the_states_its_successful_episodes_end_in(tmp_path) -> None:
    base, abstraction, (first, _) = _rooms(tmp_path, "point", noise=0.5)
    model = _follower_model(base, abstraction, first)
    env = make_option_environment(base, abstraction, first, seed=6, residual=True)
    ev = evaluate(model, env, 6)
    assert len(ev.arrivals) == ev.statuses.get("reached_goal", 0) > 0
    physics = env.physics
    for state in ev.arrivals:
        physics.set_state(state)
        assert first.option.termination.contains(
            physics.position(), abstraction.alpha(physics.configuration())
        )


def test_a_check_starts_from_where_its_predecessor_delivered_in_its_own_check(tmp_path) -> None:
    """Along a plan, a pair's arrivals are the end states of the previous pair's check (the
    predecessor as it ran after a handover), not the predecessor's own evaluation's; where that
    pair came from the library, the predecessor is run from its own predecessor's arrivals."""
    from sharp_mj.learning.policy import save_model
    from sharp_mj.planning.clock import Clock
    from sharp_mj.planning.composed_policy import Stage
    from sharp_mj.planning.handover_checks import HandoverChecks, OptionEnvironments
    from sharp_mj.planning.result import SolveResult

    base, abstraction, (first, second) = _rooms(tmp_path, "point", noise=0.0)
    back = next(  # right room to the middle one: a third stage after ``second``
        o for o in centroid_options(abstraction, 0.5) if o.states == second.option.states[::-1]
    )
    planner = PlanarGuidePlanner(abstraction, base.physics.robot, world=base.physics.world)
    third = PseudoReward(back, planner.plan(back, seed=0))
    stages = [
        Stage(r.option, r, _follower_model(base, abstraction, r), residual=True)
        for r in (first, second, third)
    ]
    prof = profile("fast", eval_episodes=12)

    def checks(folder: str) -> HandoverChecks:
        library = OptionLibrary(tmp_path / folder, {"robot": "point", "abstraction": "rooms"})
        for stage in stages:
            path = save_model(stage.policy, library.policy_path(stage.option.id))
            library.add(
                LibraryEntry(
                    stage.option.id,
                    "learned",
                    policy_file=str(path.relative_to(library.root)),
                    policy_sha256=file_sha256(path),
                    success_rate=1.0,
                )
            )
        return HandoverChecks(
            environments=OptionEnvironments(base, abstraction, prof),
            library=library,
            seed=0,
            min_success=0.5,
            clock=Clock(None),
            progress=lambda message: None,
            evaluator=evaluate,
        )

    result = SolveResult(status="running", method="sharp")
    start = np.array([1.0, 2.0])
    plan = checks("plan")
    own = make_option_environment(base, abstraction, second, seed=7, residual=True)
    plan.arrivals[second.option.id] = arrival_states(own, stages[1].policy, count=15)
    assert plan.take_over(stages[0], stages[1], start, result, prof=prof) is stages[1]
    pair = (first.option.id, second.option.id)
    assert len(plan.delivered[pair]) == 12  # every episode of the check handed over in turn
    plan.take_over(stages[1], stages[2], start, result, prof=prof, upstream=stages[0])
    record = plan.library[back.id].handovers[second.option.id]
    assert record["arrivals"] == 12  # the delivered states, not the 15 of the own evaluation

    reused = checks("reused")  # the first pair's record comes from the library: no check
    reused.library.add_handover(second.option.id, first.option.id, {"success_rate": 1.0})
    reused.arrivals[second.option.id] = plan.arrivals[second.option.id]
    assert reused.take_over(stages[0], stages[1], start, result, prof=prof) is stages[1]
    assert pair not in reused.delivered
    reused.take_over(stages[1], stages[2], start, result, prof=prof, upstream=stages[0])
    delivered = reused.delivered[pair]  # ``second`` run from ``first``'s arrivals
    assert len(delivered) == reused.library[back.id].handovers[second.option.id]["arrivals"] == 20
    physics = own.physics
    for state in delivered:
        physics.set_state(state)
        assert second.option.termination.contains(
            physics.position(), abstraction.alpha(physics.configuration())
        )
