"""Real ground stations against the endpoint: MAVProxy 1.8.75 driven through stdin/stdout, and MAVSDK 4
(the native binding, no gRPC server), each on 127.0.0.1 ephemeral ports against a simulated vehicle
paced by rov-vehicle's own loop (tests/mavlink_fixtures.py).

What a user of each client sees is what is checked: MAVProxy's own words ("ARMED", "Received N
parameters", "Reached command #N") and files (`param save`), MAVSDK's telemetry getters and action
results, always confirmed against the vehicle itself. A client that cannot run here fails with the reason.
"""
from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

from tests.mavlink_fixtures import running_vehicle
from tests.mavproxy_process import MavProxy

pytestmark = pytest.mark.slow    # MAVProxy and MAVSDK (mavsdk_server) processes

HOME = (47.397742, 8.545594, 0.0)          # rov-vehicle's default home (lat deg, lon deg, alt m)


def _wait_until(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def _write_qgc_wpl(path: Path, origin, points_ned) -> list[tuple[float, float, float]]:
    """QGC WPL 110: item 0 home (absolute frame), then NAV_WAYPOINTs in GLOBAL_RELATIVE_ALT (alt = -depth)."""
    rows = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{origin.lat_deg:.8f}\t{origin.lon_deg:.8f}\t0.000000\t1"]
    geo = []
    for seq, ned in enumerate(points_ned, start=1):
        lat, lon, alt = origin.geo_from_ned(np.asarray(ned, float))
        geo.append((lat, lon, alt))
        rows.append(f"{seq}\t0\t3\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t{alt:.6f}\t1")
    path.write_text("\n".join(rows) + "\n")
    return geo


def test_mavproxy_names_ardusub_sets_modes_arms_handles_params_and_flies_a_wpl_mission(tmp_path):
    points = [(3.0, 0.0, 2.0), (3.0, 3.0, 2.0)]          # NED [m]: depth 2 m
    with running_vehicle(speedup=10.0, home=HOME) as rv:
        v = rv.vehicle
        mp = MavProxy(f"udpout:127.0.0.1:{rv.port()}", tmp_path)
        try:
            mp.expect(r"online system 1", timeout=20)
            # The vehicle counts the GCS-loss timeout in simulated time: 10 Hz wall = 1 Hz at 10x.
            mp.send("set heartbeat 10")
            mp.send("module load rovprobe")
            mp.expect(r"Loaded module rovprobe")
            mp.send("rovprobe")
            mp.expect(r"rovprobe vehicle_name=ArduSub vehicle_type=sub")
            assert not any("Failed to load module" in line or "fence breach" in line for line in mp.lines), mp.tail()

            mp.send("mode ALT_HOLD")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            _wait_until(lambda: v.mode == "ALT_HOLD", 5, "ALT_HOLD on the vehicle")
            mp.send("arm throttle")
            mp.expect(r"^ARMED|> ARMED|\bARMED$")
            assert v.armed

            # param fetch: MAVProxy tries MAVFTP first; the whole list must come, not a fallback's part.
            mp.send("param fetch")
            n = int(mp.expect(r"Received (\d+) parameters").group(1))
            assert n == len(v.params.names())
            mp.send("param set WPNAV_SPEED 75")
            _wait_until(lambda: v.params["WPNAV_SPEED"] == 75, 10, "WPNAV_SPEED = 75 on the vehicle")
            # `param save` writes MAVProxy's own copy, updated by the vehicle's PARAM_VALUE echo: wait for it there.
            for attempt in range(5):
                mp.send("param show WPNAV_SPEED")
                shown = mp.expect(r"\bWPNAV_SPEED\s+([-\d.]+)\s*$")     # after MAVProxy's prompt
                if float(shown.group(1)) == 75.0:
                    break
                time.sleep(0.5)
            assert float(shown.group(1)) == 75.0, mp.tail()
            saved = tmp_path / "saved.parm"
            mp.send(f"param save {saved}")
            assert int(mp.expect(r"Saved (\d+) parameters to " + re.escape(str(saved))).group(1)) == n
            text = saved.read_text()
            assert re.search(r"^WPNAV_SPEED\s+75\.000000$", text, re.M), text[:400]
            # Load the saved file back with one value edited: only that one changes on the vehicle.
            edited = tmp_path / "edited.parm"
            edited.write_text(re.sub(r"^WPNAV_SPEED\s+.*$", "WPNAV_SPEED 60", text, flags=re.M))
            mp.send(f"param load {edited}")
            changed = mp.expect(r"Loaded (\d+) parameters from " + re.escape(str(edited)) + r" \(changed (\d+)\)")
            assert changed.group(2) == "1", mp.tail()
            assert v.params["WPNAV_SPEED"] == 60

            wpl = tmp_path / "mission.txt"
            geo = _write_qgc_wpl(wpl, v.autopilot.origin, points)
            mp.send(f"wp load {wpl}")
            mp.expect(r"Sent all 3 waypoints|Loaded 3 waypoints in")
            _wait_until(lambda: len(v.mission) == 3, 5, "the 3 items stored on the vehicle")
            last = v.mission.items[2]                          # MISSION_ITEM_INT: degrees * 1e7
            assert last.x * 1e-7 == pytest.approx(geo[1][0], abs=1e-6)
            assert last.y * 1e-7 == pytest.approx(geo[1][1], abs=1e-6)

            mp.send("mode AUTO")
            mp.expect(r"DO_SET_MODE: ACCEPTED")
            mp.expect(r"Reached command #2", timeout=30)
            with rv.lock:
                eta = v.truth.eta
            assert math.hypot(eta[0] - points[1][0], eta[1] - points[1][1]) < 1.0, eta
            assert abs(eta[2] - points[1][2]) < 0.5, eta
            assert v.armed and v.mode == "AUTO"
        finally:
            mp.close()


def _mavsdk_ground_station(port: int):
    try:
        from mavsdk import ComponentType, Configuration, Mavsdk
    except ImportError as exc:
        pytest.fail(f"MAVSDK 4 is not importable here: {exc}")
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    cfg.system_id = 255            # MAV_GCS_SYSID: its heartbeats keep the GCS failsafe quiet
    sdk = Mavsdk(cfg)
    result = sdk.add_any_connection(f"udpout://127.0.0.1:{port}")
    assert int(result) == 0, f"MAVSDK add_any_connection: {result!r}"
    return sdk


def test_mavsdk_connects_fills_telemetry_and_arms_and_disarms():
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    # 1x: MAVSDK beats at 1 Hz of wall time, which the vehicle counts in simulated time.
    with running_vehicle(speedup=1.0, home=HOME, eta=[0, 0, 1.5, 0, 0, 0]) as rv:
        v = rv.vehicle
        sdk = _mavsdk_ground_station(rv.port())
        try:
            system = sdk.first_autopilot(10.0)
            assert system is not None, "MAVSDK found no autopilot in 10 s"
            tel, action = Telemetry(system), Action(system)
            with rv.lock:
                v.set_mode("ALT_HOLD")

            def populated():
                p, h = tel.position(), tel.home()
                return (math.isfinite(p.latitude_deg) and p.latitude_deg != 0.0
                        and math.isfinite(h.latitude_deg) and h.latitude_deg != 0.0
                        and math.isfinite(tel.battery().voltage_v) and tel.flight_mode() == FlightMode.ALTCTL
                        and tel.attitude_quaternion().timestamp_us > 0)
            _wait_until(populated, 15, "MAVSDK position, home, battery, flight mode and attitude")

            p, home, att, battery = tel.position(), tel.home(), tel.attitude_euler(), tel.battery()
            with rv.lock:
                est = v.estimate
                lat, lon, _ = v.autopilot.origin.geo_from_ned(est.position_ned)
                depth = float(est.position_ned[2])
                voltage = v.autopilot.battery.voltage_v
            assert p.latitude_deg == pytest.approx(lat, abs=2e-6) and p.longitude_deg == pytest.approx(lon, abs=2e-6)
            assert p.relative_altitude_m == pytest.approx(-depth, abs=0.3)            # depth is -altitude
            assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
            assert home.longitude_deg == pytest.approx(HOME[1], abs=1e-6)
            assert abs(att.roll_deg) < 5 and abs(att.pitch_deg) < 5 and att.timestamp_us > 0
            assert battery.voltage_v == pytest.approx(voltage, abs=0.1) and 0 < battery.remaining_percent <= 100
            assert tel.armed() is False
            _wait_until(lambda: tel.health().is_armable, 5, "MAVSDK is_armable (SYS_STATUS pre-arm check)")

            action.arm()                                   # raises ActionError unless ACCEPTED
            _wait_until(lambda: tel.armed() and v.armed, 5, "armed, seen by MAVSDK and the vehicle")
            # EXTENDED_SYS_STATE (its own, slower stream): an armed sub reads as "in air", i.e. in the water.
            _wait_until(tel.in_air, 5, "MAVSDK in_air while armed")
            action.disarm()
            _wait_until(lambda: not tel.armed() and not v.armed, 5, "disarmed, seen by MAVSDK and the vehicle")
        finally:
            sdk.destroy()
