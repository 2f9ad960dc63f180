"""The vehicle code: composes estimator, modes, missions, controller, allocation and failsafes.

Like ArduSub's Sub class, this file only wires the libraries together and owns the vehicle-level state
(armed, mode, targets, events). Inputs are HAL messages (autopilot/hal.py), outputs a ThrusterCommand
per control tick; it never sees the true state of the world.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import islice

import numpy as np

from autopilot import hal
from autopilot.control.allocation import Allocator
from autopilot.control.controller import Controller
from autopilot.control.setpoint import Setpoint
from autopilot.depth_limits import FLOOR_READING_MAX_AGE_S, DepthLimits
from autopilot.estimator import Estimator
from autopilot.failsafe import Action, Failsafes, Inputs
from autopilot.geo import GeoOrigin
from autopilot.mission import Mission, MissionRunner
from autopilot.mission.storage import MissionStore
from autopilot.modes import MODE_CLASSES, GuidedTargets, ModeContext, mode_class
from autopilot.rotations import euler_from_quat
from autopilot.modes.base import wrap_pi
from autopilot.modes.surface import Surface

# MAV_STATE numbers (common.xml)
MAV_STATE_BOOT, MAV_STATE_STANDBY, MAV_STATE_ACTIVE, MAV_STATE_CRITICAL = 1, 3, 4, 5
MAX_GUIDED_SPEED = 5.0      # m/s: faster velocity targets are refused, not clamped
MAX_TARGET_DISTANCE = 1e6   # m from the origin
EVENT_BACKLOG = 512


@dataclass(frozen=True, slots=True)
class Result:
    """Outcome of a command: ok, and why not (the text for COMMAND_ACK's STATUSTEXT)."""
    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


class Autopilot:
    """ArduSub-like autopilot on HAL messages.

    params: an autopilot.params.Params. home: (lat deg, lon deg, alt m) of the local NED origin.
    gcs_clock: the clock [s] the GCS-loss failsafe measures silence on; None (the default) for the
      autopilot's own time, as ArduSub (AP_HAL::millis). A SITL paced against wall time gives wall time
      (time.monotonic): a ground station beats in wall seconds, so FS_GCS_TIMEOUT means wall seconds at
      any --speedup (see gcs_silence).
    """

    def __init__(self, params, home: tuple[float, float, float] = (0.0, 0.0, 0.0), gcs_clock=None) -> None:
        self.params = params
        self.gcs_clock = gcs_clock
        self.origin = GeoOrigin(*home)
        self.home = tuple(home)              # HOME_POSITION (lat, lon, alt); DO_SET_HOME may move it
        self.estimator = Estimator(params)
        self.allocator = Allocator(params)
        self.controller = Controller(params, self.allocator)
        store = getattr(params, "store", None)
        self.t = 0.0
        self.last_samples: dict[str, hal.SensorSample] = {}   # latest of each kind (RAW_IMU, SCALED_PRESSURE2)
        self.limits = DepthLimits(params, self.seafloor_depth)    # the stored mission loads under its checks
        # the mission lives beside the parameters (ArduPilot keeps both in its storage): kept across reboots
        self.mission = Mission(self.origin, MissionStore(store.directory) if store is not None else None,
                               depth_check=self.limits.deep_reason)
        self.runner = MissionRunner(self.mission, params, self.origin)
        self.failsafes = Failsafes(params)
        self.guided = GuidedTargets()
        self._modes = {cls.number: cls() for cls in MODE_CLASSES}
        self.mode = self._modes[19]          # ArduSub boots in MANUAL
        self.armed = False
        self.booted = False
        self._last_update_t = math.nan
        self.pilot = hal.PilotInput(t=-math.inf)
        self._centred = self.pilot               # the centred sticks that stand in for stale ones
        self.last_gcs_t = -math.inf
        self._last_gcs_clock = -math.inf         # the same instant on gcs_clock
        self.battery = hal.BatterySample(t=-math.inf, voltage_v=math.nan, current_a=0.0, consumed_ah=0.0)
        self.leak = False
        self.yaw_override: tuple[float, float] | None = None
        n = self.allocator.n_thrusters
        self.last_command = hal.ThrusterCommand(t=0.0, u=np.zeros(n), armed=False)
        self.last_setpoint = Setpoint()
        self.tau = np.zeros(6)
        self._events: deque[tuple[int, hal.Event]] = deque(maxlen=EVENT_BACKLOG)
        self._event_count = 0
        self._drain_cursor = 0
        # One ModeContext and one failsafe Inputs serve every control tick, refreshed in place: building them
        # afresh cost ~2 us a tick (dataclass __init__ with 8 and 13 fields). Neither is kept past its tick.
        self._tick_ctx = ModeContext(t=0.0, dt=0.0, estimate=None, pilot=self.pilot, params=params,
                                     guided=self.guided, mission=self.runner, limits=self.limits)
        self._fs_inputs = Inputs(t=0.0, armed=False, mode_needs_depth=False, mode_needs_position=False,
                                 gcs_seen=False, gcs_silent_s=math.inf, last_pilot_t=-math.inf, last_pressure_t=0.0,
                                 ekf_healthy=False, horiz_pos_ok=False, depth_ok=False, leak=False,
                                 battery_v=math.nan, battery_used_mah=0.0)
        for message in (store.messages if store is not None else ()):
            self.event(message, severity=4, kind="params")     # e.g. a corrupt store moved aside
        for message in (self.mission.store.messages if self.mission.store is not None else ()):
            self.event(message, severity=4, kind="mission")

    # ----- inputs -------------------------------------------------------------------------------
    def handle_sample(self, sample: hal.SensorSample) -> None:
        """Take one sensor sample (any HAL sample type) as it arrives."""
        self.last_samples[type(sample).__name__] = sample
        if isinstance(sample, hal.BatterySample):
            self.battery = sample
        elif isinstance(sample, hal.LeakSample):
            self.leak = sample.leak
        else:
            self.estimator.handle(sample)

    def set_pilot_input(self, pilot: hal.PilotInput) -> Result:
        """Joystick axes in [-1, 1] (MANUAL_CONTROL); refused if any axis is not finite or out of range."""
        axes = (pilot.x, pilot.y, pilot.z, pilot.r)
        if not all(math.isfinite(a) and -1.0 <= a <= 1.0 for a in axes):
            return Result(False, "pilot input out of range")
        self.pilot = pilot
        return Result(True)

    def gcs_heartbeat(self, t: float) -> None:
        """A heartbeat from the GCS (sysid MAV_GCS_SYSID): resets the GCS-loss failsafe timer."""
        self.last_gcs_t = t
        self._last_gcs_clock = t if self.gcs_clock is None else self.gcs_clock()

    def gcs_silence(self, t: float | None = None) -> float:
        """Seconds since the last GCS heartbeat (inf if none yet), on gcs_clock (the autopilot's time at t,
        default now, when it has none). ArduSub counts its own time; a paced SITL judges in wall time, so
        that at --speedup 10 FS_GCS_TIMEOUT 5 still means 5 s of the ground station's life, not 0.5 s."""
        if self.gcs_clock is not None:
            return self.gcs_clock() - self._last_gcs_clock
        return (self.t if t is None else t) - self.last_gcs_t

    # ----- the control tick ---------------------------------------------------------------------
    def update(self, t: float) -> hal.ThrusterCommand:
        """Run one control tick at time t [s] and return the thruster commands."""
        dt = 1.0 / self.params["SCHED_LOOP_RATE"] if math.isnan(self._last_update_t) else t - self._last_update_t
        if not dt > 0.0:
            return self.last_command          # the same instant twice (or time going back): nothing new to do
        self._last_update_t = t
        self.t = t
        self.estimator.predict_to(t)
        if not self.booted and self.estimator.estimate.attitude_ok:
            self.booted = True
        ctx = self._context(t, dt, self._tick_ctx)
        self._apply(self.failsafes.check(self._failsafe_inputs(t)), ctx)
        if self.mode.number == 9 and self.armed and Surface.surfaced(ctx):
            # ArduSub's ModeSurface::run: at the surface, hand over to ALT_HOLD (ModeReason SURFACE_COMPLETE).
            self.event("Surfaced: holding depth", severity=6, kind="mode")
            self._set_mode_now("ALT_HOLD", ctx)
        setpoint = self.mode.update(ctx)
        note = self.limits.after_tick(setpoint.position_ned[2], ctx.depth_limit)
        if note:
            self.event(note, severity=4, kind="depth_limit")     # once per breach, as a fence (depth_limits.py)
        self._mission_events()
        self.last_setpoint = setpoint
        if self.armed:
            self.tau = self.controller.update(dt, ctx.estimate, setpoint)
            u = self.allocator.allocate(self.tau)
        else:
            self.tau = np.zeros(6)
            u = np.zeros(self.allocator.n_thrusters)
        self.last_command = hal.ThrusterCommand(t=t, u=u, armed=self.armed)
        return self.last_command

    def _context(self, t: float, dt: float, into: ModeContext | None = None) -> ModeContext:
        """The modes' view of this instant; refreshes `into` in place (the per-tick context) when given."""
        pilot = self.pilot
        if t - pilot.t > self.params["FS_PILOT_TIMEOUT"]:
            # Stale sticks are centred sticks; PilotInput is frozen, so one centred copy serves every tick.
            if self._centred.t != pilot.t:
                self._centred = hal.PilotInput(t=pilot.t)
            pilot = self._centred
        if into is None:
            return ModeContext(t=t, dt=dt, estimate=self.estimator.estimate, pilot=pilot, params=self.params,
                               guided=self.guided, mission=self.runner, yaw_override=self.yaw_override,
                               depth_limit=self.limits.deepest(), limits=self.limits)
        # guided, mission, params and limits are the same objects for the autopilot's whole life (__init__).
        into.t, into.dt, into.estimate, into.pilot = t, dt, self.estimator.estimate, pilot
        into.yaw_override, into.depth_limit = self.yaw_override, self.limits.deepest()
        return into

    def _failsafe_inputs(self, t: float) -> Inputs:
        est = self.estimator.estimate
        ratios = (est.velocity_test_ratio, est.position_test_ratio, est.mag_test_ratio)
        x, mode, battery = self._fs_inputs, self.mode, self.battery
        x.t, x.armed, x.last_pilot_t = t, self.armed, self.pilot.t
        x.gcs_seen, x.gcs_silent_s = self.last_gcs_t > -math.inf, self.gcs_silence(t)
        x.mode_needs_depth, x.mode_needs_position = mode.requires_depth, mode.requires_position
        x.last_pressure_t = self._sample_t("PressureSample", 0.0)
        x.ekf_healthy = est.attitude_ok and max(ratios) <= self.params["FS_EKF_THRESH"]
        x.horiz_pos_ok, x.depth_ok, x.leak = est.horiz_pos_ok, est.depth_ok, self.leak
        x.battery_v, x.battery_used_mah = battery.voltage_v, battery.consumed_ah * 1000.0
        return x

    def _apply(self, actions: list[Action], ctx: ModeContext) -> None:
        for action in actions:
            if action.kind == "mode":
                # said whether or not the mode changes: a failsafe that finds the vehicle in its mode already still
                # fired, and the pilot must hear it (ArduSub warns "heartbeat lost" whatever the action). (The ones
                # sent every tick, depth and position, come only from a mode that is not theirs.)
                self.event(action.text, severity=action.severity, kind="failsafe")
                if self.mode.name != action.mode:
                    reason = self._modes[mode_class(action.mode).number].entry_check(ctx)
                    if reason and self.armed:
                        # ArduSub's failsafes disarm when their mode cannot be entered (failsafe_gcs_check).
                        self.event(f"{action.mode} unavailable ({reason}): disarming", severity=2, kind="failsafe")
                        self._disarm_now()
                    elif not reason:
                        self._set_mode_now(action.mode, ctx)
                continue
            self.event(action.text, severity=action.severity, kind="failsafe")
            if action.kind == "disarm" and self.armed:
                self._disarm_now()

    def _mission_events(self) -> None:
        for item in self.runner.drain_events():
            if item[0] == "text":
                self.event(item[2], severity=item[1], kind="mission")
            elif item[0] == "reached":
                self.event(f"Reached command #{item[1]}", severity=6, kind="mission_reached", seq=item[1])
            elif item[0] == "complete":
                self.event("Mission complete", severity=6, kind="mission_complete")
            elif item[0] == "home":
                self.home = tuple(item[1:4])
                self.event("Home set by the mission", severity=6, kind="home")

    # ----- commands -----------------------------------------------------------------------------
    def arm(self, force: bool = False) -> Result:
        """Arm the thrusters; pre-arm checks (ARMING_CHECK) unless forced, as ArduSub's AP_Arming_Sub."""
        if self.armed:
            return Result(True, "already armed")
        if not force and self.params["ARMING_CHECK"] != 0:
            reason = self.prearm_failure()
            if reason:
                self.event(f"PreArm: {reason}", severity=2, kind="arming")
                return Result(False, f"PreArm: {reason}")
        self.controller.reset(self.estimator.estimate)
        self._reset_mode_targets()
        self.armed = True
        self.event("Arming motors", severity=6, kind="arming")
        return Result(True)

    def prearm_failure(self) -> str:
        """Why arming would be refused now ("" when the pre-arm checks pass); SYS_STATUS reports it too."""
        est = self.estimator.estimate
        if not est.attitude_ok:
            return "EKF attitude is not ready"
        if self.sensor_age("PressureSample") > 1.0 or not est.depth_ok:
            return "depth sensor unhealthy"
        if self.leak:
            return "leak detected"
        if self.failsafes.active["battery"]:
            return "battery failsafe"
        low = self.params["BATT_LOW_VOLT"]
        if low > 0 and self.battery.voltage_v < low:
            return f"battery {self.battery.voltage_v:.1f} V below BATT_LOW_VOLT"
        reason = self.mode.entry_check(self._context(self.t, 0.0))
        return reason or ""

    def disarm(self, force: bool = False) -> Result:
        """Disarm (always allowed for a submarine: there is nothing to land)."""
        if self.armed:
            self._disarm_now()
        return Result(True)

    def _disarm_now(self) -> None:
        self.armed = False
        self.event("Disarming motors", severity=6, kind="arming")

    def set_mode(self, mode: str | int) -> Result:
        """Change flight mode by ArduSub name or custom_mode number; refused with a reason if its needs are unmet."""
        try:
            cls = mode_class(mode)
        except (KeyError, ValueError, TypeError):
            return Result(False, f"Unknown mode {mode!r}")
        target = self._modes[cls.number]
        ctx = self._context(self.t, 0.0)
        reason = target.entry_check(ctx)
        if reason:
            self.event(f"Mode change to {cls.name} failed: {reason}", severity=4, kind="mode")
            return Result(False, reason)
        self._set_mode_now(cls.name, ctx)
        return Result(True)

    def _set_mode_now(self, name: str, ctx: ModeContext) -> None:
        mode = self._modes[mode_class(name).number]
        if mode is not self.mode:
            self.yaw_override = None
            self.guided.kind = ""
        self.mode = mode
        self.limits.rearm()
        mode.enter(ctx)
        self.controller.reset(ctx.estimate)      # bumpless transfer

    def _reset_mode_targets(self) -> None:
        self.mode.enter(self._context(self.t, 0.0))

    def set_guided_position(self, position_ned, yaw: float | None = None, velocity_ned=None,
                            yaw_rate: float | None = None) -> Result:
        """GUIDED position target [m NED], optional yaw [rad] and velocity feed-forward [m/s NED]."""
        p = np.asarray(position_ned, dtype=float)
        v = np.zeros(3) if velocity_ned is None else np.asarray(velocity_ned, dtype=float)
        reason = self._guided_check() or _vector_check(p, "position", MAX_TARGET_DISTANCE) \
            or _vector_check(v, "velocity", MAX_GUIDED_SPEED) or _angle_check(yaw, yaw_rate)
        if not reason:
            reason = self.depth_target_check(float(p[2]))
        if reason:
            return Result(False, reason)
        self._set_guided("position", position_ned=p, velocity_ned=v, yaw=yaw, yaw_rate=yaw_rate)
        return Result(True)

    def set_depth_target(self, z: float) -> Result:
        """Depth target [m, NED down] for ALT_HOLD (ArduSub takes SET_POSITION_TARGET_GLOBAL_INT with only the
        altitude there, which BlueOS and rov-gcs send); in GUIDED the same as a position target at the present
        horizontal position."""
        if not math.isfinite(z):
            return Result(False, "depth must be finite")
        reason = self.depth_target_check(z)
        if reason:
            return Result(False, reason)
        if self.mode.number == 2:
            self._modes[2].depth.reset(float(z))
            return Result(True)
        if self.mode.number == 4:
            p = self.estimator.estimate.position_ned
            return self.set_guided_position((p[0], p[1], z), yaw=float(self.estimator.estimate.euler[2]))
        return Result(False, "depth targets need ALT_HOLD or GUIDED")

    def depth_target_check(self, z: float) -> str:
        """Why a target depth z [m, NED down] is refused ("" when it is not): above the surface (SURFACE_DEPTH),
        deeper than NAV_DEPTH_MAX, or closer than NAV_FLOOR_MARGIN to the floor the DVL sees (depth_limits.py)."""
        return self.limits.target_reason(z)

    def seafloor_depth(self) -> float:
        """Depth of the sea floor below the vehicle [m]: estimated depth + the DVL's altitude, from a reading
        under FLOOR_READING_MAX_AGE_S old; inf when the DVL does not see the bottom."""
        dvl = self.last_samples.get("DvlSample")
        if dvl is None or not math.isfinite(dvl.altitude_m) or self.t - dvl.t > FLOOR_READING_MAX_AGE_S:
            return math.inf
        return float(self.estimator.estimate.position_ned[2]) + dvl.altitude_m

    def set_guided_velocity(self, velocity_ned, yaw: float | None = None, yaw_rate: float | None = None) -> Result:
        """GUIDED velocity target [m/s NED]; stops after 3 s without a new one (ArduSub)."""
        v = np.asarray(velocity_ned, dtype=float)
        reason = self._guided_check() or _vector_check(v, "velocity", MAX_GUIDED_SPEED) or _angle_check(yaw, yaw_rate)
        if reason:
            return Result(False, reason)
        if self.guided.kind != "velocity":
            self._modes[4].hold = self.estimator.estimate.position_ned.copy()
        self._set_guided("velocity", velocity_ned=v, yaw=yaw, yaw_rate=yaw_rate)
        return Result(True)

    def set_guided_attitude(self, quaternion, thrust: float, body_rates=None) -> Result:
        """GUIDED attitude target: unit quaternion [w, x, y, z] body->NED and thrust in [0, 1] (0.5 holds depth)."""
        q = np.asarray(quaternion, dtype=float)
        rates = np.full(3, np.nan) if body_rates is None else np.asarray(body_rates, dtype=float)
        reason = self._guided_check()
        if not reason and (q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 0.1):
            reason = "attitude quaternion is not a unit quaternion"
        if not reason and not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
            reason = "thrust must be in [0, 1]"
        if not reason and rates.shape != (3,):
            reason = "body rates must be three numbers"
        if reason:
            return Result(False, reason)
        if self.guided.kind != "attitude":
            self._modes[4].hold = self.estimator.estimate.position_ned.copy()
        attitude = np.array(euler_from_quat(q / np.linalg.norm(q)))
        self._set_guided("attitude", attitude=attitude, thrust=float(thrust), body_rates=rates)
        return Result(True)

    def _guided_check(self) -> str:
        return "" if self.mode.number == 4 else "not in GUIDED mode"

    def _set_guided(self, kind: str, yaw=None, yaw_rate=None, **fields) -> None:
        g = self.guided
        g.kind, g.t = kind, self.t
        g.yaw = math.nan if yaw is None else float(yaw)
        g.yaw_rate = math.nan if yaw_rate is None else float(yaw_rate)
        for name, value in fields.items():
            setattr(g, name, value)

    def condition_yaw(self, angle_deg: float, rate_deg_s: float, direction: int, relative: bool) -> Result:
        """MAV_CMD_CONDITION_YAW in GUIDED or AUTO: turn to a heading at a rate (0 = default 30 deg/s)."""
        if self.mode.number not in (3, 4):
            return Result(False, "CONDITION_YAW needs GUIDED or AUTO")
        if not (math.isfinite(angle_deg) and math.isfinite(rate_deg_s)) or abs(angle_deg) > 360 or rate_deg_s < 0:
            return Result(False, "yaw angle or rate out of range")
        yaw_now = self.estimator.estimate.euler[2]
        angle = math.radians(angle_deg)
        if relative:
            sign = -1.0 if direction == -1 else 1.0
            target = wrap_pi(yaw_now + sign * angle)
        else:
            target = wrap_pi(angle)
        rate = math.radians(rate_deg_s if rate_deg_s > 0 else 30.0)
        self.yaw_override = (target, rate)
        return Result(True)

    def change_speed(self, speed: float) -> Result:
        """MAV_CMD_DO_CHANGE_SPEED: the mission and guided leg speed [m/s] until the next change."""
        if not (math.isfinite(speed) and 0.05 <= speed <= MAX_GUIDED_SPEED):
            return Result(False, f"speed must be between 0.05 and {MAX_GUIDED_SPEED} m/s")
        self.runner.set_speed(speed)
        return Result(True)

    def mission_start(self) -> Result:
        """MAV_CMD_MISSION_START: armed only; switches to AUTO from the first item."""
        if not self.armed:
            return Result(False, "Arm before starting the mission")
        if len(self.mission) <= 1:
            return Result(False, "No mission loaded")
        self.mission.set_current(1)
        return self.set_mode("AUTO")

    # ----- state for ground stations -------------------------------------------------------------
    @property
    def estimate(self):
        return self.estimator.estimate

    @property
    def system_status(self) -> int:
        """MAV_STATE: BOOT until the attitude is known, CRITICAL in a failsafe, ACTIVE armed, STANDBY disarmed."""
        if not self.booted:
            return MAV_STATE_BOOT
        if self.failsafes.any_active:
            return MAV_STATE_CRITICAL
        return MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY

    @property
    def position_target(self) -> Setpoint:
        """The last set-point the mode gave the controller (for POSITION_TARGET_LOCAL_NED / ATTITUDE_TARGET)."""
        return self.last_setpoint

    @property
    def attitude_target(self) -> np.ndarray:
        return self.last_setpoint.attitude

    def sensor_age(self, kind: str) -> float:
        """Seconds since the last sample of a HAL sample class name ("ImuSample", ...); inf if never."""
        return self.t - self._sample_t(kind, -math.inf)

    def _sample_t(self, kind: str, never: float) -> float:
        sample = self.last_samples.get(kind)
        return never if sample is None else sample.t

    # ----- events (STATUSTEXT) -------------------------------------------------------------------
    def event(self, text: str, severity: int = 6, kind: str = "info", **data) -> None:
        """Record an event for every listener (MAVLink STATUSTEXT, Zenoh events, logs)."""
        self._event_count += 1
        ev = hal.Event(t=self.t, severity=severity, text=text[:200], kind=kind, data=data)
        self._events.append((self._event_count, ev))

    def events_since(self, cursor: int) -> tuple[list[hal.Event], int]:
        """Events newer than cursor and the new cursor; each listener keeps its own cursor (0 to start)."""
        newer = self._event_count - cursor
        if newer <= 0:                       # the common case, every tick: nothing new
            return [], self._event_count
        fresh = [ev for _, ev in islice(reversed(self._events), min(newer, len(self._events)))]
        fresh.reverse()
        return fresh, self._event_count

    def drain_events(self) -> list[hal.Event]:
        """Events since the last drain_events() call (for a single in-process listener)."""
        events, self._drain_cursor = self.events_since(self._drain_cursor)
        return events


def _vector_check(v: np.ndarray, what: str, limit: float) -> str:
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        return f"{what} must be three finite numbers"
    if float(np.linalg.norm(v)) > limit:
        return f"{what} {np.linalg.norm(v):.1f} exceeds {limit:g}"
    return ""


def _angle_check(yaw, yaw_rate) -> str:
    for name, value in (("yaw", yaw), ("yaw rate", yaw_rate)):
        if value is not None and not math.isfinite(value):
            return f"{name} must be finite"
    if yaw_rate is not None and abs(yaw_rate) > math.pi:
        return "yaw rate exceeds 180 deg/s"
    return ""
