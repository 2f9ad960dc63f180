"""The ground station's front door: `Vehicle`, one connection to one ArduSub-compatible vehicle, on pymavlink.

    with Vehicle("udpin:127.0.0.1:14550") as v:
        v.set_mode("GUIDED"); v.arm(); v.goto(5, 0, 3); v.wait_position(5, 0, 3, tol=0.3, timeout=120)

Behaviour follows what ArduSub expects of a GCS (ArduSub 4.x GCS_Mavlink.cpp and the conventions QGroundControl, MAVProxy and MAVSDK rely on):
- We are system 255 (MAV_GCS_SYSID's default), component 190 (MAV_COMP_ID_MISSIONPLANNER), MAVLink 2.
- One background thread reads every message (the latest of each type is kept, and waiters get what they
  asked for); a second sends our HEARTBEAT. ArduSub counts FS_GCS_TIMEOUT in simulated time, so at
  --speedup 10 a 1 Hz heartbeat looks lost; by default ("auto") we beat at 2 Hz of the vehicle's clock,
  measured from time_boot_ms against our wall clock (at least 1 Hz, at most 50 Hz of wall time).
- Commands go as COMMAND_LONG and wait for their COMMAND_ACK; idempotent ones (arming, modes, rates) are
  resent every second until acknowledged (`confirmation` counting the resends) and the result says how many
  tries it took; a reboot or a mission start is sent once. A refusal raises Refused with the ACK result
  and the STATUSTEXT reason the vehicle sent with it. Targets without an ACK (SET_POSITION_TARGET_*) are
  confirmed by the vehicle's POSITION_TARGET_LOCAL_NED, or refused by its STATUSTEXT.
- Timeouts are wall-clock seconds (the script's clock), positions metres NED from home, angles radians
  in this API (the CLI takes degrees), depth metres down.

The protocols are parts of the vehicle, as MAVSDK's `system.param`, `system.mission`: `vehicle.param`
(params.py), `vehicle.mission` (missions.py), `vehicle.targets` (targets.py). The connection, its threads
and waits are connection.py. Here: the vehicle's state, arming, modes and waits for scripts, and the flat
names scripts and rov-gcs use (`param_get` is `param.get`, `mission_upload` is `mission.upload`, `goto` is
`targets.goto`, ...).
"""
from __future__ import annotations

import functools
import math
from pathlib import Path

from gcs_tools.client.connection import DEFAULT_URL, M, Connection
from gcs_tools.client.errors import BadInput, TimedOut
from gcs_tools.client.missions import Missions
from gcs_tools.client.params import Params
from gcs_tools.client.targets import Targets

# ArduSub custom_mode numbers (ArduSub/mode.h); pymavlink's table lacks 20 and 21.
MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "CIRCLE": 7, "SURFACE": 9,
         "POSHOLD": 16, "MANUAL": 19, "MOTOR_DETECT": 20, "SURFTRAK": 21}
MODE_NAMES = {v: k for k, v in MODES.items()}
ARM_FORCE = 2989                  # ArduPilot: COMPONENT_ARM_DISARM param2 that forces arming
DISARM_FORCE = 21196              # ... and that forces either
STATE_NAMES = {getattr(M, n): n[len("MAV_STATE_"):] for n in dir(M) if n.startswith("MAV_STATE_")
               and n != "MAV_STATE_ENUM_END"}


def mode_number(name: str | int) -> int:
    """ArduSub mode number from a name (any case) or number; BadInput naming the choices otherwise."""
    if isinstance(name, int) or str(name).isdigit():
        n = int(name)
        if n in MODE_NAMES:
            return n
    elif str(name).upper() in MODES:
        return MODES[str(name).upper()]
    raise BadInput(f"unknown mode {name!r} (one of {', '.join(MODES)})")


def _part(part: str, method):
    """A Vehicle method that calls `vehicle.<part>.<method>` (same signature and docstring)."""
    @functools.wraps(method)
    def call(self, *args, **kwargs):
        return method(getattr(self, part), *args, **kwargs)
    return call


class Vehicle(Connection):
    """A connection to one vehicle. Open with connect() or `with`; every wait has a timeout [s, wall].

    url: pymavlink connection string (udpin:HOST:PORT, udpout:..., tcp:..., a serial device).
    heartbeat_hz: our HEARTBEAT rate in wall Hz, or None for "auto" (2 Hz of the vehicle's clock).
    signing_key: path of a MAVLink 2 signing key file, or None. sysid: the vehicle to talk to (None: the
    first autopilot heard), target_component: its component (None: the first of that system heard). tlog: a
    path to record every received message as a .tlog, or None. beat: send our HEARTBEAT (False: listen only).
    Parts: `param` (Params), `mission` (Missions), `targets` (Targets).
    """

    def __init__(self, url: str = DEFAULT_URL, timeout: float = 10.0, heartbeat_hz: float | None = None,
                 signing_key: str | Path | None = None, sysid: int | None = None, tlog: str | Path | None = None,
                 target_component: int | None = None, beat: bool = True):
        super().__init__(url, timeout, heartbeat_hz, signing_key, sysid, tlog, target_component, beat)
        self.param = Params(self)
        self.mission = Missions(self)
        self.targets = Targets(self)

    # ----- state ------------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        hb = self.latest.get("HEARTBEAT")
        return bool(hb and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str:
        hb = self.latest.get("HEARTBEAT")
        return MODE_NAMES.get(hb.custom_mode, str(hb.custom_mode)) if hb else "UNKNOWN"

    def position(self) -> tuple[float, float, float]:
        """Estimated NED position [m] from LOCAL_POSITION_NED; TimedOut if the vehicle sends none."""
        self.wait_for(lambda s: "LOCAL_POSITION_NED" in s, what="LOCAL_POSITION_NED")
        p = self.latest["LOCAL_POSITION_NED"]
        return float(p.x), float(p.y), float(p.z)

    def status(self) -> dict:
        """The vehicle's headline state from its latest telemetry (SI units, angles in degrees)."""
        s = self.latest
        hb = s["HEARTBEAT"]
        out = {"sysid": self.target_system, "component": self.target_component, "mode": self.mode, "armed": self.armed,
               "system_status": STATE_NAMES.get(hb.system_status, str(hb.system_status))}
        if (a := s.get("ATTITUDE")) is not None:
            out["time_boot_s"] = a.time_boot_ms / 1000.0
            out["attitude_deg"] = [round(math.degrees(v), 2) for v in (a.roll, a.pitch, a.yaw)]
        if (p := s.get("LOCAL_POSITION_NED")) is not None:
            out["position_ned"] = [round(v, 3) for v in (p.x, p.y, p.z)]
            out["velocity_ned"] = [round(v, 3) for v in (p.vx, p.vy, p.vz)]
            out["depth"] = round(p.z, 3)
        if (b := s.get("SYS_STATUS")) is not None:
            out["battery_v"] = round(b.voltage_battery / 1000.0, 2)
            out["battery_a"] = round(b.current_battery / 100.0, 2) if b.current_battery >= 0 else None
            out["battery_remaining"] = b.battery_remaining if b.battery_remaining >= 0 else None
        if (m := s.get("MISSION_CURRENT")) is not None:
            out["mission_seq"] = m.seq
            out["mission_state"] = getattr(m, "mission_state", 0)
        if self.speedup is not None:
            out["speedup"] = round(self.speedup, 2)
        if self.statustexts:
            out["last_text"] = self.statustexts[-1][2]
        if others := self.others():
            out["others_heard"] = [list(o) for o in others]
        if self.session is not None:
            out["session_pid"] = self.session["pid"]
        return out

    # ----- arming and modes ----------------------------------------------------------------------------
    def arm(self, force: bool = False, timeout: float | None = None) -> dict:
        """Arm (COMPONENT_ARM_DISARM 1), then wait for the heartbeat to show it."""
        r = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, ARM_FORCE if force else 0, name="arm", timeout=timeout)
        self.wait_for(lambda s: self.armed, timeout, "the heartbeat to show armed")
        return r

    def disarm(self, force: bool = False, timeout: float | None = None) -> dict:
        r = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, DISARM_FORCE if force else 0, name="disarm",
                         timeout=timeout)
        self.wait_for(lambda s: not self.armed, timeout, "the heartbeat to show disarmed")
        return r

    def set_mode(self, name: str | int, timeout: float | None = None) -> dict:
        """DO_SET_MODE with CUSTOM_MODE_ENABLED (what pymavlink's set_mode sends), then wait for the heartbeat."""
        number = mode_number(name)
        r = self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number,
                         name=f"mode {MODE_NAMES[number]}", timeout=timeout)
        self.wait_for(lambda s: s["HEARTBEAT"].custom_mode == number, timeout, f"mode {MODE_NAMES[number]}")
        return dict(r, mode=MODE_NAMES[number])

    # ----- waits for scripts -----------------------------------------------------------------------------
    def _wait_value(self, kind: str, value_of, done, timeout: float | None, what: str):
        timeout = self._timeout(timeout)
        try:
            self.wait_for(lambda s: kind in s and done(value_of(s[kind])), timeout, what)
        except TimedOut:
            last = self.latest.get(kind)
            raise TimedOut(f"timed out after {timeout:g} s waiting for {what}"
                           + (f" (last: {_fmt(value_of(last))})" if last is not None else "")) from None
        return value_of(self.latest[kind])

    def wait_depth(self, depth: float, tol: float = 0.1, timeout: float | None = None) -> dict:
        """Wait until the estimated depth (LOCAL_POSITION_NED z) is within tol [m] of depth."""
        z = self._wait_value("LOCAL_POSITION_NED", lambda m: m.z, lambda z: abs(z - depth) <= tol, timeout,
                             f"depth {depth:g} +- {tol:g} m")
        return {"wait": "depth", "depth": z}

    def wait_position(self, north: float, east: float, down: float, tol: float = 0.5,
                      timeout: float | None = None) -> dict:
        """Wait until the estimated position is within tol [m] (3-D distance) of (north, east, down)."""
        goal = (north, east, down)
        p = self._wait_value("LOCAL_POSITION_NED", lambda m: (m.x, m.y, m.z),
                             lambda p: math.dist(p, goal) <= tol, timeout,
                             f"position {north:g} {east:g} {down:g} +- {tol:g} m")
        return {"wait": "position", "position_ned": list(p)}

    def wait_mode(self, name: str, timeout: float | None = None) -> dict:
        number = mode_number(name)
        self._wait_value("HEARTBEAT", lambda m: MODE_NAMES.get(m.custom_mode, m.custom_mode),
                         lambda mode: mode == MODE_NAMES[number], timeout, f"mode {MODE_NAMES[number]}")
        return {"wait": "mode", "mode": MODE_NAMES[number]}

    def wait_armed(self, armed: bool = True, timeout: float | None = None) -> dict:
        self._wait_value("HEARTBEAT", lambda m: bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED),
                         lambda a: a == armed, timeout, "armed" if armed else "disarmed")
        return {"wait": "armed" if armed else "disarmed"}

    def wait_ready(self, timeout: float | None = None) -> dict:
        """Wait until the vehicle has booted (HEARTBEAT system_status past BOOT: sensors and EKF aligned)."""
        self._wait_value("HEARTBEAT", lambda m: STATE_NAMES.get(m.system_status, str(m.system_status)),
                         lambda s: s not in ("UNINIT", "BOOT", "CALIBRATING"), timeout, "the vehicle to be ready")
        return {"wait": "ready", "system_status": STATE_NAMES.get(self.latest["HEARTBEAT"].system_status)}

    def wait_mission_complete(self, timeout: float | None = None) -> dict:
        """Wait until MISSION_CURRENT reports MISSION_STATE_COMPLETE (ArduPilot sends "Mission complete" then)."""
        self._wait_value("MISSION_CURRENT", lambda m: (m.seq, getattr(m, "mission_state", 0)),
                         lambda s: s[1] == M.MISSION_STATE_COMPLETE, timeout, "mission complete")
        return {"wait": "mission-complete"}

    def reboot(self, timeout: float | None = None) -> dict:
        """PREFLIGHT_REBOOT_SHUTDOWN 1 (disarmed only), then wait until the vehicle's clock restarts. Sent once:
        a resent reboot would reboot the vehicle again once it is up (ArduPilot ignores `confirmation`)."""
        timeout = self._timeout(timeout)
        before = self.latest["ATTITUDE"].time_boot_ms if "ATTITUDE" in self.latest else None
        self.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, name="reboot", timeout=timeout, retry=False)
        if before is not None:
            self.wait_for(lambda s: s["ATTITUDE"].time_boot_ms < before, timeout, "the vehicle to reboot")
        return {"command": "reboot"}

    # ----- the parts under their flat names ---------------------------------------------------------------
    goto = _part("targets", Targets.goto)
    set_depth = _part("targets", Targets.set_depth)
    attitude = _part("targets", Targets.attitude)
    drive = _part("targets", Targets.drive)
    mission_upload = _part("mission", Missions.upload)
    mission_download = _part("mission", Missions.download)
    mission_clear = _part("mission", Missions.clear)
    mission_start = _part("mission", Missions.start)
    home_item = _part("mission", Missions.home_item)
    helix = _part("mission", Missions.helix)
    param_get = _part("param", Params.get)
    param_set = _part("param", Params.set)
    param_fetch = _part("param", Params.fetch)
    param_show = _part("param", Params.show)
    param_save = _part("param", Params.save)
    param_load = _part("param", Params.load)
    param_diff = _part("param", Params.diff)
    param_reset = _part("param", Params.reset)


def _fmt(v) -> str:
    if isinstance(v, tuple):
        return ", ".join(_fmt(x) for x in v)
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def connect(url: str = DEFAULT_URL, **options) -> Vehicle:
    """Vehicle(url, **options).connect(): the API's one-liner."""
    return Vehicle(url, **options).connect()
