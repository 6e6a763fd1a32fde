"""Reading scenario tables: checks, declared settings, noise."""

from dataclasses import dataclass

import numpy as np
import pytest

from teamloc.sim.config import (
    NoiseConfig,
    ScenarioError,
    Table,
    boolean,
    choice,
    fov,
    integer,
    noise,
    nonnegative,
    number,
    positive,
    positive_int,
    probability,
    read_settings,
    rows,
    setting,
    string,
    vector,
)


@pytest.mark.parametrize(
    ("check", "good", "bad", "message"),
    [
        (number, 1, True, "expected a number"),
        (number, -2.5, float("nan"), "must be finite"),
        (positive, 0.1, 0.0, "must be > 0"),
        (nonnegative, 0.0, -1e-9, "must be >= 0"),
        (probability, 0.0, 1.0, r"must be in \[0, 1\)"),
        (integer, 3, 3.0, "expected an integer"),
        (positive_int, 1, 0, "must be >= 1"),
        (boolean, False, 0, "expected true or false"),
        (string, "a", 1, "expected a string"),
        (fov, 360.0, 361.0, r"must be in \(0, 360\]"),
        (choice(("open", "walls")), "open", "maze", "must be one of open, walls"),
    ],
)
def test_checks_accept_and_reject_with_the_key(check, good, bad, message):
    assert check(good, "a.b") == good
    with pytest.raises(ScenarioError, match=rf"^a\.b: {message}"):
        check(bad, "a.b")


def test_rows_pad_with_nan_and_vector_checks_each():
    out = rows((2, 3))([[1, 2], [3, 4, 5]], "k")
    np.testing.assert_array_equal(out[1], [3, 4, 5])
    assert out[0, :2].tolist() == [1, 2] and np.isnan(out[0, 2])
    with pytest.raises(ScenarioError, match=r"k\[1\]: expected a list of 2 or 3 numbers"):
        rows((2, 3))([[1, 2], [1]], "k")
    assert vector(2, positive)([1, 2], "v") == (1.0, 2.0)
    with pytest.raises(ScenarioError, match="v: must be > 0"):
        vector(2, positive)([1, -2], "v")


def test_table_reports_missing_and_unknown_keys():
    t = Table({"a": 1, "zz": 2, "b": {"c": 1}}, "top")
    assert t.get("a", integer) == 1 and t.get("absent", integer, 7) == 7
    with pytest.raises(ScenarioError, match="top.req: required key is missing"):
        t.get("req", integer)
    sub = t.table("b")
    assert sub.key("c") == "top.b.c"
    with pytest.raises(ScenarioError, match="top.zz: unknown key"):
        t.done()
    with pytest.raises(ScenarioError, match="top.b: must be a table"):
        Table(3, "top.b")


@dataclass(frozen=True)
class Beacon:
    enabled: bool = setting(False, boolean)
    reach: float = setting(2.0, positive)
    noise: NoiseConfig = setting(NoiseConfig(), noise)


def test_read_settings_uses_the_declared_defaults_and_checks():
    assert read_settings(Beacon, Table({}, "sensors.beacon")) == Beacon()
    got = read_settings(Beacon, Table({"reach": 3, "enabled": True}, "sensors.beacon"))
    assert got == Beacon(enabled=True, reach=3.0)
    with pytest.raises(ScenarioError, match="sensors.beacon.reach: must be > 0"):
        read_settings(Beacon, Table({"reach": -1}, "sensors.beacon"))
    with pytest.raises(ScenarioError, match="sensors.beacon.colour: unknown key"):
        read_settings(Beacon, Table({"colour": 1}, "sensors.beacon"))


def test_noise_tables_and_draws():
    g = noise({"kind": "gaussian", "std_deg": 2.0}, "n")
    draws = g.sample(np.random.default_rng(0), 20000)
    assert np.std(draws) == pytest.approx(np.deg2rad(2.0), rel=0.03)
    assert g.std_rad == pytest.approx(np.deg2rad(2.0))
    u = noise({"kind": "uniform", "half_width_deg": 3.0}, "n")
    draws = u.sample(np.random.default_rng(0), 20000)
    assert np.abs(draws).max() <= np.deg2rad(3.0)
    assert np.std(draws) == pytest.approx(u.std_rad, rel=0.03)
    none = noise({"kind": "none"}, "n")
    assert none.std_rad == 0.0 and not none.sample(np.random.default_rng(0), 3).any()
    with pytest.raises(ScenarioError, match="n.std_deg: required for gaussian noise"):
        noise({"kind": "gaussian"}, "n")
    with pytest.raises(ScenarioError, match="n.half_width_deg: required for uniform noise"):
        noise({"kind": "uniform"}, "n")
