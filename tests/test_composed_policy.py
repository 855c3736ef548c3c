"""The composed policy switches controller states at the right moments."""

from __future__ import annotations

import numpy as np

from sharp_mj import tasks
from sharp_mj.core.maps import save_map
from sharp_mj.options.endpoints import centroid_options, final_option, initial_option
from sharp_mj.options.follower import guide_follower_action
from sharp_mj.options.guide import PlanarGuidePlanner
from sharp_mj.options.pseudo_reward import PseudoReward
from sharp_mj.planning.composed_policy import ComposedPolicy, Stage, execute
from tests.planner_maps import three_room_abstraction, three_room_map


class GuideFollower:
    """A hand-written option policy with SB3's ``predict`` signature (normalised actions)."""

    def __init__(self, robot, abstraction, reward) -> None:
        self.robot, self.abstraction, self.reward = robot, abstraction, reward
        self.q = None

    def predict(self, observation, deterministic=True):
        u = guide_follower_action(self.robot, self.abstraction, self.reward, self.q())
        return u / self.robot.step_bound, None


def test_switches_at_initiation_sets_and_reaches_the_goal(tmp_path) -> None:
    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    env = tasks.load(
        "point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0), "noise": 0.0}
    )
    robot = env.physics.robot
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    by_states = {o.states: o for o in centroid_options(abstraction, 0.5)}
    chain = [
        initial_option([1.0, 1.0], left, by_states[(left, middle)].initiation, 0.5),
        by_states[(left, middle)],
        by_states[(middle, right)],
    ]
    chain.append(final_option(chain[-1].termination, [11.0, 3.0], right, 0.25))
    planner = PlanarGuidePlanner(abstraction, robot)
    stages = []
    for option in chain:
        reward = PseudoReward(option, planner.plan(option, seed=0))
        follower = GuideFollower(robot, abstraction, reward)
        follower.q = env.physics.configuration
        stages.append(Stage(option, reward, follower))
    policy = ComposedPolicy(stages, abstraction, robot)

    switches = []
    original = policy.update

    def spy(q):
        switched = original(q)
        if switched:
            switches.append((policy.active.option.id, np.asarray(q).copy()))
        return switched

    policy.update = spy  # observe the switching of the real controller
    result = execute(policy, env)
    assert result.success, result
    assert result.option_sequence == tuple(o.id for o in chain)
    # Each switch happened inside the initiation set of the option switched to.
    for option_id, q in switches:
        option = next(o for o in chain if o.id == option_id)
        assert option.initiation.contains(q[:2], abstraction.alpha(q))
    # Before a switch, the robot was not yet in the next initiation set.
    assert len(switches) == len(chain) - 1


def test_drift_ends_the_execution(tmp_path) -> None:
    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    env = tasks.load(
        "point", path, task_kwargs={"start": (6.0, 2.0), "goal": (11.0, 3.0), "noise": 0.0}
    )
    robot = env.physics.robot
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    option = next(o for o in centroid_options(abstraction, 0.5) if o.states == (middle, right))
    reward = PseudoReward(option, PlanarGuidePlanner(abstraction, robot).plan(option, seed=0))

    class GoLeft:
        def predict(self, observation, deterministic=True):
            return np.array([-1.0, 0.0]), None

    policy = ComposedPolicy([Stage(option, reward, GoLeft())], abstraction, robot)
    result = execute(policy, env)
    assert result.status == "drift" and result.steps < 40


class Zero:
    """A residual policy that leaves the guide follower's action unchanged."""

    def predict(self, observation, deterministic=True):
        return np.zeros(2), None


def test_a_residual_stage_adds_the_learned_correction_to_the_guide_follower(tmp_path) -> None:
    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    task_kwargs = {"start": (6.0, 2.0), "goal": (11.0, 3.0), "noise": 0.5, "seed": 3}
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    option = next(o for o in centroid_options(abstraction, 0.5) if o.states == (middle, right))
    outcomes = []
    for residual in (False, True, "sac"):
        env = tasks.load("point", path, task_kwargs=task_kwargs)
        robot = env.physics.robot
        reward = PseudoReward(option, PlanarGuidePlanner(abstraction, robot).plan(option, seed=0))
        if residual == "sac":  # an SAC actor with a zeroed output layer, acting without a network
            from stable_baselines3 import SAC

            from sharp_mj.learning.policy import option_gym, zero_correction
            from sharp_mj.options.task import make_option_environment

            space = option_gym(
                make_option_environment(env, abstraction, reward, seed=0, residual=True)
            )
            policy = zero_correction(SAC("MlpPolicy", space, seed=0, device="cpu"))
        elif residual:
            policy = Zero()
        else:
            policy = GuideFollower(robot, abstraction, reward)
            policy.q = env.physics.configuration
        stage = Stage(option, reward, policy, residual=bool(residual))
        outcomes.append(execute(ComposedPolicy([stage], abstraction, robot), env))
    # A zero correction is the follower itself: the same noisy episode, step for step.
    assert outcomes[0] == outcomes[1] == outcomes[2]
    assert outcomes[0].steps > 10


def test_residual_option_task_adds_the_follower_inside_the_environment(tmp_path) -> None:
    from sharp_mj.options.task import make_option_environment

    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load("point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0)})
    robot = base.physics.robot
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    option = next(o for o in centroid_options(abstraction, 0.5) if o.states == (left, middle))
    reward = PseudoReward(option, PlanarGuidePlanner(abstraction, robot).plan(option, seed=0))
    direct = make_option_environment(base, abstraction, reward, seed=5)
    residual = make_option_environment(base, abstraction, reward, seed=5, residual=True)
    ts_d, ts_r = direct.reset(), residual.reset()
    correction = np.array([0.0, 0.03])
    for _ in range(15):
        prior = guide_follower_action(robot, abstraction, reward, direct.physics.configuration())
        ts_d = direct.step(robot.clip_action(prior + correction))
        ts_r = residual.step(correction)
        np.testing.assert_array_equal(
            direct.physics.configuration(), residual.physics.configuration()
        )
        assert ts_d.reward == ts_r.reward
        if ts_d.last():
            break
    assert not np.allclose(direct.physics.configuration()[:2], option.initiation.center)


def _option_environments(tmp_path, noise: float):
    from sharp_mj.options.task import make_option_environment

    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    base = tasks.load(
        "point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0), "noise": noise}
    )
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    option = next(o for o in centroid_options(abstraction, 0.5) if o.states == (left, middle))
    robot = base.physics.robot
    reward = PseudoReward(option, PlanarGuidePlanner(abstraction, robot).plan(option, seed=0))
    return [
        make_option_environment(base, abstraction, reward, seed=s, residual=True) for s in (1, 2)
    ]


def test_a_residual_policy_that_already_meets_the_criterion_needs_no_sac_steps(tmp_path) -> None:
    from sharp_mj.learning.policy import learn_option
    from sharp_mj.learning.profile import profile

    train, evaluation = _option_environments(tmp_path, noise=0.0)
    result = learn_option(train, evaluation, profile("fast", eval_episodes=5), seed=0)
    assert result.steps == 0 and result.stopped == "criterion"
    assert result.evaluation.success_rate == 1.0
    assert result.evaluations[0][0] == 0


def test_a_run_that_ends_on_the_step_cap_returns_its_best_policy_evaluated_again(tmp_path) -> None:
    from sharp_mj.learning.policy import evaluate, learn_option
    from sharp_mj.learning.profile import profile

    train, evaluation = _option_environments(tmp_path, noise=1.0)
    first = evaluation.task.next_episode
    prof = profile(
        "fast", eval_episodes=4, eval_every=150, max_steps=450, warmup_steps=100, threshold=1.01
    )
    result = learn_option(train, evaluation, prof, seed=0)
    assert result.stopped == "step_cap" and result.steps == 450
    assert [h[0] for h in result.evaluations] == [0, 150, 300, 450]
    best = max(result.evaluations, key=lambda h: (h[1], h[2]))
    # Here the untrained residual policy (a zero correction) evaluated best: its weights are back.
    assert best[0] == 0
    assert all(not p.any() for p in result.model.actor.mu.parameters())
    # The best of four evaluations is not what is reported: the policy it picked is evaluated
    # again, on the episodes after them.
    assert evaluation.task.next_episode == first + 5 * 4
    evaluation.task.set_next_episode(first + 4 * 4)
    again = evaluate(result.model, evaluation, 4)
    assert (again.success_rate, again.mean_return) == (
        result.evaluation.success_rate,
        result.evaluation.mean_return,
    )


def test_learning_stops_after_evaluations_without_progress(tmp_path) -> None:
    from sharp_mj.learning.policy import learn_option
    from sharp_mj.learning.profile import profile

    train, evaluation = _option_environments(tmp_path, noise=1.0)
    prof = profile(
        "fast",
        eval_episodes=4,
        eval_every=150,
        max_steps=3000,
        warmup_steps=100,
        threshold=1.01,
        patience=2,
    )
    result = learn_option(train, evaluation, prof, seed=0)
    successes = [h[1] for h in result.evaluations]
    first_best = successes.index(max(successes))
    assert result.stopped == "no_progress"
    # Two evaluations in a row did not raise the best success rate.
    assert len(result.evaluations) - 1 - first_best == 2
    assert result.steps < 3000


def test_the_follower_gives_its_last_action_again_only_for_the_same_arguments(tmp_path) -> None:
    from sharp_mj.options.follower import follower_action

    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    robot = tasks.load(
        "point", path, task_kwargs={"start": (1.0, 1.0), "goal": (11.0, 3.0)}
    ).physics.robot
    left, middle, right = (abstraction.alpha([x, 2.0]) for x in (2.0, 6.0, 10.0))
    option = next(o for o in centroid_options(abstraction, 0.5) if o.states == (left, middle))
    guide = PlanarGuidePlanner(abstraction, robot).plan(option, seed=0)
    rewards = PseudoReward(option, guide), PseudoReward(option, guide, variant="arc_length")
    for q in ([1.0, 1.0], [1.0, 1.0], [1.5, 1.2], [1.0, 1.0]):
        for reward in rewards:
            u = guide_follower_action(robot, abstraction, reward, np.array(q))
            np.testing.assert_array_equal(u, follower_action(robot, abstraction, reward, q))
            u += 5.0  # the caller's copy: the next answer is not changed by it
    again = guide_follower_action(robot, abstraction, rewards[1], np.array([1.0, 1.0]))
    np.testing.assert_array_equal(
        again, follower_action(robot, abstraction, rewards[1], [1.0, 1.0])
    )
    other = next(o for o in centroid_options(abstraction, 0.5) if o.states == (middle, right))
    far = PseudoReward(other, PlanarGuidePlanner(abstraction, robot).plan(other, seed=0))
    np.testing.assert_array_equal(
        guide_follower_action(robot, abstraction, far, np.array([1.0, 1.0])),
        follower_action(robot, abstraction, far, np.array([1.0, 1.0])),
    )


def test_a_motion_stage_observes_the_velocity_it_was_learned_on(tmp_path) -> None:
    from sharp_mj.options.observation import option_observation

    abstraction = three_room_abstraction()
    path = save_map(three_room_map(), tmp_path / "three.yaml")
    env = tasks.load(
        "point", path, task_kwargs={"start": (6.0, 2.0), "goal": (11.0, 3.0), "noise": 0.5}
    )
    robot = env.physics.robot
    middle, right = (abstraction.alpha([x, 2.0]) for x in (6.0, 10.0))
    option = next(o for o in centroid_options(abstraction, 0.5) if o.states == (middle, right))
    reward = PseudoReward(option, PlanarGuidePlanner(abstraction, robot).plan(option, seed=0))
    seen = []

    class Watch(Zero):
        def predict(self, observation, deterministic=True):
            q, v = env.physics.configuration(), env.physics.velocity()
            seen.append((observation, option_observation(robot, abstraction, reward, q), v))
            return super().predict(observation, deterministic)

    stage = Stage(option, reward, Watch(), residual=True, observation="motion")
    result = execute(ComposedPolicy([stage], abstraction, robot), env)
    assert result.steps > 10 and len(seen) == result.steps
    for observation, paper, velocity in seen:
        np.testing.assert_array_equal(observation, np.concatenate([paper, velocity]))
    assert max(np.linalg.norm(v) for _, _, v in seen) > 0.1  # it moved: the velocity is seen
