"""Malformed actions are rejected before anything is commanded, naming the field and the robot,
and the envs enforce reset -> step order (a step after the episode ended raises)."""

import copy

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

from teamloc.envs import RELPOSE_SCENARIO, RelativePoseEnv, TeamLocalizationEnv

SHORT_RELPOSE = {**RELPOSE_SCENARIO, "duration": 0.5}


def mixed_action(wheels=None, quad=None):
    return {
        "wheels": np.zeros((3, 2), np.float32) if wheels is None else wheels,
        "quad_velocity": np.zeros((2, 3), np.float32) if quad is None else quad,
    }


def assert_step_equal(a, b):
    for x, y in zip(a, b, strict=True):
        if isinstance(x, dict):
            assert x.keys() == y.keys()
            for k in x:
                np.testing.assert_array_equal(x[k], y[k], err_msg=k)
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_wheel_speed_names_the_robot_and_commands_nothing(small, bad):
    env, twin = TeamLocalizationEnv(scenario=small), TeamLocalizationEnv(scenario=small)
    env.reset(seed=0)
    twin.reset(seed=0)
    go = {"wheels": np.full((4, 2), 0.5, np.float32)}
    env.step(go)
    twin.step(go)
    ctrl = env.world.data.ctrl.copy()
    action = {"wheels": np.full((4, 2), 0.5, np.float32)}
    action["wheels"][2, 1] = bad
    with pytest.raises(ValueError, match=r"action 'wheels' of robot 'epuck2' is not finite"):
        env.step(action)
    # Nothing moved: no actuator was zeroed, no time passed, and the env goes on like its twin.
    np.testing.assert_array_equal(env.world.data.ctrl, ctrl)
    assert env.steps == 1 and env.world.time == twin.world.time
    assert_step_equal(env.step(go), twin.step(go))


def test_float32_float64_and_list_actions_step_alike(mixed):
    # float arrays of the field's shape are checked into the env's buffers, anything else by
    # the general conversion: the same episode either way, and no step's output changes later.
    rng = np.random.default_rng(1)
    actions = [
        mixed_action(rng.uniform(-1.5, 1.5, (3, 2)), rng.uniform(-1.5, 1.5, (2, 3)))
        for _ in range(8)
    ]
    kinds = [
        lambda v: v.astype(np.float32),
        lambda v: v,
        lambda v: v.tolist(),
        lambda v: np.asfortranarray(v),
    ]
    runs = []
    for kind in kinds:
        env = TeamLocalizationEnv(scenario=mixed)
        out = [env.reset(seed=3)]
        out += [env.step({k: kind(v) for k, v in a.items()}) for a in actions]
        runs.append((out, copy.deepcopy(out)))
    for out, kept in runs:
        for step, first in zip(out, kept, strict=True):
            assert_step_equal(step, first)  # nothing handed out was written again
    # float32 rounds the actions, so the float64 array is the reference of the others.
    for out, _ in runs[2:]:
        for step, ref in zip(out, runs[1][0], strict=True):
            assert_step_equal(step, ref)


def test_the_check_gives_clipped_scaled_commands_and_flatten_action_the_values(mixed):
    from teamloc.envs.team import QUAD_MAX_SPEED
    from teamloc.models.scene import EPUCK_MAX_WHEEL_SPEED

    wheels = np.array([[1.5, -0.25], [-3.0, 0.5], [0.0, 1.0]])
    quad = np.array([[0.2, -1.2, 2.0], [0.0, 0.1, -0.3]])
    expected = {
        "wheels": np.clip(wheels, -1, 1) * EPUCK_MAX_WHEEL_SPEED,
        "quad_velocity": np.clip(quad, -1, 1) * QUAD_MAX_SPEED,
    }
    env = TeamLocalizationEnv(scenario=mixed)
    flat = TeamLocalizationEnv(scenario=mixed, flat_actions=True)
    for kind in (lambda v: v, lambda v: v.tolist(), np.asfortranarray):
        commands = env._check_action(mixed_action(kind(wheels), kind(quad)))
        for key, want in expected.items():
            np.testing.assert_array_equal(commands[key], want, err_msg=key)
    vector = env.flatten_action(mixed_action(wheels, quad))  # the values, not the commands
    values = np.concatenate([quad.ravel(), wheels.ravel()]).astype(np.float32)
    np.testing.assert_array_equal(vector, values)
    commands = flat._check_action(np.concatenate([quad.ravel(), wheels.ravel()]))
    for key, want in expected.items():
        np.testing.assert_array_equal(commands[key], want, err_msg=key)


def test_non_finite_quadrotor_velocity_names_the_robot(mixed):
    env = TeamLocalizationEnv(scenario=mixed)
    env.reset(seed=0)
    set_point = env._set_point.copy()
    quad = np.zeros((2, 3), np.float32)
    quad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"'quad_velocity' of robot 'quadrotor4' is not finite"):
        env.step(mixed_action(quad=quad))
    np.testing.assert_array_equal(env._set_point, set_point)  # the set-point did not move


def test_wrong_shapes_and_keys_are_named(mixed):
    env = TeamLocalizationEnv(scenario=mixed)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"'wheels' must have shape \(3, 2\).*got \(2,\)"):
        env.step(mixed_action(wheels=np.zeros(2, np.float32)))
    with pytest.raises(ValueError, match=r"'quad_velocity' must have shape \(2, 3\).*got \(2, 2\)"):
        env.step(mixed_action(quad=np.zeros((2, 2), np.float32)))
    with pytest.raises(ValueError, match="missing key 'quad_velocity'"):
        env.step({"wheels": np.zeros((3, 2), np.float32)})
    with pytest.raises(ValueError, match="unknown key 'thrust'"):
        env.step({**mixed_action(), "thrust": np.zeros(2)})
    with pytest.raises(ValueError, match="action must be a dict with keys"):
        env.step(np.zeros(12, np.float32))
    with pytest.raises(ValueError, match="'wheels' must be a real numeric array.*got str"):
        env.step(mixed_action(wheels="fast"))
    # Complex values lost their imaginary part with a warning; None became a 0-d NaN.
    with pytest.raises(ValueError, match="real numeric array.*got an array of complex128"):
        env.step(mixed_action(wheels=np.zeros((3, 2), complex)))
    with pytest.raises(ValueError, match="real numeric array.*got NoneType"):
        env.step({**mixed_action(), "wheels": None})
    assert env.steps == 0


def test_flat_action_errors_name_the_entries_and_the_robot(mixed):
    env = TeamLocalizationEnv(scenario=mixed, flat_actions=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"flat action must have shape \(12,\).*got \(11,\)"):
        env.step(np.zeros(11, np.float32))
    action = np.zeros(12, np.float32)
    action[8] = np.inf  # epuck1's left wheel: quad_velocity takes entries 0..5, wheels 6..11
    with pytest.raises(ValueError, match=r"'wheels' \(flat entries 6..11\) of robot 'epuck1'"):
        env.step(action)


def test_relative_pose_rejects_nan_and_the_partner_keeps_circling():
    env, twin = RelativePoseEnv(scenario=SHORT_RELPOSE), RelativePoseEnv(scenario=SHORT_RELPOSE)
    env.reset(seed=1)
    twin.reset(seed=1)
    with pytest.raises(
        ValueError, match=r"action of robot 'epuck0' is not finite \(\[nan, 0.2\]\)"
    ):
        env.step(np.array([np.nan, 0.2]))
    with pytest.raises(ValueError, match=r"action must have shape \(2,\).*got \(3,\)"):
        env.step(np.zeros(3))
    go = np.float32([0.4, 0.2])
    for _ in range(3):
        assert_step_equal(env.step(go), twin.step(go))
    assert np.hypot(*env.world.wheels.pose[1, :2]) > 0.005  # the scripted partner moved


def test_step_before_reset_raises_reset_needed(small):
    with pytest.raises(ResetNeeded, match="before calling env.reset"):
        TeamLocalizationEnv(scenario=small).step({"wheels": np.zeros((4, 2), np.float32)})
    with pytest.raises(ResetNeeded, match="before calling env.reset"):
        RelativePoseEnv(scenario=SHORT_RELPOSE).step(np.zeros(2, np.float32))


def test_step_after_truncation_raises_until_reset(small):
    env = TeamLocalizationEnv(scenario=small)  # 20 steps
    stop = {"wheels": np.zeros((4, 2), np.float32)}
    env.reset(seed=0)
    truncated = [env.step(stop)[3] for _ in range(20)]
    assert truncated[-1]
    with pytest.raises(ResetNeeded, match="after the episode terminated or truncated"):
        env.step(stop)
    env.reset()
    assert not env.step(stop)[3]
    # Through gym.make's wrappers too (OrderEnforcing only checks the first reset).
    wrapped = gym.make("teamloc/RelativePose-v0", scenario=SHORT_RELPOSE, reward="crlb")
    wrapped.reset(seed=0)
    for _ in range(10):
        *_, truncated, _ = wrapped.step(np.zeros(2, np.float32))
    assert truncated
    with pytest.raises(ResetNeeded):
        wrapped.step(np.zeros(2, np.float32))


def test_step_after_termination_raises():
    scenario = {
        "seed": 0,
        "duration": 5.0,
        "physics_dt": 0.01,
        "control_rate": 20.0,
        "arena": {"size": [2.0, 2.0]},
        "robots": [{"kind": "epuck", "count": 2, "poses": [[-0.1, 0, 0], [0.1, 0, np.pi]]}],
    }
    env = TeamLocalizationEnv(scenario=scenario)
    env.reset(seed=0)
    forward = {"wheels": np.ones((2, 2), np.float32)}
    terminated = False
    for _ in range(40):
        _, _, terminated, _, _ = env.step(forward)
        if terminated:
            break
    assert terminated
    with pytest.raises(ResetNeeded):
        env.step(forward)
