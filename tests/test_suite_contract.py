"""Contract tests over every registered (robot, environment) pair, in the spirit of dm_control's
``suite_test``: specs, finite observations, determinism, seeds, noise, collision detection."""

from __future__ import annotations

import numpy as np
import pytest
from dm_env import specs

from sharp_mj import tasks
from sharp_mj.tasks import Status

PAIRS = tasks.ALL_TASKS


def _load(robot: str, env: str, **kwargs: object) -> tasks.SharpEnvironment:
    return tasks.load(robot, env, task_kwargs={"task_id": 0, **kwargs})


def _rollout(env: tasks.SharpEnvironment, steps: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    spec = env.action_spec()
    ts = env.reset()
    states = [ts.observation["configuration"]]
    for _ in range(steps):
        ts = env.step(rng.uniform(spec.minimum, spec.maximum))
        states.append(ts.observation["configuration"])
        if ts.last():
            break
    return np.asarray(states)


@pytest.mark.parametrize(("robot", "env"), PAIRS)
def test_specs_and_finite_observations(robot: str, env: str) -> None:
    e = _load(robot, env)
    action = e.action_spec()
    assert isinstance(action, specs.BoundedArray)
    dim = e.physics.robot.dim
    assert action.shape == (dim,)
    np.testing.assert_allclose(action.maximum, e.physics.robot.step_bound)
    obs_spec = e.observation_spec()
    assert set(obs_spec) == {"configuration", "velocity", "goal"}
    ts = e.reset()
    for _ in range(5):
        for name, spec in obs_spec.items():
            value = ts.observation[name]
            assert value.shape == spec.shape and np.all(np.isfinite(value)), name
        ts = e.step(np.zeros(dim))
    first = e.reset().observation
    second = e.step(np.zeros(dim)).observation
    assert not np.shares_memory(first["configuration"], second["configuration"])


@pytest.mark.parametrize(("robot", "env"), PAIRS)
def test_same_seed_same_trajectory(robot: str, env: str) -> None:
    a = _rollout(_load(robot, env, seed=5), 15)
    b = _rollout(_load(robot, env, seed=5), 15)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("robot", "env"), PAIRS)
def test_seeds_change_starts_but_noise_does_not(robot: str, env: str) -> None:
    starts = [_load(robot, env, seed=s).reset().observation["configuration"] for s in (1, 2)]
    assert not np.array_equal(starts[0], starts[1])
    quiet = _load(robot, env, seed=1, noise=0.0).reset().observation["configuration"]
    loud = _load(robot, env, seed=1, noise=1.0).reset().observation["configuration"]
    np.testing.assert_array_equal(quiet, loud)
    np.testing.assert_array_equal(quiet, starts[0])


@pytest.mark.parametrize(("robot", "env"), PAIRS)
def test_goal_and_tasks_are_valid(robot: str, env: str) -> None:
    spec = tasks.ENVIRONMENTS[env]
    assert len(spec.tasks()) == 5
    for task_id in range(5):
        e = tasks.load(robot, env, task_kwargs={"task_id": task_id, "start_jitter": 0.0})
        e.reset()
        assert e.task.status(e.physics) is Status.RUNNING  # start is free and not at the goal
        assert not e.physics.in_collision()


ROBOTS = sorted({r for r, _ in PAIRS})


@pytest.mark.parametrize("robot", ROBOTS)
def test_noise_statistics_in_the_task(robot: str) -> None:
    env = next(e for r, e in PAIRS if r == robot)
    e = _load(robot, env, seed=3, noise=0.5)
    robot_obj = e.physics.robot
    e.reset()
    unit = []
    for _ in range(300):
        q = e.physics.configuration()
        e.step(np.zeros(robot_obj.dim))
        offset = robot_obj.difference(e.physics.target(), q) / e.task.noise.support_radius
        unit.append(offset)
        if e.status.terminal:
            e.reset()
    unit_arr = np.asarray(unit)
    r2 = np.einsum("ij,ij->i", unit_arr, unit_arr)
    assert r2.max() <= 1.0 + 1e-9
    expected = e.task.noise.model.mean_squared_radius(robot_obj.dim)
    assert r2.mean() == pytest.approx(expected, rel=0.15)


def test_collision_ends_the_episode_as_a_failure(two_room_yaml) -> None:
    e = tasks.load(
        "point", two_room_yaml, task_kwargs={"start": (7.0, 2.0), "goal": (12, 5), "noise": 0.0}
    )
    ts = e.reset()
    for _ in range(20):
        ts = e.step(np.array([0.1, 0.0]))  # drive into the wall at x = 7.4
        if ts.last():
            break
    assert e.status is Status.COLLISION
    assert ts.last() and ts.discount == 0.0 and ts.reward == 0.0


def test_reaching_the_goal(two_room_yaml) -> None:
    e = tasks.load(
        "point", two_room_yaml, task_kwargs={"start": (3.0, 5.0), "goal": (4.0, 5.0), "noise": 0.0}
    )
    ts = e.reset()
    while not ts.last():
        ts = e.step(np.array([0.1, 0.0]))
    assert e.status is Status.REACHED_GOAL and ts.reward == 1.0 and e.steps <= 10


def test_timeout(two_room_yaml) -> None:
    e = tasks.load(
        "point",
        two_room_yaml,
        task_kwargs={"start": (3.0, 5.0), "goal": (12.0, 5.0), "time_limit": 1.0},
    )
    ts = e.reset()
    while not ts.last():
        ts = e.step(np.zeros(2))
    assert e.status is Status.TIMEOUT and e.steps == 10 and ts.discount == 1.0


def test_physics_divergence_ends_the_episode_without_crashing(two_room_yaml) -> None:
    e = tasks.load("point", two_room_yaml, task_kwargs={"start": (3.0, 5.0), "goal": (12.0, 5.0)})
    e.reset()
    e.physics.data.qvel[:] = 1e12  # MuJoCo flags this as a bad velocity
    ts = e.step(np.zeros(2))
    assert e.status is Status.PHYSICS_ERROR and ts.last()
    assert "BADQVEL" in (e.physics.divergence or "")
    ts = e.step(np.zeros(2))  # the next step starts a new episode
    assert ts.first() and e.physics.divergence is None


@pytest.mark.parametrize(
    ("robot", "env"), [("point", "s1"), ("husky", "s1"), ("limo", "s1"), ("fetch", "m1")]
)
def test_the_physics_step_equals_dm_controls_legacy_step(robot: str, env: str) -> None:
    """``RobotPhysics.step`` calls MuJoCo directly; the same controller ticks through
    dm_control's ``Physics.step`` give the same states and contacts, bit for bit."""
    from dm_control.mujoco import Physics

    direct, wrapped = _load(robot, env, seed=2), _load(robot, env, seed=2)
    for e in (direct, wrapped):
        e.reset()
    physics = wrapped.physics
    data = physics.data.ptr
    rng = np.random.default_rng(0)
    bound = direct.physics.robot.step_bound
    for _ in range(25):
        target = direct.physics.configuration() + rng.uniform(-bound, bound)
        for e in (direct, wrapped):
            e.physics.set_target(e.physics.robot.normalize(target))
        direct.physics.step(physics.robot.n_sub_steps)
        for _ in range(physics.robot.n_sub_steps // physics.robot.controller_substeps):
            data.ctrl[:] = physics.binding.control(data, data.userdata[: physics.robot.dim])
            Physics.step(physics, physics.robot.controller_substeps)
        a, b = direct.physics.data.ptr, data
        np.testing.assert_array_equal(a.qpos, b.qpos)
        np.testing.assert_array_equal(a.qvel, b.qvel)
        np.testing.assert_array_equal(a.contact.geom[: a.ncon], b.contact.geom[: b.ncon])
    assert direct.physics.divergence is None


@pytest.mark.parametrize(("robot", "env"), [("point", "s1"), ("husky", "s1"), ("limo", "s1")])
def test_a_controller_tick_writes_what_control_returns(robot: str, env: str) -> None:
    """``apply_control`` (the allocation-free tick the physics step calls) writes the commands
    ``control`` returns, bit for bit, from moving states and targets in every direction."""
    e = _load(robot, env, seed=3)
    e.reset()
    physics = e.physics
    data, binding = physics.data.ptr, physics.binding
    rng = np.random.default_rng(1)
    bound = physics.robot.step_bound
    for _ in range(60):
        e.step(rng.uniform(-bound, bound))
        if e.status.terminal:
            e.reset()
        target = physics.configuration() + rng.uniform(-3 * bound, 3 * bound)
        expected = binding.control(data, target)
        data.ctrl[:] = np.nan
        binding.apply_control(data, target)
        np.testing.assert_array_equal(data.ctrl, expected)
