"""Render modes: MuJoCo offscreen frames and rerun episode logs."""

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import teamloc.envs  # noqa: F401

RERUN = Path(sys.executable).with_name("rerun")


def test_rgb_array_frame_shows_the_scene_and_changes_when_robots_move(small):
    env = gym.make(
        "teamloc/TeamLocalization-v0",
        scenario=small,
        render_mode="rgb_array",
        render_size=(96, 128),
    )
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (96, 128, 3) and first.dtype == np.uint8
    # Not blank: many distinct colours and real contrast (floor, walls, robots, landmarks).
    assert first.std() > 10 and len(np.unique(first.reshape(-1, 3), axis=0)) > 50
    for _ in range(10):
        env.step({"wheels": np.ones((4, 2), np.float32)})
    assert np.abs(env.render().astype(int) - first).sum() > 0
    env.close()
    env.close()  # closing twice is allowed


@pytest.mark.parametrize("env_id", ["teamloc/TeamLocalization-v0", "teamloc/RelativePose-v0"])
def test_check_env_including_render_modes(env_id, small, tmp_path):
    kwargs = {"scenario": small} if "Team" in env_id else {"reward": "crlb"}
    env = gym.make(env_id, render_size=(48, 64), rrd_dir=tmp_path, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_rerun_mode_writes_one_rrd_per_episode(small, tmp_path):
    env = gym.make(
        "teamloc/TeamLocalization-v0", scenario=small, render_mode="rerun", rrd_dir=tmp_path
    )
    env.reset(seed=0)
    assert env.render() is None
    done = False
    while not done:  # 20 steps: truncated, logged at the end of the episode
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.reset()
    for _ in range(3):
        env.step(env.action_space.sample())
    env.close()  # the unfinished second episode is logged on close
    files = sorted(tmp_path.glob("*.rrd"))
    assert [f.name for f in files] == ["small-episode0000.rrd", "small-episode0001.rrd"]
    assert all(f.stat().st_size > 5_000 for f in files)
    if RERUN.exists():
        res = subprocess.run([str(RERUN), "rrd", "verify", str(files[0])], capture_output=True)
        assert res.returncode == 0, res.stderr
