"""Adapter from a :class:`~teamloc.sim.recording.Recording` (simulated or MRCLAM) to the team
localizer's inputs (:mod:`teamloc.estimators.team_localization`).

* :func:`team_model` - robot kinds (e-pucks and MRCLAM robots are ``"ground"``, quadrotors
  ``"air"``), sensor heights, landmarks;
* :func:`sensor_noise` - the standard deviations the localizer assumes: from the scenario's
  sensor settings for simulated runs, from :data:`MRCLAM_NOISE` for MRCLAM data;
* :func:`team_data` - every stream as localizer rows: odometry as increments with covariances
  (wheel encoders through the differential-drive model; quadrotor and MRCLAM odometry as
  dead-reckoned tracks), bearings and ranges with their sigmas and, for data whose rows carry
  exact measurement times (MRCLAM), the motion of every robot from its tick pose to the
  measurement instant (motion compensation by its own odometry);
* :func:`truth` - true positions and headings for evaluation;
* :func:`parse_without` - the ``--without`` option of ``teamloc localize``.

Examples
--------
>>> import numpy as np
>>> from teamloc.sim.recording import Recording, empty_stream
>>> streams = {k: empty_stream(k) for k in ("bearings", "ranges", "landmark_bearings", "odometry")}
>>> rec = Recording(times=[0.0, 0.05], kinds=["epuck", "quadrotor"], truth=np.zeros((2, 2, 7)),
...                 landmarks=np.zeros((0, 3)), config={}, **streams)
>>> team_model(rec).kinds
('ground', 'air')
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from teamloc.estimators.odometry import MotionNoise, differential_drive_increments, track_increments
from teamloc.estimators.team_data import TeamData, TeamModel, empty_rows
from teamloc.geometry import integrate_unicycle, wrap_angle, yaw_of
from teamloc.models.scene import EPUCK_WHEEL_RADIUS, EPUCK_WHEEL_SEPARATION, REST_HEIGHT
from teamloc.sim.recording import Recording, write_npz

__all__ = [
    "ESTIMATES_FILE",
    "MRCLAM_NOISE",
    "SensorNoise",
    "TeamStream",
    "load_estimates",
    "parse_without",
    "save_estimates",
    "sensor_noise",
    "team_data",
    "team_model",
    "truth",
]

GROUND_KINDS = ("epuck", "ground")
SIGMA_FLOOR = 1e-4  # [rad] / [m]: noise-free sensors still get a finite weight


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations the localizer assumes for each sensor.

    Attributes
    ----------
    bearing, landmark_bearing : float
        Azimuth and elevation standard deviation [rad].
    range, landmark_range : tuple of float
        ``(c0, c1)``: range standard deviation ``c0 + c1 d`` at distance ``d`` [m].
    tilt : float
        Extra bearing standard deviation when a quadrotor observes [rad]: its sensor frame
        tilts with the attitude the localizer does not estimate.
    wheel_slip : float
        Variance of each wheel's travel per metre [m^2/m] (encoders).
    radius_error : float
        Relative wheel-radius standard deviation (encoders).
    count_noise : float
        Standard deviation of the random walk on the encoder readings per tick [counts].
    track : MotionNoise
        Increment noise of dead-reckoned tracks of ground robots without encoder counts.
    track_lag : float
        Delay [s] between the logged motion and the robot's actual motion (the logged
        velocities of the MRCLAM robots lead Vicon and the cameras by about 0.2 s): the track
        at tick time t is taken at t - lag.
    track_scale : tuple of float
        ``(forward, turn)`` factors on the increments of dead-reckoned tracks (odometry
        calibration: the logged velocities over-state the motion).
    quad_track : MotionNoise
        Increment noise of quadrotor odometry.
    """

    bearing: float = 0.0087
    landmark_bearing: float = 0.0087
    range: tuple[float, float] = (0.02, 0.0)
    landmark_range: tuple[float, float] = (0.02, 0.0)
    tilt: float = 0.02
    wheel_slip: float = 1e-5
    radius_error: float = 0.0
    count_noise: float = 0.0
    track: MotionNoise = field(default_factory=MotionNoise)
    track_lag: float = 0.0
    track_scale: tuple[float, float] = (1.0, 1.0)
    quad_track: MotionNoise = field(
        default_factory=lambda: MotionNoise(per_s=3.3e-5, heading_per_s=5e-6, vertical_per_s=3.3e-5)
    )


# Measured on MRCLAM dataset 6 against its Vicon ground truth, first half of the run (robust
# spreads of the residuals at the exact measurement instants): landmark bearings 0.007-0.010
# rad, robot bearings 0.004-0.007 rad; ranges grow with distance (landmark ranges 0.036 m at
# 1-2 m, 0.08 at 2-3 m, 0.13 at 3-4 m, 0.17 at 4-6 m; robot ranges 0.08-0.19 m). Odometry: the
# logged (v, omega) lead the motion by 0.16-0.22 s (cross-correlation of omega with Vicon's
# heading rate) and over-state it (least-squares scale of 1 s increments against Vicon's, with
# the 0.2 s lag applied: 0.93 forward, 0.92 turning, 0.905-0.933 per robot; without the lag the
# misaligned increments dilute the turning scale to 0.86-0.92, 0.89 pooled, which is where an
# earlier 0.88 came from); after the lag and scale the 1 s heading increment errs by
# 0.024-0.03 rad and the forward one by 0.01 m.
# The range errors are far from white: between frames of the same robot and landmark (or robot
# pair) they correlate at 0.95 over 0.2 s, 0.67 over 2 s, 0.4 over 5 s and 0.1-0.2 over 30 s
# (first half, against Vicon). A localizer that fuses every frame as independent counts the
# same error many times. The range sigmas below are therefore the spreads above widened by
# each kind's effective factor: sqrt(sum_ij rho(t_i - t_j) / n) over the frames of each pair
# of the first half (landmark ranges 4.6, robot ranges 4.1), the variance a frame must carry
# so that the fused frames have the error variance their correlation gives them. (Azimuth
# errors correlate at 0.4-0.6 too, but their correlation stays at ~0.3 over tens of seconds:
# the signature of a fixed yaw offset of each camera from its robot's Vicon frame, up to
# 0.5 deg, which a wider sigma would not describe, so the azimuth sigmas stay.)
MRCLAM_NOISE = SensorNoise(
    bearing=0.008,
    landmark_bearing=0.01,
    range=(0.03 * 4.1, 0.035 * 4.1),
    landmark_range=(0.01 * 4.6, 0.035 * 4.6),
    tilt=0.0,
    track=MotionNoise(
        floor=1e-6,
        along_per_m=1e-3,
        heading_per_m=1e-3,
        heading_per_rad=1e-2,
        per_s=1e-5,
        heading_per_s=2e-4,
    ),
    track_lag=0.2,
    track_scale=(0.93, 0.92),
)


def _is_ground(kinds: np.ndarray) -> np.ndarray:
    return np.isin(kinds, GROUND_KINDS)


def _simulated(rec: Recording) -> bool:
    return rec.meta.get("source") == "teamloc.sim"


def team_model(rec: Recording, landmarks: bool = True) -> TeamModel:
    """Kinds, sensor heights and (unless ``landmarks=False``) the landmarks of a recording."""
    ground = _is_ground(rec.kinds)
    offsets = np.asarray(rec.meta.get("eye_offsets", np.zeros((rec.n_robots, 3))), dtype=float)
    offsets = offsets.reshape(rec.n_robots, 3)
    sim = _simulated(rec)
    ground_z = np.array([REST_HEIGHT["epuck"] if (sim and g) else 0.0 for g in ground])
    return TeamModel(
        kinds=tuple("ground" if g else "air" for g in ground),
        ground_z=ground_z,
        eye_dz=offsets[:, 2],
        landmarks=rec.landmarks if landmarks else np.zeros((0, 3)),
    )


def _noise_std(noise: dict[str, Any] | None) -> float:
    noise = noise or {}
    kind = noise.get("kind", "gaussian")
    if kind == "none":
        return SIGMA_FLOOR
    if kind == "uniform":
        return float(np.deg2rad(noise.get("half_width_deg", 0.0))) / np.sqrt(3.0)
    return float(np.deg2rad(noise.get("std_deg", 0.5)))


def sensor_noise(rec: Recording) -> SensorNoise:
    """The sensor noise of a recording: the scenario's settings (simulated) or
    :data:`MRCLAM_NOISE` (real data)."""
    if not _simulated(rec):
        return MRCLAM_NOISE
    return _simulated_noise(rec.config)


def _simulated_noise(config: dict[str, Any]) -> SensorNoise:
    """The noise a scenario's sensor settings declare (see :class:`SensorNoise`)."""
    s = config.get("sensors", {})
    odo = s.get("odometry", {})
    quad = s.get("quad_odometry", {})
    qv = float(quad.get("velocity_noise_std", 0.02))
    qw = float(quad.get("yaw_rate_noise_std", 0.01))
    qb = float(quad.get("velocity_bias_walk", 0.005))
    rate = float(config.get("sensing_rate", 20.0))
    dt = 1.0 / rate
    # Per second: white velocity noise over one tick, plus the bias walk over ~10 s.
    per_s = qv**2 * dt + qb**2 * 10.0 * dt
    lr = s.get("landmark_range", {})
    rg = s.get("range", {})
    return SensorNoise(
        bearing=max(_noise_std(s.get("bearing", {}).get("noise")), SIGMA_FLOOR),
        landmark_bearing=max(_noise_std(s.get("landmark_bearing", {}).get("noise")), SIGMA_FLOOR),
        range=(max(float(rg.get("noise_std", 0.02)), SIGMA_FLOOR), 0.0),
        landmark_range=(max(float(lr.get("noise_std", 0.02)), SIGMA_FLOOR), 0.0),
        count_noise=float(odo.get("tick_noise_std", 0.0)),
        radius_error=float(odo.get("radius_error_std", 0.0)),
        quad_track=MotionNoise(per_s=per_s, heading_per_s=qw**2 * dt, vertical_per_s=per_s),
    )


def truth(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """True body-origin positions (T, N, 3) and headings (T, N) (NaN where unknown)."""
    return rec.truth[..., :3].astype(float), yaw_of(rec.truth[..., 3:7].astype(float))


def parse_without(spec: str | None, names: np.ndarray) -> tuple[bool, tuple[int, ...], bool]:
    """``--without`` of ``teamloc localize``: ``"landmarks"``, ``"landmarks:Robot4,Robot5"``
    or ``"robots"``.

    Returns
    -------
    (drop all landmarks, robots whose landmark sightings are dropped, drop robot-to-robot
    measurements)

    Raises
    ------
    ValueError
        Anything else, or a robot name not in ``names``.
    """
    if spec is None:
        return False, (), False
    if spec == "robots":
        return False, (), True
    if spec == "landmarks":
        return True, (), False
    if spec.startswith("landmarks:"):
        listed = spec[len("landmarks:") :]
        wanted = [w.strip() for w in listed.split(",")]
        index = {str(n): i for i, n in enumerate(names)}
        known = ", ".join(index)
        if not listed.strip():
            raise ValueError(f"--without landmarks:NAMES: no robot named; robots: {known}")
        if not all(wanted):
            raise ValueError(f"--without landmarks:NAMES: an empty name in {listed!r}")
        unknown = [w for w in wanted if w not in index]
        if unknown:
            raise ValueError(f"--without: unknown robot {unknown[0]!r}; robots: {known}")
        twice = sorted({w for w in wanted if wanted.count(w) > 1})
        if twice:
            raise ValueError(f"--without landmarks:NAMES: {twice[0]!r} named twice")
        return False, tuple(index[w] for w in wanted), False
    raise ValueError(f"--without: 'landmarks', 'landmarks:NAME,NAME...' or 'robots', got {spec!r}")


def team_data(
    rec: Recording, noise: SensorNoise | None = None, without: str | None = None
) -> tuple[TeamModel, TeamData]:
    """The localizer's model and measurement rows for a recording.

    Parameters
    ----------
    rec : Recording
    noise : SensorNoise, optional
        Default :func:`sensor_noise` ``(rec)``.
    without : str, optional
        See :func:`parse_without`.

    Returns
    -------
    (TeamModel, TeamData)
    """
    noise = sensor_noise(rec) if noise is None else noise
    drop_landmarks, blind, drop_robots = parse_without(without, rec.names)
    model = team_model(rec, landmarks=not drop_landmarks and rec.n_landmarks > 0)
    comp = _Compensation(rec, noise)
    streams: dict[str, np.ndarray] = {"odometry": _odometry(rec, noise)}
    air = ~_is_ground(rec.kinds)
    if not drop_robots:
        streams["bearings"] = _bearings(rec.bearings, noise, air, comp)
        streams["ranges"] = _ranges(rec.ranges, noise, comp)
    if not drop_landmarks and rec.n_landmarks:
        streams["landmark_bearings"] = _landmark_bearings(
            rec.landmark_bearings, noise, air, comp, blind
        )
        streams["landmark_ranges"] = _landmark_ranges(rec.landmark_ranges, noise, comp, blind)
    return model, TeamData(times=rec.times, n_robots=rec.n_robots, **streams)


# --- odometry --------------------------------------------------------------------------------


def _odometry(rec: Recording, noise: SensorNoise) -> np.ndarray:
    parts = []
    sim = _simulated(rec)
    tpr = int(rec.config.get("sensors", {}).get("odometry", {}).get("ticks_per_rev", 1000))
    for r in range(rec.n_robots):
        if rec.kinds[r] == "quadrotor":
            q = rec.quad_odometry[rec.quad_odometry["robot"] == r]
            if len(q) < 2:
                continue
            poses = np.column_stack([q["x"], q["y"], q["z"], q["yaw"]]).astype(float)
            inc = track_increments(poses, rec.times[q["tick"]], noise.quad_track)
            ticks = q["tick"][1:]
        else:
            o = rec.odometry[rec.odometry["robot"] == r]
            if len(o) < 2:
                continue
            if sim:
                inc = differential_drive_increments(
                    np.diff(o["left_ticks"].astype(np.int64)),
                    np.diff(o["right_ticks"].astype(np.int64)),
                    ticks_per_rev=tpr,
                    wheel_radius=EPUCK_WHEEL_RADIUS,
                    wheel_separation=EPUCK_WHEEL_SEPARATION,
                    slip_per_m=noise.wheel_slip,
                    radius_std=noise.radius_error,
                    count_noise_std=noise.count_noise,
                )
            else:
                inc = _GroundTrack(rec, r, noise).increments(noise)
            ticks = o["tick"][1:]
        rows = empty_rows("odometry", len(ticks))
        rows["tick"], rows["robot"] = ticks, r
        rows["delta"], rows["covariance"] = inc.delta, inc.covariance
        parts.append(rows)
    if not parts:
        return empty_rows("odometry")
    out = np.concatenate(parts)
    return out[np.argsort(out["tick"], kind="stable")]


class _GroundTrack:
    """A ground robot's dead-reckoned pose at any instant, delayed by ``noise.track_lag``:
    exact arcs of the logged velocity samples (``velocity_odometry``) when the recording has
    them, else the ``odometry`` stream's tick poses interpolated."""

    def __init__(self, rec: Recording, robot: int, noise: SensorNoise) -> None:
        self.rec, self.robot, self.lag = rec, robot, noise.track_lag
        v = rec.velocity_odometry
        self.samples = v[v["robot"] == robot] if len(v) else v[:0]
        o = rec.odometry[rec.odometry["robot"] == robot]
        self.t = rec.times[o["tick"]]
        self.xyt = (o["x"].astype(float), o["y"].astype(float), np.unwrap(o["theta"].astype(float)))

    def at(self, times: np.ndarray) -> np.ndarray:
        """(M, 3) x, y, theta (theta unwrapped) at ``times - lag`` in one fixed frame."""
        q = np.asarray(times, dtype=float) - self.lag
        if len(self.samples):
            s = self.samples
            pose = integrate_unicycle(s["time"], s["v"], s["w"], q, float(self.t[0]))
            pose[:, 2] = np.unwrap(pose[:, 2]) if len(pose) > 1 else pose[:, 2]
            return pose
        return np.column_stack([np.interp(q, self.t, v) for v in self.xyt])

    def increments(self, noise: SensorNoise):
        """Increments between the robot's ticks, scaled by ``noise.track_scale``."""
        p = self.at(self.t)
        poses = np.column_stack([p[:, 0], p[:, 1], np.zeros(len(p)), wrap_angle(p[:, 2])])
        inc = track_increments(poses, self.t, noise.track)
        fwd, turn = noise.track_scale
        if (fwd, turn) == (1.0, 1.0):
            return inc
        delta = inc.delta * np.array([fwd, fwd, 1.0, turn])
        return type(inc)(delta=delta, covariance=noise.track.covariance(delta, np.diff(self.t)))


class _Compensation:
    """Each robot's motion from its tick pose to exact measurement instants, by its own
    odometry (delayed and scaled like the increments; simulated recordings measure at the
    ticks, so every offset is zero there)."""

    def __init__(self, rec: Recording, noise: SensorNoise) -> None:
        self.rec, self.scale = rec, noise.track_scale
        self.exact = not _simulated(rec)  # simulated rows are measured at their ticks
        self.tracks = {}
        if self.exact:
            for r in range(rec.n_robots):
                if _is_ground(rec.kinds[r : r + 1])[0] and np.any(rec.odometry["robot"] == r):
                    self.tracks[r] = _GroundTrack(rec, r, noise)

    def offsets(self, stream: str, robots: np.ndarray, ticks: np.ndarray) -> np.ndarray:
        """(m, 3) body-frame motion (dx, dy, dyaw) from each row's tick to its instant."""
        out = np.zeros((len(robots), 3))
        if not self.exact or not len(robots):
            return out
        rows = getattr(self.rec, stream)
        when = rows["time"].astype(float)
        tick_t = self.rec.times[ticks]
        for r in np.unique(robots):
            sel = robots == r
            if r not in self.tracks:
                continue
            a, b = self.tracks[r].at(tick_t[sel]), self.tracks[r].at(when[sel])
            c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
            dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
            out[sel, 0] = self.scale[0] * (c * dx + s * dy)
            out[sel, 1] = self.scale[0] * (-s * dx + c * dy)
            out[sel, 2] = self.scale[1] * (b[:, 2] - a[:, 2])
        return out


# --- measurements ----------------------------------------------------------------------------


def _offsets(comp: _Compensation | None, stream: str, robots: np.ndarray, ticks: np.ndarray):
    return np.zeros((len(robots), 3)) if comp is None else comp.offsets(stream, robots, ticks)


def _bearings(b: np.ndarray, noise: SensorNoise, air: np.ndarray, comp=None) -> np.ndarray:
    rows = empty_rows("bearings", len(b))
    rows["tick"], rows["observer"], rows["target"] = b["tick"], b["observer"], b["target"]
    rows["azimuth"] = wrap_angle(b["azimuth"].astype(float))
    rows["elevation"] = b["elevation"]
    obs, tgt = b["observer"].astype(int), b["target"].astype(int)
    sigma = np.hypot(noise.bearing, np.where(air[obs], noise.tilt, 0.0))
    rows["sigma_azimuth"] = sigma
    rows["sigma_elevation"] = np.where(air[obs] | air[tgt], sigma, np.inf)
    rows["observer_offset"] = _offsets(comp, "bearings", obs, b["tick"])
    rows["target_offset"] = _offsets(comp, "bearings", tgt, b["tick"])
    return rows


def _ranges(r: np.ndarray, noise: SensorNoise, comp=None) -> np.ndarray:
    rows = empty_rows("ranges", len(r))
    rows["tick"], rows["i"], rows["j"] = r["tick"], r["i"], r["j"]
    rows["range"] = r["range"]
    rows["sigma"] = noise.range[0] + noise.range[1] * np.abs(r["range"].astype(float))
    rows["i_offset"] = _offsets(comp, "ranges", r["i"].astype(int), r["tick"])
    rows["j_offset"] = _offsets(comp, "ranges", r["j"].astype(int), r["tick"])
    return rows


def _landmark_bearings(
    b: np.ndarray, noise: SensorNoise, air: np.ndarray, comp=None, blind: tuple[int, ...] = ()
) -> np.ndarray:
    offsets = _offsets(comp, "landmark_bearings", b["observer"].astype(int), b["tick"])
    keep = ~np.isin(b["observer"], blind)
    b = b[keep]
    rows = empty_rows("landmark_bearings", len(b))
    rows["tick"], rows["observer"], rows["landmark"] = b["tick"], b["observer"], b["landmark"]
    rows["azimuth"] = wrap_angle(b["azimuth"].astype(float))
    rows["elevation"] = b["elevation"]
    obs = b["observer"].astype(int)
    sigma = np.hypot(noise.landmark_bearing, np.where(air[obs], noise.tilt, 0.0))
    rows["sigma_azimuth"] = sigma
    rows["sigma_elevation"] = np.where(air[obs], sigma, np.inf)
    rows["observer_offset"] = offsets[keep]
    return rows


def _landmark_ranges(
    r: np.ndarray, noise: SensorNoise, comp=None, blind: tuple[int, ...] = ()
) -> np.ndarray:
    offsets = _offsets(comp, "landmark_ranges", r["observer"].astype(int), r["tick"])
    keep = ~np.isin(r["observer"], blind)
    r = r[keep]
    rows = empty_rows("landmark_ranges", len(r))
    rows["tick"], rows["observer"], rows["landmark"] = r["tick"], r["observer"], r["landmark"]
    rows["range"] = r["range"]
    c0, c1 = noise.landmark_range
    rows["sigma"] = c0 + c1 * np.abs(r["range"].astype(float))
    rows["observer_offset"] = offsets[keep]
    return rows


class TeamStream:
    """Tick-by-tick inputs of a :class:`~teamloc.estimators.team_localization.TeamLocalizer`
    from a simulated team's own measurements (``World.last_measurement``): what an environment
    feeds its on-line localizer.

    Parameters
    ----------
    config : dict
        The resolved scenario (``Scenario.to_dict()``, as a recording's ``config``).
    kinds, names : sequence of str
        Robot kinds (``"epuck"``, ``"quadrotor"``) and names.
    eye_offsets : (N, 3) array_like
        Sensor origins in the body frames.
    landmarks : (L, 3) array_like
        Landmark positions.
    noise : SensorNoise, optional
        Default: from the scenario's sensor settings (:func:`sensor_noise`).

    Examples
    --------
    >>> import numpy as np
    >>> from teamloc.sim.recording import stream_dtype
    >>> ts = TeamStream({"sensing_rate": 20.0}, ["epuck"], ["epuck0"], np.zeros((1, 3)),
    ...                 np.zeros((0, 3)))
    >>> odo = np.zeros(1, dtype=stream_dtype("odometry"))
    >>> odo["left_ticks"], odo["right_ticks"] = 100, 100
    >>> _ = ts.update_args({"odometry": odo}, 0.0)          # the first reading
    >>> odo["left_ticks"], odo["right_ticks"] = 200, 200   # 100 ticks of both wheels later
    >>> args = ts.update_args({"odometry": odo}, 0.05)
    >>> round(float(args["odometry"]["delta"][0, 0]), 6)  # 100 ticks of a 20.5 mm wheel
    0.012881
    """

    def __init__(
        self,
        config: dict[str, Any],
        kinds,
        names,
        eye_offsets,
        landmarks,
        noise: SensorNoise | None = None,
    ) -> None:
        self.kinds = np.asarray(kinds, dtype="<U16")
        self.names = np.asarray(names, dtype="<U32")
        n = len(self.kinds)
        self.air = ~_is_ground(self.kinds)
        self.landmarks = np.asarray(landmarks, dtype=float).reshape(-1, 3)
        offsets = np.asarray(eye_offsets, dtype=float).reshape(n, 3)
        self.model = TeamModel(
            kinds=tuple("air" if a else "ground" for a in self.air),
            ground_z=np.where(self.air, 0.0, REST_HEIGHT["epuck"]),
            eye_dz=offsets[:, 2],
            landmarks=self.landmarks,
        )
        self.config = config
        self.noise = _simulated_noise(config) if noise is None else noise
        self.tpr = int(config.get("sensors", {}).get("odometry", {}).get("ticks_per_rev", 1000))
        self.reset()

    def reset(self) -> None:
        """Forget the previous readings (a new episode)."""
        self._ticks: dict[int, np.ndarray] = {}
        self._quad: dict[int, np.ndarray] = {}
        self._time = None

    def update_args(self, measurements: dict[str, np.ndarray], time: float) -> dict[str, Any]:
        """Keyword arguments of ``TeamLocalizer.update`` for one tick's measurement rows.

        Parameters
        ----------
        measurements : dict
            ``{stream: rows}`` in the recording's layouts (missing streams: none).
        time : float
            The tick's time [s].

        Returns
        -------
        dict
            ``time`` and the five localizer streams.
        """
        get = measurements.get
        args: dict[str, Any] = {"time": float(time)}
        args["odometry"] = self._odometry(get("odometry"), get("quad_odometry"), time)
        b, r = get("bearings"), get("ranges")
        lb, lr = get("landmark_bearings"), get("landmark_ranges")
        args["bearings"] = _bearings(b, self.noise, self.air) if b is not None else None
        args["ranges"] = _ranges(r, self.noise) if r is not None else None
        if len(self.landmarks):
            args["landmark_bearings"] = (
                _landmark_bearings(lb, self.noise, self.air) if lb is not None else None
            )
            args["landmark_ranges"] = _landmark_ranges(lr, self.noise) if lr is not None else None
        self._time = float(time)
        return args

    def _odometry(self, wheels, quads, time: float) -> np.ndarray:
        parts = []
        dt = 0.0 if self._time is None else float(time) - self._time
        if wheels is not None and len(wheels):
            now = np.column_stack([wheels["left_ticks"], wheels["right_ticks"]]).astype(np.int64)
            robots = wheels["robot"].astype(int)
            known = np.array([r in self._ticks for r in robots])
            if known.any():
                prev = np.array([self._ticks[r] for r in robots[known]])
                d = now[known] - prev
                inc = differential_drive_increments(
                    d[:, 0], d[:, 1], ticks_per_rev=self.tpr, wheel_radius=EPUCK_WHEEL_RADIUS,
                    wheel_separation=EPUCK_WHEEL_SEPARATION, slip_per_m=self.noise.wheel_slip,
                    radius_std=self.noise.radius_error, count_noise_std=self.noise.count_noise,
                )  # fmt: skip
                parts.append((robots[known], inc.delta, inc.covariance))
            for r, t in zip(robots, now, strict=True):
                self._ticks[r] = t
        if quads is not None and len(quads):
            now = np.column_stack([quads["x"], quads["y"], quads["z"], quads["yaw"]]).astype(float)
            robots = quads["robot"].astype(int)
            known = np.array([r in self._quad for r in robots])
            if known.any() and dt > 0:
                prev = np.array([self._quad[r] for r in robots[known]])
                deltas = [
                    track_increments(np.stack([p, q]), np.array([0.0, dt]), self.noise.quad_track)
                    for p, q in zip(prev, now[known], strict=True)
                ]
                parts.append(
                    (
                        robots[known],
                        np.concatenate([d.delta for d in deltas]),
                        np.concatenate([d.covariance for d in deltas]),
                    )
                )
            for r, q in zip(robots, now, strict=True):
                self._quad[r] = q
        n = sum(len(p[0]) for p in parts)
        rows = empty_rows("odometry", n)
        if n:
            rows["robot"] = np.concatenate([p[0] for p in parts])
            rows["delta"] = np.concatenate([p[1] for p in parts])
            rows["covariance"] = np.concatenate([p[2] for p in parts])
        return rows


# --- results ----------------------------------------------------------------------------------

ESTIMATES_FILE = "estimates.npz"


def save_estimates(
    path,
    result,
    names: np.ndarray,
    tie: np.ndarray | None = None,
    settings: dict[str, Any] | None = None,
) -> Path:
    """Write a :class:`~teamloc.estimators.team_localization.LocalizationResult` as
    ``estimates.npz`` (no pickles), atomically (a temporary file renamed into place).

    Arrays: ``times`` (T,) [s], ``positions`` (T, N, 3) [m], ``yaw`` (T, N) [rad],
    ``covariance`` (T, N, 4, 4) over (x, y, z, yaw), ``localized`` (T, N), ``names`` (N,),
    ``frame`` and ``method`` (strings), the placements (``placement_robot``,
    ``placement_tick``, ``placement_method``), the kidnap losses (``loss_robot``,
    ``loss_tick``), ``tie_tick`` (N,) when given, and for the smoother its fixed-lag estimates
    (``lagged_positions``, ``lagged_yaw``) and the whole-run solution (``smoothed_positions``,
    ``smoothed_yaw``, ``smoothed_covariance``), and ``settings`` when given: the settings that
    produced the estimates (input, method, ``--without`` and the smoother's options for
    ``teamloc localize``) as a JSON string (``json.loads(str(f["settings"]))``).
    """
    path = Path(path)
    if path.suffix != ".npz":
        path.mkdir(parents=True, exist_ok=True)
        path = path / ESTIMATES_FILE
    arrays = {
        "times": result.times,
        "positions": result.positions,
        "yaw": result.yaw,
        "covariance": result.covariance,
        "localized": result.localized,
        "names": np.asarray(names, dtype="<U32"),
        "frame": np.array(result.frame),
        "method": np.array(result.method),
        "placement_robot": np.array([p.robot for p in result.placements], dtype=np.int64),
        "placement_tick": np.array([p.tick for p in result.placements], dtype=np.int64),
        "placement_method": np.array([p.method for p in result.placements], dtype="<U32"),
        "loss_robot": np.array([r for r, _ in result.losses], dtype=np.int64),
        "loss_tick": np.array([k for _, k in result.losses], dtype=np.int64),
        "runtime_s": np.array(result.runtime_s),
    }
    if tie is not None:
        arrays["tie_tick"] = np.asarray(tie, dtype=np.int64)
    if settings is not None:
        arrays["settings"] = np.array(json.dumps(settings, sort_keys=True))
    if result.lagged_positions is not None:
        arrays["lagged_positions"] = result.lagged_positions
        arrays["lagged_yaw"] = result.lagged_yaw
    if result.smoothed_positions is not None:
        arrays["smoothed_positions"] = result.smoothed_positions
        arrays["smoothed_yaw"] = result.smoothed_yaw
        arrays["smoothed_covariance"] = result.smoothed_covariance
    write_npz(path, arrays)
    return path


def load_estimates(path) -> dict[str, np.ndarray]:
    """Read ``estimates.npz`` (a file or the directory holding it) into a dict of arrays."""
    path = Path(path)
    if path.is_dir():
        path = path / ESTIMATES_FILE
    if not path.is_file():
        raise FileNotFoundError(f"no estimates at {path}")
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
