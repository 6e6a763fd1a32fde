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


def test_default_frames_show_the_epucks_orange_top_plates(small, hsv):
    # The visual geoms are in a group MuJoCo shows by default: each e-puck shows its orange
    # plate (group 0), not only the grey chassis (group 2).
    env = gym.make(
        "teamloc/TeamLocalization-v0",
        scenario=small,
        render_mode="rgb_array",
        render_size=(240, 320),
    )
    env.reset(seed=0)
    h, s, _ = hsv(env.render())
    env.close()
    assert ((h > 20) & (h < 45) & (s > 0.5)).sum() > 4 * 6


def test_top_camera_shows_every_robot_with_its_heading(small, hsv):
    env = gym.make(
        "teamloc/TeamLocalization-v0",
        scenario=small,
        render_mode="rgb_array",
        render_size=(480, 480),
        render_camera="top",
    )
    env.reset(seed=0)
    for _ in range(5):
        env.step({"wheels": np.tile([[0.5, 1.0]], (4, 1)).astype(np.float32)})
    frame = env.render()
    u = env.unwrapped
    poses = u.world.planar_poses()
    env.close()
    assert frame.shape == (480, 480, 3)
    extent = 2.0 + 0.3  # the arena's side plus the top camera's margin
    px = 480 / extent
    h, s, v = hsv(frame)
    orange = (h > 15) & (h < 45) & (s > 0.35)
    # Every robot sits in an orange disc of radius max(1.5 e-puck radii, 1/45 of the view)
    # (11 px here, 2 m arena at 480 px); its dark arrowhead lies ahead of it, not behind.
    radius = max(1.5 * 0.035, extent / 45) * px
    for x, y, yaw in poses:
        col, row = (x + extent / 2) * px, (extent / 2 - y) * px
        disc = np.hypot(*np.mgrid[:480, :480] - np.array([row, col])[:, None, None]) < radius
        assert orange[disc].mean() > 0.6
        ahead = (row - 1.3 * radius * np.sin(yaw), col + 1.3 * radius * np.cos(yaw))
        behind = (row + 0.9 * radius * np.sin(yaw), col - 0.9 * radius * np.cos(yaw))
        assert v[int(ahead[0]), int(ahead[1])] < 0.7 and s[int(ahead[0]), int(ahead[1])] > 0.5
        assert v[int(behind[0]), int(behind[1])] > 0.8


def test_render_camera_must_be_known(small):
    with pytest.raises(ValueError, match="render_camera must be one of"):
        gym.make("teamloc/TeamLocalization-v0", scenario=small, render_camera="side")


def test_relative_pose_env_renders_from_the_top_camera():
    """Both envs take ``render_camera``: the top view of RelativePose-v0 is square-on, so its
    frame differs from the default overview's."""
    frames = {}
    for camera in ("overview", "top"):
        env = gym.make(
            "teamloc/RelativePose-v0", render_mode="rgb_array", render_size=(120, 160),
            render_camera=camera,
        )  # fmt: skip
        env.reset(seed=0)
        frames[camera] = env.render()
        env.close()
    assert frames["top"].shape == (120, 160, 3)
    assert np.abs(frames["top"].astype(int) - frames["overview"]).mean() > 5
