"""Angles on the ground side (gcs_tools/angles.py): the wrapped error, and plots that draw a turn through +-180 deg
as a continuous line (rov-gcs plot of a recording and of a tlog)."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools import plot, tlog
from gcs_tools.angles import Unwrapper, angle_error, unwrap, unwrap_beside, wrap_pi
from gcs_tools.record import Recording

DEG = math.pi / 180.0


def test_the_error_of_179_against_minus_179_deg_is_2_deg():
    assert math.degrees(float(angle_error(179 * DEG, -179 * DEG))) == pytest.approx(-2.0)
    assert math.degrees(float(angle_error(-179 * DEG, 179 * DEG))) == pytest.approx(2.0)
    e = angle_error(np.array([10.0, 350.0, -170.0]) * DEG, np.array([-10.0, 10.0, 170.0]) * DEG)
    assert np.degrees(e) == pytest.approx([20.0, -20.0, 20.0])
    assert np.all((wrap_pi(np.linspace(-20, 20, 101)) >= -math.pi) & (wrap_pi(np.linspace(-20, 20, 101)) < math.pi))


def test_unwrap_keeps_nan_and_unwraps_around_it():
    turn = np.radians(np.arange(150.0, 260.0, 5.0))          # 150 .. 255 deg, through 180
    wrapped = wrap_pi(turn)
    wrapped[4] = np.nan                                      # one missing sample
    out = unwrap(wrapped)
    assert np.isnan(out[4])
    finite = np.isfinite(out)
    assert np.allclose(out[finite], turn[finite])
    assert np.isnan(np.unwrap(wrapped)[-1])                  # numpy alone loses the rest of the series
    assert np.all(np.isnan(unwrap(np.full(3, np.nan))))


def test_a_reference_is_drawn_on_the_turn_nearest_the_actual():
    actual = np.radians([170.0, 185.0, 200.0, 560.0])        # unwrapped: past 180 deg, and two turns on
    reference = wrap_pi(np.radians([172.0, 182.0, 203.0, 555.0]))
    drawn = unwrap_beside(reference, actual)
    assert np.degrees(drawn) == pytest.approx([172.0, 182.0, 203.0, 555.0])
    assert np.isnan(unwrap_beside(np.array([np.nan]), np.array([1.0]))[0])


def _turning_recording(n: int = 400) -> Recording:
    """A recording of a vehicle turning at 10 deg/s from 100 deg through 180 deg, its yaw set-point 3 deg ahead;
    roll, pitch and depth held (the topics rov-gcs plot draws attitude.png from; docs/telemetry.md)."""
    t = np.arange(n) * 0.1
    yaw = np.radians(100.0 + 10.0 * t)
    arrays = {}
    for dof, sp, meas in (("roll", np.zeros(n), np.zeros(n)), ("pitch", np.zeros(n), np.zeros(n)),
                          ("yaw", wrap_pi(yaw + np.radians(3.0)), wrap_pi(yaw)), ("z", np.full(n, 5.0), np.full(n, 5.0))):
        arrays[f"control/{dof}.t"], arrays[f"control/{dof}.seq"] = t, np.arange(n)
        arrays[f"control/{dof}.setpoint"], arrays[f"control/{dof}.measurement"] = sp, meas
    return Recording(arrays, {})


def _biggest_step_deg(line) -> float:
    y = np.asarray(line.get_ydata(), dtype=float)
    return float(np.nanmax(np.abs(np.diff(y))))


def test_rov_gcs_plot_draws_the_yaw_through_180_deg_without_a_jump():
    rec = _turning_recording()
    assert np.max(np.abs(np.diff(np.degrees(rec["control/yaw"]["measurement"])))) > 300   # the data jumps
    fig = plot.fig_attitude(rec)
    yaw_axis = fig.axes[2]
    setpoint, estimate = yaw_axis.get_lines()[:2]
    assert _biggest_step_deg(estimate) < 1.5 and _biggest_step_deg(setpoint) < 1.5
    assert np.asarray(estimate.get_ydata())[-1] == pytest.approx(100.0 + 10.0 * 39.9)       # 499 deg
    gap = np.asarray(setpoint.get_ydata()) - np.asarray(estimate.get_ydata())
    assert gap == pytest.approx(np.full(len(gap), 3.0))       # the wrapped error, everywhere on the turn


def _tlog(path, yaw_deg: np.ndarray) -> None:
    """A tlog as pymavlink writes one (8-byte big-endian microseconds, then the frame): HEARTBEATs of an
    ArduSub vehicle and its ATTITUDE at 10 Hz with the given yaw."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    with open(path, "wb") as f:
        for i, yaw in enumerate(yaw_deg):
            ms = 100 * i
            frames = [mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, float(wrap_pi(math.radians(yaw))), 0, 0, 0)]
            if i % 10 == 0:
                frames.insert(0, mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_SUBMARINE,
                                                                   mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 19, 3, 3))
            for m in frames:
                f.write(struct.pack(">Q", 1_700_000_000_000_000 + ms * 1000) + m.pack(mav))


def test_rov_gcs_plot_of_a_tlog_draws_the_yaw_through_180_deg_without_a_jump(tmp_path):
    path = tmp_path / "turn.tlog"
    _tlog(path, 150.0 - 8.0 * np.arange(60))          # turning left from 150 deg through -180 / 180 to -322 deg
    log = tlog.read(path)
    assert np.max(np.abs(np.diff(np.degrees(log["attitude"][:, 3])))) > 300
    fig = tlog.fig_attitude(log)
    line = fig.axes[2].get_lines()[0]
    assert _biggest_step_deg(line) == pytest.approx(8.0, abs=1e-3)
    assert np.asarray(line.get_ydata())[-1] == pytest.approx(150.0 - 8.0 * 59, abs=1e-3)


def test_the_streaming_unwrapper_gives_what_unwrap_gives_on_the_whole_series():
    """rov-gcs view unwraps sample by sample (angles.Unwrapper): the same result as unwrap() on the whole series,
    nan kept, for random turns of either sign and several full turns."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        turn = np.cumsum(rng.uniform(-3.0, 3.0, 400))              # steps below pi (one answer): many turns
        wrapped = wrap_pi(turn)
        wrapped[rng.integers(0, len(wrapped), 10)] = np.nan
        stream = Unwrapper()
        got = np.array([stream(a) for a in wrapped])
        np.testing.assert_allclose(got, unwrap(wrapped), rtol=0, atol=1e-9)
        assert np.nanmax(np.abs(np.diff(got[np.isfinite(got)]))) < math.pi
