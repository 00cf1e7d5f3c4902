"""The barometer in logs: PX4 ULogs (vehicle_air_data, sensor_baro), MAVROS bags (FluidPressure), bad pressures counted."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shipnav.atmosphere import altitude_from_pressure
from shipnav.io.logs import open_log
from shipnav.io.topic_maps import load_topic_map
from shipnav.io.ulog import UlogReader, _Series
from shipnav.records import BaroPressure, GpsFix

SHARED_PX4 = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "px4"
EVENTS = SHARED_PX4 / "sample_px4_events.ulg"
TAGGED = SHARED_PX4 / "sample_logging_tagged_and_default_params.ulg"
needs_px4 = pytest.mark.skipif(not (EVENTS.is_file() and TAGGED.is_file()), reason=f"the shared PX4 ULogs are absent ({SHARED_PX4})")
S = 1_000_000_000
T0 = 1_700_000_000 * S
FLUID = "sensor_msgs/msg/FluidPressure"


@needs_px4
@pytest.mark.parametrize("path", [EVENTS, TAGGED], ids=["events", "tagged"])
def test_ulog_baro_is_vehicle_air_data_and_agrees_with_px4s_altitude(path: Path) -> None:
    reader = UlogReader(path)
    baro = [r for r in reader.records() if isinstance(r, BaroPressure)]
    air = reader._series["vehicle_air_data"]
    assert len(baro) == len(air) > 200  # the selected barometer at ~20 Hz
    assert all(b.variance_pa2 == 0.0 for b in baro)
    assert np.all(np.diff([b.stamp_ns for b in baro]) > 0)
    # PX4's baro_alt_meter is the same standard atmosphere (with R = 287.1 J/(kg K) for dry air): within 0.1 m at 488 m
    ours = np.array([altitude_from_pressure(b.pressure_pa) for b in baro])
    np.testing.assert_allclose(ours, np.asarray(air.data["baro_alt_meter"], dtype=float), atol=0.1)
    assert 487.0 < np.median(ours) < 489.5


@needs_px4
def test_ulog_baro_follows_the_gps_altitude_through_the_hop() -> None:
    reader = UlogReader(EVENTS)
    records = list(reader.records())
    baro = np.array([(b.stamp_ns, altitude_from_pressure(b.pressure_pa)) for b in records if isinstance(b, BaroPressure)])
    gps = np.array([(g.stamp_ns, g.alt_m) for g in records if isinstance(g, GpsFix)])
    gps_at = np.interp(baro[:, 0], gps[:, 0], gps[:, 1])
    inside = (baro[:, 0] >= gps[0, 0]) & (baro[:, 0] <= gps[-1, 0])
    diff = baro[inside, 1] - gps_at[inside]
    assert np.std(diff) < 0.3  # the simulated baro's noise and the receiver's
    assert np.max(baro[inside, 1]) - np.median(baro[inside, 1]) > 1.5  # the hop climbs ~1.8 m


@needs_px4
def test_ulog_sensor_baro_by_topic_map_and_a_nan_pressure_is_counted() -> None:
    reader = UlogReader(EVENTS)
    raw = [r for r in reader.records(topic_map={"baro": "sensor_baro/1"}) if isinstance(r, BaroPressure)]
    assert len(raw) == len(reader._series["sensor_baro/1"]) == 31  # logged at 1 Hz
    air = reader._series["vehicle_air_data"]
    data = dict(air.data)
    pressure = np.asarray(data["baro_pressure_pa"], dtype=np.float32).copy()
    pressure[[3, 10]] = [np.nan, 0.0]
    data["baro_pressure_pa"] = pressure
    reader._series["vehicle_air_data"] = _Series(air.name, air.multi_id, data, air.types)
    baro = [r for r in reader.records() if isinstance(r, BaroPressure)]
    assert len(baro) == len(air) - 2
    assert reader.dropped["vehicle_air_data: readings without a positive finite pressure (baro_pressure_pa)"] == 2


def _fluid(store, fmt: str, t_ns: int, pressure: float):
    T = store.types
    if fmt == "ros1":
        header = T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // S, nanosec=t_ns % S), frame_id="")
    else:
        header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // S, nanosec=t_ns % S), frame_id="")
    return T[FLUID](header=header, fluid_pressure=pressure, variance=0.0)


@pytest.mark.parametrize("fmt", ["ros1", "rosbag2-sqlite3", "rosbag2-mcap"])
def test_mavros_static_pressure_is_read_and_bad_readings_are_counted(bags, tmp_path: Path, fmt: str) -> None:
    store = bags.store(fmt)
    topic = load_topic_map("mavros")["baro"]
    msgs = []
    for k in range(50):
        t = T0 + k * S // 25
        p = 101000.0 - 0.5 * k
        if k == 7:
            p = math.nan
        if k == 9:
            p = -1.0
        msgs.append((topic, FLUID, t, _fluid(store, fmt, t, p)))
    msgs.append((topic, FLUID, T0 + 20 * S // 25, _fluid(store, fmt, T0 + 20 * S // 25, 100990.0)))  # a duplicate stamp
    bag = bags.write_bag(bags.path(tmp_path, fmt), fmt, sorted(msgs, key=lambda m: m[2]))
    with open_log(bag) as log:
        baro = [r for r in log.records(topic_map=load_topic_map("mavros")) if isinstance(r, BaroPressure)]
        dropped = dict(log.dropped)
    assert len(baro) == 48  # 51 messages, 2 bad, 1 duplicate
    assert baro[0].stamp_ns == T0 and baro[0].pressure_pa == 101000.0
    assert dropped[f"barometer readings without a positive finite pressure on {topic}"] == 2
    assert dropped[f"duplicate stamps on {topic}"] == 1
