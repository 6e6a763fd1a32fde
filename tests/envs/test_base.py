"""WorldEnv: the machinery every environment shares (spaces come from the subclass)."""

import numpy as np
import pytest
from gymnasium import spaces

from teamloc.envs.base import WorldEnv, odometry_bound, range_bound
from teamloc.sim.scenario import load_scenario


class Idle(WorldEnv):
    """A minimal environment: no action, the time as observation, reward 1 per step."""

    default_scenario = {
        "seed": 1,
        "duration": 0.5,
        "physics_dt": 0.01,
        "control_rate": 20.0,
        "sensing_rate": 20.0,
        "arena": {"kind": "open", "size": [2.0, 2.0]},
        "robots": [{"kind": "epuck", "count": 2, "poses": [[-0.5, 0, 0], [0.5, 0, 3.1]]}],
    }

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.action_space = spaces.Discrete(1)
        self.observation_space = spaces.Dict({"t": spaces.Box(0.0, 10.0, (1,), np.float32)})

    def _apply_action(self, action):
        self.world.command(wheels=np.zeros((2, 2)))

    def _observation(self):
        return {"t": np.array([self.world.time], np.float32)}

    def _reward(self):
        return 1.0


def test_bounds_from_the_scenario():
    sc = load_scenario(
        {**Idle.default_scenario, "sensors": {"range": {"max_range": 1.5, "bias": -0.1}}}
    )
    assert odometry_bound(sc) == pytest.approx(2 * np.hypot(2.0, 2.0))
    assert range_bound(sc) == pytest.approx(1.5 + 0.1 + 6 * 0.02)


def test_one_step_is_one_control_period_and_episodes_truncate_at_the_duration():
    env = Idle()
    obs, info = env.reset(seed=0)
    assert obs["t"][0] == 0.0 and info["true_poses"].shape == (2, 3)
    assert env.dt == 0.05 and env.max_steps == 10
    for k in range(1, 11):
        obs, reward, terminated, truncated, info = env.step(0)
        assert obs["t"][0] == pytest.approx(0.05 * k) and reward == 1.0
        assert not terminated and truncated == (k == 10)
    assert not info["collided"].any() and not info["outside"].any()
    env.close()


def test_reset_reseeds_the_world_reproducibly():
    a, b = Idle(), Idle()
    a.reset(seed=5)
    b.reset(seed=5)
    a.step(0)
    b.step(0)
    assert a.world.recording().equals(b.world.recording())


def test_bad_render_mode_named():
    with pytest.raises(ValueError, match="render_mode must be one of"):
        Idle(render_mode="human")


def test_rerun_mode_writes_one_file_per_episode(tmp_path):
    env = Idle(render_mode="rerun", rrd_dir=tmp_path)
    env.reset(seed=0)
    for _ in range(10):
        env.step(0)
    env.reset(seed=1)
    env.step(0)
    env.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "scenario-episode0000.rrd",
        "scenario-episode0001.rrd",
    ]
