"""The lab's experiments flown on any MAVLink vehicle (ours or a real ArduSub on our plant), scored on the truth.

A remote run talks to the vehicle only through public interfaces: MAVLink (gcs_tools.client.Vehicle) for
modes, arming and targets, and the plant's Zenoh truth topic (rov/<sysid>/truth, docs/telemetry.md) for the
score, never the vehicle's own estimate. Both `rov-vehicle` (our autopilot) and `rov-vehicle
--ardupilot-json` (ArduSub's) publish that topic, so the same run scores either autopilot on the same water.

Time is the vehicle's clock (ATTITUDE.time_boot_ms), which for SITL is the plant's simulated time: targets
are re-sent on it (ArduSub's position controller clamps a depth error, so an ALT_HOLD depth target is
streamed at TARGET_HZ), and runs last a number of simulated seconds at any --speedup.
"""
from __future__ import annotations

import bisect
import math
import threading
import time

import numpy as np

from gcs_tools import telemetry
from gcs_tools.client import Vehicle

TARGET_HZ = 2.0             # re-send rate of streamed targets, per simulated second
RESET_BACK_S = 1.0          # truth time going back by more than this is a reset of the plant
M = None                    # pymavlink's dialect, bound on first use (gcs_tools.client loads it)


class TruthSeries:
    """The plant's true state as a time series: t [s] and [eta (6), nu (6), current_ned (3)] rows (NED m, rad,
    body FRD m/s, rad/s; current NED m/s). Thread-safe: the Zenoh feed appends from its own thread."""

    def __init__(self):
        self._lock = threading.Lock()
        self.t: list[float] = []
        self.rows: list[np.ndarray] = []

    def append(self, t: float, row: np.ndarray) -> None:
        with self._lock:
            if self.t and t <= self.t[-1]:
                if t > self.t[-1] - RESET_BACK_S:            # a late or repeated frame: keep the series in order
                    return
                self.t.clear()                               # the plant was reset (ArduPilot restarted): start over
                self.rows.clear()
            self.t.append(t)
            self.rows.append(row)

    def latest(self) -> tuple[float, np.ndarray] | None:
        with self._lock:
            return (self.t[-1], self.rows[-1]) if self.t else None

    def at(self, t: float) -> np.ndarray | None:
        """The state at time t [s], linearly between the two frames around it (angles unwrapped between
        them); None outside the recorded span."""
        with self._lock:
            i = bisect.bisect_left(self.t, t)
            if i == 0 or i >= len(self.t):
                return self.rows[i].copy() if i < len(self.t) and self.t[i] == t else None
            t0, t1, a, b = self.t[i - 1], self.t[i], self.rows[i - 1], self.rows[i]
        w = (t - t0) / (t1 - t0)
        d = b - a
        d[3:6] = (d[3:6] + math.pi) % (2 * math.pi) - math.pi
        return a + w * d

    def since(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Times and rows recorded at or after t."""
        with self._lock:
            i = bisect.bisect_left(self.t, t)
            return np.array(self.t[i:]), np.array(self.rows[i:]).reshape(-1, 15)


class TruthFeed(TruthSeries):
    """The truth from the plant's Zenoh telemetry (rov/<sysid>/truth at endpoint)."""

    def __init__(self, endpoint: str, sysid: int = 1):
        super().__init__()
        self._sub = telemetry.subscribe(sysid, endpoint, self._on, topics="truth")

    def _on(self, m) -> None:
        f = m.fields
        self.append(m.time_s, np.concatenate([f["eta"], f["nu"], f["current_ned"]]))

    def close(self) -> None:
        self._sub.close()


class RemoteVehicle:
    """A MAVLink vehicle with the truth of the plant under it. url: its MAVLink link; zenoh: the plant's
    Zenoh endpoint; sysid: the plant's telemetry sysid. timeout: wall seconds for each wait."""

    def __init__(self, url: str, zenoh: str, sysid: int = 1, timeout: float = 60.0):
        global M
        self.link = Vehicle(url, timeout=timeout).connect()
        from gcs_tools.client import M as dialect
        M = dialect
        try:
            self.truth = TruthFeed(zenoh, sysid)
        except Exception:
            self.link.close()
            raise
        self.timeout = timeout

    def close(self) -> None:
        self.truth.close()
        self.link.close()

    def __enter__(self) -> "RemoteVehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----- time ------------------------------------------------------------------------------------------
    def time_s(self) -> float:
        """The vehicle's clock [s] (ATTITUDE.time_boot_ms)."""
        self.link.wait_for(lambda s: "ATTITUDE" in s, self.timeout, "ATTITUDE")
        return self.link.latest["ATTITUDE"].time_boot_ms / 1000.0

    def run_for(self, seconds: float, every=None, rate_hz: float = TARGET_HZ) -> None:
        """Let `seconds` of the vehicle's clock pass, calling every() at rate_hz of it (target streams)."""
        start = self.time_s()
        next_call, wall_limit = start, time.monotonic() + self.timeout + seconds * 2.0
        while (now := self.time_s()) < start + seconds:
            if time.monotonic() > wall_limit:
                raise TimeoutError(f"the vehicle's clock stalled at {now:.1f} s")
            if every is not None and now >= next_call:
                every()
                next_call = now + 1.0 / rate_hz
            time.sleep(0.002)

    def wait_until(self, condition, seconds: float, every=None, what: str = "condition") -> float:
        """Run (as run_for) until condition() or `seconds` of vehicle time; returns the time it took."""
        start = self.time_s()
        next_call, wall_limit = start, time.monotonic() + self.timeout + seconds * 2.0
        while not condition():
            now = self.time_s()
            if now > start + seconds or time.monotonic() > wall_limit:
                raise TimeoutError(f"{what} not reached within {seconds:g} s of vehicle time")
            if every is not None and now >= next_call:
                every()
                next_call = now + 1.0 / TARGET_HZ
            time.sleep(0.002)
        return self.time_s() - start

    # ----- state --------------------------------------------------------------------------------------------
    def estimate(self) -> dict:
        """The vehicle's own estimate: LOCAL_POSITION_NED (m) and ATTITUDE (rad) at their times [s]."""
        s = self.link.latest
        p, a = s.get("LOCAL_POSITION_NED"), s.get("ATTITUDE")
        return {"position_t": p.time_boot_ms / 1000.0 if p else None,
                "position": (p.x, p.y, p.z) if p else None,
                "attitude_t": a.time_boot_ms / 1000.0 if a else None,
                "attitude": (a.roll, a.pitch, a.yaw) if a else None}

    def wait_ready(self, seconds: float = 120.0) -> None:
        """Wait until the vehicle would arm (SYS_STATUS: the PREARM_CHECK bit healthy, as MAVSDK's is_armable
        reads it, where the vehicle reports that bit) and its EKF has an absolute position (LOCAL_POSITION_NED
        flows; ArduSub: ~42 s after boot)."""
        def ready() -> bool:
            s = self.link.latest
            if "LOCAL_POSITION_NED" not in s or "SYS_STATUS" not in s:
                return False
            status, bit = s["SYS_STATUS"], M.MAV_SYS_STATUS_PREARM_CHECK
            return not status.onboard_control_sensors_present & bit or bool(status.onboard_control_sensors_health & bit)
        self.wait_until(ready, seconds, what="the vehicle ready to arm with an EKF position")

    def truth_at(self, t: float) -> np.ndarray | None:
        """The true state at the vehicle's time t [s], waiting (wall timeout) for the truth to get there;
        None when the truth starts after t (it was subscribed later: ask again with a newer time)."""
        deadline = time.monotonic() + self.timeout
        while (row := self.truth.at(t)) is None:
            if self.truth.t and self.truth.t[0] > t:
                return None
            if time.monotonic() > deadline:
                span = (f"{self.truth.t[0]:.3f}..{self.truth.t[-1]:.3f} s" if self.truth.t else "nothing")
                raise TimeoutError(f"no truth around t = {t:.3f} s, the truth holds {span} (is the plant's Zenoh "
                                   f"telemetry on?)")
            time.sleep(0.002)
        return row

    def estimate_and_truth(self) -> tuple[dict, np.ndarray, np.ndarray]:
        """The vehicle's estimate (estimate()) with the truth at its position's and its attitude's times."""
        deadline = time.monotonic() + self.timeout
        while True:
            e = self.estimate()
            at_p, at_a = self.truth_at(e["position_t"]), self.truth_at(e["attitude_t"])
            if at_p is not None and at_a is not None:
                return e, at_p, at_a
            if time.monotonic() > deadline:
                raise TimeoutError("the vehicle's estimate never fell inside the truth's time span")
            time.sleep(0.01)

    def depth_offset(self) -> float:
        """True depth minus the vehicle's depth [m]: where its barometer was zeroed (ArduSub zeroes it
        where the vehicle floats at boot); 0 for a vehicle that knows its true depth."""
        e, at_p, _ = self.estimate_and_truth()
        return float(at_p[2] - e["position"][2])

    # ----- commands (each waits for the vehicle to confirm) ----------------------------------------------
    def set_mode(self, name: str) -> None:
        self.link.set_mode(name)

    def arm(self) -> None:
        self.link.arm()

    def global_position(self) -> tuple[float, float, float]:
        """The vehicle's estimated (lat deg, lon deg) and the time [s] of that estimate (GLOBAL_POSITION_INT)."""
        self.link.wait_for(lambda s: "GLOBAL_POSITION_INT" in s, what="GLOBAL_POSITION_INT")
        g = self.link.latest["GLOBAL_POSITION_INT"]
        return g.lat / 1e7, g.lon / 1e7, g.time_boot_ms / 1000.0

    def home_item(self):
        return self.link.home_item()

    def upload_mission(self, items) -> None:
        self.link.mission_upload(items)

    def wait_mission_complete(self, seconds: float) -> None:
        """Until the mission completes, at most `seconds` of vehicle time (counted on the wall clock here, which
        runs no faster than the vehicle at --speedup >= 1)."""
        self.link.wait_mission_complete(timeout=self.timeout + seconds)

    def autopilot_id(self) -> dict:
        hb = self.link.latest["HEARTBEAT"]
        return {"mav_autopilot": int(hb.autopilot), "mav_type": int(hb.type)}

    # ----- targets ----------------------------------------------------------------------------------------
    def send_depth_target(self, depth: float) -> None:
        """ALT_HOLD's depth target [m down, the vehicle's depth frame], once, without waiting for a
        confirmation (stream it with run_for's every=)."""
        link = self.link
        mask = 0b0000_1101_1111_1011 | (1 << 10) | (1 << 11)          # only z
        link._send(lambda mav: mav.set_position_target_global_int_send(
            0, link.target_system, link.target_component, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, 0, 0,
            -float(depth), 0, 0, 0, 0, 0, 0, 0, 0))

    def send_position_target(self, north: float, east: float, down: float, yaw: float | None = None) -> None:
        """GUIDED position target [m NED from the EKF origin], yaw [rad] or None, once, unconfirmed."""
        link = self.link
        mask = 0b0000_0001_1111_1000 | (1 << 11) | ((1 << 10) if yaw is None else 0)   # x, y, z (and yaw)
        link._send(lambda mav: mav.set_position_target_local_ned_send(
            0, link.target_system, link.target_component, M.MAV_FRAME_LOCAL_NED, mask, float(north), float(east),
            float(down), 0, 0, 0, 0, 0, 0, 0.0 if yaw is None else float(yaw), 0))
