"""The registry of sensors and streams: the one list that the rest of the simulator iterates.

:data:`SENSORS` lists the simulated sensors in registration order; :data:`STREAMS` maps every
stream name of a :class:`~teamloc.sim.recording.Recording` to its declaration (the sensors'
streams in that order, then the streams only recorded data fills). ``World``, the Recording
(fields, storage, equality, summary), the scenario reader (``[sensors.<section>]`` tables),
the rerun logger, the summary printing of the command line and the environments' observations
all iterate over these.

Adding a sensor: write its module under ``teamloc/sim/sensors/`` and append its class to
:data:`SENSORS`. Append, never insert: a sensor's place decides the spawn index of its random
generator (:data:`SEED_STREAMS`), so inserting one would change every later sensor's noise.
"""

from __future__ import annotations

from teamloc.sim.sensors.base import Sensor
from teamloc.sim.sensors.bearing import BearingSensor
from teamloc.sim.sensors.landmark_bearing import LandmarkBearingSensor
from teamloc.sim.sensors.landmark_range import LandmarkRangeSensor
from teamloc.sim.sensors.odometry import WheelOdometry
from teamloc.sim.sensors.quad_odometry import QuadOdometry
from teamloc.sim.sensors.range import RangeSensor
from teamloc.sim.sensors.recorded import RECORDED_STREAMS
from teamloc.sim.streams import Stream

SENSORS: tuple[type[Sensor], ...] = (
    BearingSensor,
    RangeSensor,
    LandmarkBearingSensor,
    WheelOdometry,
    QuadOdometry,
    LandmarkRangeSensor,
)

STREAMS: dict[str, Stream] = {
    s.name: s for s in (*(sensor.stream for sensor in SENSORS), *RECORDED_STREAMS)
}

# Generators of the scenario seed, in SeedSequence.spawn order: the layout and the motion
# planners, then one per distinct sensor seed stream in registration order. Appending a
# sensor appends a generator and leaves every earlier one as it was.
SEED_STREAMS: tuple[str, ...] = ("layout", "motion") + tuple(
    dict.fromkeys(sensor.seed_stream for sensor in SENSORS)
)


def sensor(section: str) -> type[Sensor]:
    """The sensor class of scenario section ``[sensors.<section>]``.

    Raises
    ------
    KeyError
        No sensor has that section.
    """
    for cls in SENSORS:
        if cls.section == section:
            return cls
    raise KeyError(f"no sensor with section {section!r}")


def _check_unique() -> None:
    sections = [s.section for s in SENSORS]
    streams = [s.stream.name for s in SENSORS]
    if len(set(sections)) != len(sections) or len(set(streams)) != len(streams):
        raise RuntimeError("registry: two sensors share a section or a stream")


_check_unique()
