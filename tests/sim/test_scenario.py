import numpy as np
import pytest

from teamloc.sim.scenario import ScenarioError, load_scenario


def base(**overrides):
    sc = {
        "seed": 7,
        "duration": 2.0,
        "arena": {"kind": "open", "size": [4.0, 4.0]},
        "robots": [{"kind": "epuck", "count": 3}],
    }
    sc.update(overrides)
    return sc


def test_example_file_loads(tmp_path):
    text = """
seed = 7
duration = 20.0
physics_dt = 0.002
control_rate = 50.0
sensing_rate = 20.0
[arena]
kind = "pillars"
size = [4.0, 4.0]
pillars = [[1.0, 0.5, 0.1]]
walls = [[-1.0, 0.0, 1.0, 0.0]]
landmarks = [[0.0, 1.0], [0.0, -1.0]]
[[robots]]
kind = "epuck"
count = 6
motion = "random_waypoints"
[[robots]]
kind = "quadrotor"
count = 2
altitude = 1.0
[sensors.bearing]
max_range = 2.0
fov_deg = 360.0
noise = { kind = "gaussian", std_deg = 0.5 }
dropout = 0.0
[sensors.range]
max_range = 3.0
noise_std = 0.02
[sensors.landmark_bearing]
max_range = 10.0
noise = { kind = "gaussian", std_deg = 0.5 }
[sensors.odometry]
ticks_per_rev = 1000
"""
    path = tmp_path / "s.toml"
    path.write_text(text)
    sc = load_scenario(path)
    assert len(sc.robots) == 8 and sc.kinds.count("quadrotor") == 2
    assert sc.layout.pillars.shape == (1, 3) and sc.layout.walls.shape == (1, 4)
    assert sc.sensors.bearing.noise.std_deg == 0.5


def test_resolved_dict_reproduces_scenario():
    sc = load_scenario(base(arena={"kind": "pillars"}, robots=[{"kind": "epuck", "count": 5}]))
    again = load_scenario(sc.to_dict())
    assert again.to_dict() == sc.to_dict()
    np.testing.assert_array_equal(again.layout.pillars, sc.layout.pillars)


def test_random_layout_is_seeded():
    a = load_scenario(base(arena={"kind": "walls"}, robots=[{"kind": "epuck", "count": 5}]))
    b = load_scenario(base(arena={"kind": "walls"}, robots=[{"kind": "epuck", "count": 5}]))
    c = load_scenario(base(seed=8, arena={"kind": "walls"}, robots=[{"kind": "epuck", "count": 5}]))
    assert a.to_dict() == b.to_dict()
    assert a.to_dict() != c.to_dict()
    assert a.layout.walls.shape == (2, 4)


@pytest.mark.parametrize(
    "overrides, key",
    [
        ({"durationn": 3.0}, "durationn"),
        ({"arena": {"kind": "open", "colour": "red"}}, "arena.colour"),
        ({"sensors": {"bearing": {"max_rnage": 2.0}}}, "sensors.bearing.max_rnage"),
        ({"duration": "long"}, "duration"),
        ({"seed": 1.5}, "seed"),
        ({"robots": [{"kind": "epuck", "count": "3"}]}, r"robots\[0\].count"),
        ({"sensing_rate": 0.0}, "sensing_rate"),
        ({"control_rate": -50.0}, "control_rate"),
        ({"physics_dt": 0.0}, "physics_dt"),
        ({"sensors": {"bearing": {"max_range": -1.0}}}, "sensors.bearing.max_range"),
        ({"sensors": {"range": {"max_range": 0}}}, "sensors.range.max_range"),
        ({"sensors": {"bearing": {"fov_deg": 400.0}}}, "sensors.bearing.fov_deg"),
        ({"sensors": {"bearing": {"dropout": 1.0}}}, "sensors.bearing.dropout"),
        ({"sensors": {"bearing": {"noise": {"kind": "gaussian"}}}}, "std_deg"),
        ({"sensing_rate": 30.0}, "sensing_rate"),
        ({"arena": {"kind": "maze"}}, "arena.kind"),
        ({"robots": [{"kind": "tank"}]}, r"robots\[0\].kind"),
        ({"robots": []}, "robots"),
    ],
)
def test_bad_input_names_the_key(overrides, key):
    with pytest.raises(ScenarioError, match=key):
        load_scenario(base(**overrides))


def test_overlapping_robots_rejected():
    sc = base(robots=[{"kind": "epuck", "count": 2, "poses": [[0, 0, 0], [0.05, 0, 0]]}])
    with pytest.raises(ScenarioError, match=r"robots\[0\].poses\[1\].*overlaps robot 0"):
        load_scenario(sc)


def test_robot_outside_arena_rejected():
    sc = base(robots=[{"kind": "epuck", "count": 1, "poses": [[1.99, 0, 0]]}])
    with pytest.raises(ScenarioError, match="outside the arena"):
        load_scenario(sc)


def test_robot_on_pillar_rejected():
    sc = base(
        arena={"kind": "pillars", "pillars": [[0.0, 0.0, 0.2]]},
        robots=[{"kind": "epuck", "count": 1, "poses": [[0.1, 0, 0]]}],
    )
    with pytest.raises(ScenarioError, match="overlaps a pillar"):
        load_scenario(sc)


def test_quadrotor_altitude_above_arena_rejected():
    sc = base(
        arena={"kind": "open", "height": 1.5},
        robots=[{"kind": "quadrotor", "count": 1, "altitude": 2.0}],
    )
    with pytest.raises(ScenarioError, match=r"robots\[0\].altitude.*above the arena"):
        load_scenario(sc)


def test_pose_count_mismatch_rejected():
    sc = base(robots=[{"kind": "epuck", "count": 2, "poses": [[0, 0, 0]]}])
    with pytest.raises(ScenarioError, match=r"robots\[0\].poses"):
        load_scenario(sc)


def test_speed_limit_rejected():
    with pytest.raises(ScenarioError, match=r"robots\[0\].speed"):
        load_scenario(base(robots=[{"kind": "epuck", "speed": 0.5}]))


def test_invalid_toml(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("seed = = 3")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)


def test_shipped_scenarios_by_name():
    from teamloc.sim.scenario import scenario_names, scenario_path

    names = scenario_names()
    assert {"open", "walls", "pillars", "ring", "two_landmarks", "mixed_team"} <= set(names)
    path = scenario_path("pillars")
    assert path.name == "pillars.toml" and path.is_file()
    assert scenario_path("pillars.toml") == path
    assert load_scenario("pillars").to_dict() == load_scenario(path).to_dict()
    with pytest.raises(FileNotFoundError, match="shipped scenarios: .*pillars"):
        scenario_path("no_such_scenario")


def test_sensor_tables_come_from_the_registry():
    from teamloc.sim.registry import SENSORS

    sc = load_scenario(base(sensors={"range": {"noise_std": 0.1}}))
    assert list(sc.sensors) == [cls.section for cls in SENSORS]
    assert sc.sensors.range.noise_std == 0.1 and sc.sensors["range"] is sc.sensors.range
    assert sc.sensors.bearing == SENSORS[0].settings()
    with pytest.raises(ScenarioError, match="sensors.sonar: unknown key"):
        load_scenario(base(sensors={"sonar": {"enabled": True}}))
    with pytest.raises(AttributeError, match="no sensor 'sonar'"):
        getattr(sc.sensors, "sonar")  # noqa: B009


def test_an_off_by_default_sensor_is_written_only_when_configured():
    plain = load_scenario(base()).to_dict()["sensors"]
    assert set(plain) == {"bearing", "range", "landmark_bearing", "odometry", "quad_odometry"}
    on = load_scenario(base(sensors={"landmark_range": {"enabled": True}}))
    assert on.to_dict()["sensors"]["landmark_range"]["enabled"] is True
    tuned = load_scenario(base(sensors={"landmark_range": {"max_range": 4.0}}))
    assert tuned.to_dict()["sensors"]["landmark_range"]["max_range"] == 4.0
    assert load_scenario(tuned.to_dict()).sensors == tuned.sensors


def test_seed_streams_split_the_seed_per_component():
    from teamloc.sim.scenario import seed_streams

    seeds = seed_streams(3)
    assert list(seeds)[:2] == ["layout", "motion"] and "landmark_range" in seeds
    draws = {k: np.random.default_rng(v).random() for k, v in seeds.items()}
    assert len(set(draws.values())) == len(draws)


# --- impossible or hostile inputs fail fast with a one-line error ---------------------------


def _team(count=2, **arena):
    return {
        "duration": 0.2,
        "arena": {"kind": "open", "size": [4.0, 4.0], **arena},
        "robots": [{"kind": "epuck", "count": count}],
    }


@pytest.mark.parametrize("count", [10000, 9223372036854775807, 400])
def test_teams_that_cannot_fit_fail_before_placing(count):
    # 400 e-pucks would cover 2.6 of 16 m^2 - fine; 10000 cannot fit at all; the largest
    # int64 must not start a placement loop either.
    import time

    t0 = time.perf_counter()
    if count == 400:
        assert len(load_scenario(_team(count)).robots) == 400
        return
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.count"):
        load_scenario(_team(count))
    assert time.perf_counter() - t0 < 1.0


def test_packing_bound_counts_the_area():
    # 1000 e-pucks (footprint radius 0.035 m + 0.01 clearance) cover 6.4 m^2: too many for a
    # 3 x 3 m arena (half of 9 m^2), fine in 4 x 4.
    with pytest.raises(ScenarioError, match="at most 50%"):
        load_scenario(_team(1000, size=[3.0, 3.0]))


@pytest.mark.parametrize(
    "arena, key",
    [
        ({"kind": "pillars", "n_pillars": 100000}, "arena.n_pillars"),
        ({"kind": "walls", "n_walls": 100000}, "arena.n_walls"),
        ({"kind": "pillars", "n_pillars": 300}, "arena.n_pillars"),
        ({"kind": "pillars", "size": [0.4, 0.4]}, "arena.n_pillars"),
        ({"size": [0.05, 0.05]}, "arena.size"),
    ],
)
def test_obstacle_counts_and_tiny_arenas_are_bounded(arena, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(_team(**arena))


def test_physics_dt_above_the_contact_limit_is_refused():
    with pytest.raises(ScenarioError, match="physics_dt: at most 0.01"):
        load_scenario({**_team(), "physics_dt": 0.02, "control_rate": 50.0})
    assert load_scenario({**_team(), "physics_dt": 0.01}).physics_dt == 0.01


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.mkdir(), "is a directory"),
        (lambda p: p.write_bytes(b'name = "\xff\xfe"\n'), "not UTF-8"),
        (lambda p: p.write_text("a = " + "[" * 3000 + "]" * 3000), "nested too deep"),
        (lambda p: p.write_text("# " + "x" * (1 << 20)), "larger than"),
    ],
)
def test_unreadable_scenario_files_name_the_file(tmp_path, make, message):
    path = tmp_path / "s.toml"
    make(path)
    with pytest.raises(ScenarioError, match=message) as err:
        load_scenario(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_a_device_is_not_a_scenario():
    import os

    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario("/dev/zero")


def test_long_robot_names_are_kept_whole(tmp_path):
    # They were cut to 32 characters, so two robots could end up with one name.
    from teamloc.sim import World
    from teamloc.sim.recording import Recording

    long = "r" * 40
    sc = {**_team(2), "robots": [{"kind": "epuck", "count": 2, "name": long}]}
    rec = World(sc).run()
    assert list(rec.names) == [f"{long}0", f"{long}1"]
    rec.save(tmp_path / "recording.npz")
    assert list(Recording.load(tmp_path / "recording.npz").names) == list(rec.names)


def test_a_folder_named_like_a_shipped_scenario_does_not_hide_it(tmp_path, monkeypatch):
    # `teamloc simulate ring --out ring` a second time found the folder ./ring first.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ring").mkdir()
    assert len(load_scenario("ring").robots) == 8
    (tmp_path / "mine").mkdir()
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario("mine")
