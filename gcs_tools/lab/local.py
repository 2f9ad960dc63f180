"""The connected flights flown in-process: `rov-lab step|helix --in-process`, the like-for-like reference of a
`--connect` run against our own rov-vehicle.

LocalVehicle offers RemoteVehicle's interface (gcs_tools/lab/remote.py: the vehicle's clock, waits, its
estimate, modes, arming, the mission, targets, and the truth series) on a SimulatedVehicle built as
`rov-vehicle` builds one from the same options (vehicle, --seed, --current, --depth, --seafloor, --home,
--params; a wiped store), so gcs_tools/lab/connected.py flies the very same experiment, command for command;
only the link is missing. Each command is what rov-vehicle's MAVLink endpoint calls for the message the
connected run sends (ALT_HOLD's depth target, a GUIDED position with yaw, the uploaded mission read by the
endpoint's own item_from_message). The truth is recorded at each control tick on the vehicle's clock, as
rov-vehicle publishes rov/<sysid>/truth.

What differs from a connected run of the same seed: when each command lands on the simulated clock (a
connected client acts on the latest ATTITUDE it has read, and its message reaches the vehicle a wall-clock
latency later, i.e. that latency times --speedup of simulated time), and MAVLink's float32 fields.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_tools.client import M
from gcs_tools.lab.remote import TARGET_HZ, RemoteVehicle, TruthSeries
from gcs_tools.waypoints import Waypoint, renumbered
from sim.sitl import SimulatedVehicle
from sim.sitl.lab import mission_from_wire

# rov-vehicle's defaults for the world options (sim/sitl/main.py): LocalVehicle's, so an in-process run
# given the same options as the rov-vehicle flies the same water
HOME = (47.397742, 8.545594)
SEAFLOOR_M = 50.0


class LocalVehicle:
    """RemoteVehicle's interface on an in-process SimulatedVehicle (module docstring). depth: the start depth
    [m] (rov-vehicle --depth); seafloor [m] (0: none); home (lat, lon) [deg]; params: a .parm file.
    start_time [s]: wait_ready idles (disarmed, drifting) until the vehicle's clock reads it, as the vehicle of
    a connected run did until its client began (that run's offsets.start_time_s)."""

    timeout = math.inf              # RemoteVehicle's wall-clock bound: nothing here waits on a wall clock

    def __init__(self, vehicle: str = "bluerov2_heavy", seed: int = 0, current=(0.0, 0.0, 0.0), params=None,
                 depth: float = 0.0, seafloor: float = SEAFLOOR_M, home=HOME, start_time: float = 0.0):
        self.start_time = float(start_time)
        self.v = SimulatedVehicle(vehicle=vehicle, seed=seed, current=tuple(current), params=params,
                                  eta=[0.0, 0.0, depth, 0.0, 0.0, 0.0], home=(home[0], home[1], 0.0),
                                  seafloor_depth=seafloor if seafloor > 0 else None)
        self.truth = TruthSeries()
        self.v.control_hooks.append(self._record)       # where rov-vehicle publishes its truth (sim/sitl/telemetry.py)

    def _record(self, v: SimulatedVehicle) -> None:
        s = v.truth
        self.truth.append(v.time_s, np.concatenate([s.eta, s.nu, s.current_ned]))

    def close(self) -> None:
        self.v.params.close()

    def __enter__(self) -> "LocalVehicle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ----- time --------------------------------------------------------------------------------------------
    def time_s(self) -> float:
        return self.v.time_s

    def run_for(self, seconds: float, every=None, rate_hz: float = TARGET_HZ) -> None:
        """RemoteVehicle.run_for: `seconds` of the vehicle's clock, every() at rate_hz of it."""
        end = self.v.time_s + seconds
        next_call = self.v.time_s
        while (now := self.v.time_s) < end - 1e-9:
            if every is not None and now >= next_call - 1e-9:
                every()
                next_call = now + 1.0 / rate_hz
            self.v.run((min(end, next_call) if every is not None else end) - now)

    def wait_until(self, condition, seconds: float, every=None, what: str = "condition") -> float:
        """RemoteVehicle.wait_until: condition() is looked at after each control tick."""
        start = self.v.time_s
        next_call = start
        while not condition():
            now = self.v.time_s
            if now > start + seconds:
                raise TimeoutError(f"{what} not reached within {seconds:g} s of vehicle time")
            if every is not None and now >= next_call - 1e-9:
                every()
                next_call = now + 1.0 / TARGET_HZ
            stop = min(next_call, start + seconds) if every is not None else start + seconds
            self.v.run(max(stop - now, self.v.dt), until=lambda veh: condition())
        return self.v.time_s - start

    # ----- state -------------------------------------------------------------------------------------------
    def estimate(self) -> dict:
        """The autopilot's estimate now, as LOCAL_POSITION_NED and ATTITUDE carry it."""
        e, t = self.v.estimate, self.v.time_s
        return {"position_t": t, "position": tuple(e.position_ned.tolist()),
                "attitude_t": t, "attitude": tuple(e.euler.tolist())}

    def wait_ready(self, seconds: float = 120.0) -> None:
        """RemoteVehicle.wait_ready: the pre-arm checks pass (SYS_STATUS's PREARM_CHECK bit), a finite position."""
        self.wait_until(lambda: not self.v.autopilot.prearm_failure()
                        and bool(np.all(np.isfinite(self.v.estimate.position_ned))), seconds,
                        what="the vehicle ready to arm with an EKF position")
        if self.v.time_s < self.start_time:
            self.v.run(self.start_time - self.v.time_s)

    def truth_at(self, t: float) -> np.ndarray | None:
        """The true state at the vehicle's time t [s] (the last recorded tick's for t after it)."""
        row = self.truth.at(t)
        return self.truth.latest()[1] if row is None and self.truth.t and t >= self.truth.t[-1] else row

    def estimate_and_truth(self) -> tuple[dict, np.ndarray, np.ndarray]:
        """The estimate with the truth of the same control tick (both at the vehicle's time now)."""
        if not self.truth.t:
            self.v.run(self.v.dt)    # the first control tick records the first truth
        row = self.truth.latest()[1]
        return self.estimate(), row, row

    depth_offset = RemoteVehicle.depth_offset      # the same measurement on either

    # ----- commands ----------------------------------------------------------------------------------------
    @staticmethod
    def _check(result, what: str) -> None:
        if not result.ok:
            raise RuntimeError(f"{what} refused: {result.reason}")

    def set_mode(self, name: str) -> None:
        self._check(self.v.set_mode(name), f"mode {name}")

    def arm(self) -> None:
        self._check(self.v.arm(), "arm")

    def global_position(self) -> tuple[float, float, float]:
        """GLOBAL_POSITION_INT's (lat, lon) [deg] now (the estimate through the autopilot's origin) and its time."""
        lat, lon, _ = self.v.autopilot.origin.int_from_ned(self.v.estimate.position_ned)
        return lat / 1e7, lon / 1e7, self.v.time_s

    def home_item(self) -> Waypoint:
        lat, lon, alt = self.v.autopilot.home
        return Waypoint(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=lat, y=lon, z=alt)

    def upload_mission(self, items) -> None:
        """The items as MISSION_ITEM_INT would carry them, stored as the endpoint stores an upload."""
        self.v.mission.set_items(mission_from_wire([w.to_message_fields() for w in renumbered(items)]))

    def wait_mission_complete(self, seconds: float) -> None:
        if not self.v.run(seconds, until=lambda veh: veh.autopilot.runner.complete):
            raise TimeoutError(f"the mission did not complete within {seconds:g} s of vehicle time")

    def autopilot_id(self) -> dict:
        return {"in_process": "SimulatedVehicle"}

    # ----- targets (what the endpoint calls for RemoteVehicle's messages; gcs_tools/lab/remote.py) ------------
    def send_depth_target(self, depth: float) -> None:
        self._check(self.v.autopilot.set_depth_target(float(depth)), "depth target")

    def send_position_target(self, north: float, east: float, down: float, yaw: float | None = None) -> None:
        self._check(self.v.set_target(position=(float(north), float(east), float(down)), yaw=yaw), "position target")
