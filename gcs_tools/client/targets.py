"""Targets for the vehicle to hold (`vehicle.targets`): GUIDED position and attitude, and the depth target
of ArduSub's depth-holding modes, sent as SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET.

These have no COMMAND_ACK: a position target is confirmed by the vehicle's POSITION_TARGET_LOCAL_NED, and
refused by its STATUSTEXT. Positions metres NED from home, angles radians, depth metres down.
"""
from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from gcs_tools.client.connection import MAX_HEARTBEAT_HZ, M
from gcs_tools.client.errors import BadInput, Refused, TimedOut

if TYPE_CHECKING:
    from gcs_tools.client.vehicle import Vehicle

_POS_ONLY = 0b0000_0001_1111_1000          # SET_POSITION_TARGET: use x, y, z (velocity, acceleration ignored)
_YAW_IGNORE, _YAW_RATE_IGNORE = 1 << 10, 1 << 11
_ATT_RATES_IGNORE = 0b0000_0111


class Targets:
    """goto, set_depth and attitude for one vehicle (each returns once the vehicle holds the target)."""

    def __init__(self, vehicle: "Vehicle"):
        self.vehicle = vehicle

    def _confirm_target(self, send, matches, what: str, refusal: str, timeout: float | None) -> None:
        """Send a target (re-sent every 0.5 s) until POSITION_TARGET_LOCAL_NED shows it, or the vehicle
        says `refusal ...` in a STATUSTEXT (Refused), or timeout (TimedOut)."""
        timeout = self.vehicle._timeout(timeout)
        deadline = time.monotonic() + timeout
        with self.vehicle._watch("POSITION_TARGET_LOCAL_NED", "STATUSTEXT") as w:
            while time.monotonic() < deadline:
                self.vehicle._send(send)
                got = w.get(lambda m: (m.get_type() == "STATUSTEXT" and m.text.startswith(refusal))
                            or (m.get_type() == "POSITION_TARGET_LOCAL_NED" and matches(m)),
                            min(0.5, max(0.0, deadline - time.monotonic())))
                if got is not None and got.get_type() == "STATUSTEXT":
                    raise Refused(f"{what} refused: {got.text.split(': ', 1)[-1]}")
                if got is not None:
                    return
        raise TimedOut(f"{what}: the vehicle did not confirm the target within {timeout:g} s")

    def goto(self, north: float, east: float, down: float, yaw: float | None = None,
             timeout: float | None = None, what: str = "goto") -> dict:
        """GUIDED position target [m NED from home], optional yaw [rad]; returns once the vehicle holds it
        as its target (use wait_position to wait for arrival). `what` names the action in a refusal."""
        target = [float(north), float(east), float(down)]
        if not all(math.isfinite(v) for v in target) or (yaw is not None and not math.isfinite(yaw)):
            raise BadInput(f"goto needs finite numbers, got {north}, {east}, {down}, yaw {yaw}")
        mask = _POS_ONLY | _YAW_RATE_IGNORE | (_YAW_IGNORE if yaw is None else 0)

        def send(mav):
            mav.set_position_target_local_ned_send(0, self.vehicle.target_system, self.vehicle.target_component,
                                                   M.MAV_FRAME_LOCAL_NED, mask, *target, 0, 0, 0, 0, 0, 0,
                                                   0.0 if yaw is None else float(yaw), 0)

        def matches(m):
            return all(abs(a - b) < 1e-3 * max(1.0, abs(b)) for a, b in zip((m.x, m.y, m.z), target))
        self._confirm_target(send, matches, what, "position target refused", timeout)
        return {"command": "goto", "target_ned": target, "yaw": yaw}

    def set_depth(self, depth: float, timeout: float | None = None) -> dict:
        """Depth target [m, down]. In GUIDED: a position target at the current target's north, east (the
        current position if none). Otherwise ArduSub's depth-hold target: SET_POSITION_TARGET_GLOBAL_INT
        with only z (alt = -depth), as Blue Robotics documents for ALT_HOLD."""
        depth = float(depth)
        if not math.isfinite(depth):
            raise BadInput(f"depth must be a finite number, got {depth!r}")
        if self.vehicle.mode not in ("GUIDED", "ALT_HOLD"):
            raise Refused(f"depth {depth:g} m refused: the vehicle is in {self.vehicle.mode}; a depth target is taken "
                          "in ALT_HOLD or GUIDED (rov-gcs mode ALT_HOLD first)")
        if self.vehicle.mode == "GUIDED":
            t = self.vehicle.latest.get("POSITION_TARGET_LOCAL_NED")
            north, east = (t.x, t.y) if t is not None and not t.type_mask & 0b11 else self.vehicle.position()[:2]
            r = self.goto(north, east, depth, timeout=timeout, what=f"depth {depth:g} m")
            return dict(r, command="depth", depth=depth)
        mask = 0b0000_1101_1111_1011 | _YAW_IGNORE | _YAW_RATE_IGNORE    # everything but z ignored

        def send(mav):
            mav.set_position_target_global_int_send(0, self.vehicle.target_system, self.vehicle.target_component,
                                                    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, 0, 0, -depth,
                                                    0, 0, 0, 0, 0, 0, 0, 0)
        self._confirm_target(send, lambda m: abs(m.z - depth) < 1e-3 * max(1.0, depth), f"depth {depth:g} m",
                             "position target refused", timeout)
        return {"command": "depth", "depth": depth}

    def attitude(self, roll: float, pitch: float, yaw: float, thrust: float = 0.5, duration: float = 3.0,
                 timeout: float | None = None) -> dict:
        """GUIDED attitude target [rad], thrust in [0, 1] (0.5 holds depth), streamed for `duration`
        seconds of the vehicle's clock (ArduSub drops an attitude target after 1 s without a new one).
        Returns the attitude reached [rad]."""
        angles = [float(roll), float(pitch), float(yaw)]
        if not all(math.isfinite(v) for v in angles) or not 0.0 <= thrust <= 1.0:
            raise BadInput("attitude needs finite angles and thrust in [0, 1]")
        if not (math.isfinite(duration) and duration > 0):
            raise BadInput(f"duration must be > 0 s, got {duration!r}")
        cr, sr = math.cos(angles[0] / 2), math.sin(angles[0] / 2)
        cp, sp = math.cos(angles[1] / 2), math.sin(angles[1] / 2)
        cy, sy = math.cos(angles[2] / 2), math.sin(angles[2] / 2)
        q = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,     # zyx Euler -> [w, x, y, z]
             cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
        self.vehicle.wait_for(lambda s: "ATTITUDE" in s, timeout, "ATTITUDE")
        t_end = self.vehicle.latest["ATTITUDE"].time_boot_ms / 1000.0 + duration
        wall_limit = time.monotonic() + self.vehicle._timeout(timeout) + duration * 2.0
        with self.vehicle._watch("STATUSTEXT", "ATTITUDE") as w:
            while self.vehicle.latest["ATTITUDE"].time_boot_ms / 1000.0 < t_end:
                if time.monotonic() > wall_limit:
                    raise TimedOut("attitude: the vehicle clock did not advance")
                self.vehicle._send(lambda mav: mav.set_attitude_target_send(
                    0, self.vehicle.target_system, self.vehicle.target_component, _ATT_RATES_IGNORE, q,
                    0, 0, 0, thrust))
                got = w.get(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("attitude target refused"),
                            self.stream_period())
                if got is not None:
                    raise Refused(f"attitude refused: {got.text.split(': ', 1)[-1]}")
        a = self.vehicle.latest["ATTITUDE"]
        return {"command": "attitude", "target": angles, "reached": [a.roll, a.pitch, a.yaw]}

    def drive(self, forward: float = 0.0, lateral: float = 0.0, down: float = 0.0, yaw: float = 0.0,
              duration: float = 3.0, timeout: float | None = None) -> dict:
        """Joystick-style driving: MANUAL_CONTROL with stick positions in [-1, 1] (forward +ahead, lateral
        +starboard, down +descends, yaw +clockwise), streamed for `duration` seconds of the vehicle's clock,
        then centred sticks (so the vehicle does not keep the last stick). What the sticks do depends on the
        mode, as in ArduSub: MANUAL passes them to the thrusters, ALT_HOLD holds depth unless `down` is
        moved, STABILIZE holds attitude. Returns the position and heading reached."""
        v = self.vehicle
        sticks = [float(s) for s in (forward, lateral, down, yaw)]
        if not all(math.isfinite(s) and -1.0 <= s <= 1.0 for s in sticks):
            raise BadInput(f"drive sticks must be in -1..1, got {sticks}")
        if not (math.isfinite(duration) and duration > 0):
            raise BadInput(f"duration must be > 0 s, got {duration!r}")
        v.wait_for(lambda s: "ATTITUDE" in s, timeout, "ATTITUDE")
        t_end = v.latest["ATTITUDE"].time_boot_ms / 1000.0 + duration
        wall_limit = time.monotonic() + v._timeout(timeout) + duration * 2.0
        try:
            with v._watch("STATUSTEXT") as w:
                while v.latest["ATTITUDE"].time_boot_ms / 1000.0 < t_end:
                    if time.monotonic() > wall_limit:
                        raise TimedOut("drive: the vehicle clock did not advance")
                    self.send_sticks(*sticks)
                    got = w.get(lambda m: m.text.startswith("MANUAL_CONTROL refused"), self.stream_period())
                    if got is not None:
                        raise Refused(f"drive refused: {got.text.split(': ', 1)[-1]}")
        finally:
            self.centre_sticks()
        a = v.latest["ATTITUDE"]
        out = {"command": "drive", "sticks": {"forward": sticks[0], "lateral": sticks[1], "down": sticks[2],
                                              "yaw": sticks[3]}, "duration_s": duration,
               "yaw_deg": round(math.degrees(a.yaw), 2)}
        if (p := v.latest.get("LOCAL_POSITION_NED")) is not None:
            out["position_ned"] = [round(v, 3) for v in (p.x, p.y, p.z)]
        return out

    def send_sticks(self, forward: float, lateral: float, down: float, yaw: float) -> None:
        """One MANUAL_CONTROL with stick positions in [-1, 1] (forward +ahead, lateral +starboard, down
        +descends, yaw +clockwise): x, y, r in -1000..1000, z in 0..1000 with 500 centred and 1000 full up
        (ArduSub's convention)."""
        x, y, z, r = (round(1000 * forward), round(1000 * lateral), round(500 - 500 * down), round(1000 * yaw))
        v = self.vehicle
        v._send(lambda mav: mav.manual_control_send(v.target_system, x, y, z, r, 0))

    def centre_sticks(self) -> None:
        """Centred sticks, three times (a lost one would leave the last stick held until FS_PILOT_TIMEOUT)."""
        for _ in range(3):
            self.send_sticks(0.0, 0.0, 0.0, 0.0)

    def stream_period(self, minimum_hz: float = 5.0) -> float:
        """Wall seconds between streamed targets: 5 per second of the vehicle's clock, at least minimum_hz
        of wall time, at most 50 Hz."""
        speedup = self.vehicle.speedup or 1.0
        return 1.0 / min(max(5.0 * speedup, minimum_hz), MAX_HEARTBEAT_HZ)

