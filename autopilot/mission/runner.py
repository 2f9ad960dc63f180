"""Flies the stored mission: turns items into a Reference (position, velocity, acceleration, yaw).

Sequencing follows ArduPilot's AP_Mission. One navigation (NAV_) item is flown at a time; the DO_ and
CONDITION_ items between the previous NAV item and this one run while it is flown, in order:
CONDITION_DELAY holds back the DO items after it for param1 s, CONDITION_YAW holds them until the
heading is reached; whatever is still waiting when the NAV item completes is dropped. Item 0 is home;
`start` begins at the mission's current item (1 for a fresh mission or after completion).

Each NAV item becomes phases, built when it starts from where the reference then is:
- NAV_WAYPOINT: a straight leg, then a hold of param1 s. The point moves along the leg with a
  speed that ramps at WPNAV_ACCEL to the cruise speed and back to rest at the end (trapezoidal);
  the cruise speed keeps the horizontal part <= WPNAV_SPEED (or DO_CHANGE_SPEED's) and the vertical
  part <= WPNAV_SPEED_UP / _DN. The leg is done when the point has arrived and the estimate is inside
  the acceptance radius (param2, or WPNAV_RADIUS when 0), as AC_WPNav::reached_wp_destination.
  The item completes when the hold ends (ArduSub verify_nav_wp reports "Reached command #N" then).
- NAV_LOITER_TIME: the same with param1 s of loiter; NAV_LOITER_UNLIM: leg, then hold for ever.
- NAV_LOITER_TURNS: a lead-in leg at the entry depth from the entry point to the nearest point of the
  circle (centre x, y, radius |param3|, param3 > 0 clockwise seen from above), then param1 turns of
  a helix (helix.py) from the entry depth to the item's depth: a helix when they differ by more than
  HELIX_MIN_DEPTH_CHANGE_M, a circle at constant depth otherwise. Path speed as for a leg, and also
  low enough that the centripetal acceleration stays below half WPNAV_ACCEL (the other half is left
  for speeding up along the path). Yaw faces along the path with the turn rate as feed-forward
  (surge is the BlueROV2's low-drag direction).
- NAV_LAND: a leg to the surface (at x, y when given, else straight up) with `surface` set; done
  when the estimated depth is above SURFACE_DEPTH. NAV_DELAY: hold for param1 s.
Yaw: along each leg toward its end (ArduSub WP_YAW_BEHAVIOR 1, only for legs longer than 2 m
horizontally, as AC_WPNav), unless a CONDITION_YAW is active; it lasts until the next NAV item.
At the end the reference holds the last point (ArduSub exit_mission loiters) and `complete` is set.

Progress: `current` is the NAV item flown (mirrored in mission.current for MISSION_CURRENT);
drain_events() returns ('reached', seq), ('complete',), ('home', lat_deg, lon_deg, alt_m) and
('text', severity, text) tuples. A ground station's MISSION_SET_CURRENT or a new upload while
running restarts from mission.current.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.rotations import wrap_pi
from autopilot.geo import GeoOrigin
from autopilot.mission.helix import Helix
from autopilot.mission.items import GLOBAL_FRAMES, RELATIVE_FRAMES, MavCmd, MavFrame, MissionItem
from autopilot.mission.mission import Mission
from autopilot.mission.reference import Reference

HELIX_MIN_DEPTH_CHANGE_M = 0.1   # below this a NAV_LOITER_TURNS is a circle at the entry depth
MIN_YAW_LEG_M = 2.0              # AC_WPNav: yaw toward the destination only on legs longer than 2 m
YAW_SLEW_DEFAULT = math.radians(60.0)   # CONDITION_YAW with param2 = 0 (AC_AutoYaw's default slew, deg/s)
YAW_REACHED = math.radians(2.0)         # Copter verify_yaw: within 2 deg
_SEVERITY_INFO = 6
_SEVERITY_WARNING = 4


class _Line:
    """A straight leg from start to end (NED, m), parametrised by arc length like Helix."""

    __slots__ = ("start", "end", "u", "length", "horizontal_fraction", "vertical_fraction", "bearing")
    curvature = 0.0

    def __init__(self, start: np.ndarray, end: np.ndarray) -> None:
        self.start = start.copy()
        self.end = end.copy()
        d = end - start
        self.length = float(np.linalg.norm(d))
        self.u = d / self.length if self.length > 0.0 else np.zeros(3)
        self.horizontal_fraction = math.hypot(self.u[0], self.u[1])
        self.vertical_fraction = float(self.u[2])
        horizontal = math.hypot(d[0], d[1])
        self.bearing = math.atan2(d[1], d[0]) if horizontal >= MIN_YAW_LEG_M else math.nan

    def state_at(self, s: float, s_dot: float, s_ddot: float):
        return self.start + self.u * s, self.u * s_dot, self.u * s_ddot

    def heading(self, s: float) -> float:
        return self.bearing


class _Phase:
    """One step of a NAV item: follow a path (then wait inside `radius`), or hold for `hold_s`."""

    __slots__ = ("path", "radius", "hold_s", "surface", "s", "s_dot", "t0", "arrived")

    def __init__(self, path=None, radius: float = 0.0, hold_s: float = 0.0, surface: bool = False) -> None:
        self.path, self.radius, self.hold_s, self.surface = path, radius, hold_s, surface
        self.s = 0.0
        self.s_dot = 0.0
        self.t0 = math.nan
        self.arrived = False


class MissionRunner:
    """Flies `mission` (a Mission) with `params` (anything with params["NAME"]) about `origin`.

    origin: the GeoOrigin of the local NED frame, needed for items in global frames (None if the
    mission is all LOCAL_NED). estimate: any object with position_ned (3, m), velocity_ned (3, m/s)
    and euler (3, rad: roll, pitch, yaw).
    """

    def __init__(self, mission: Mission, params, origin: GeoOrigin | None = None) -> None:
        self.mission = mission
        self.params = params
        self.origin = origin
        self.home: tuple[float, float, float] | None = None
        self.current = 0
        self.complete = False
        self.started = False
        self._events: list[tuple] = []
        self._t = math.nan
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self._yaw = math.nan
        self._yaw_rate = 0.0
        self._surface = False
        self._phases: list[_Phase] = []
        self._do_index = 0
        self._do_wait_until = -math.inf
        self._yaw_slew: tuple | None = None      # (t0, yaw0, delta, rate) of a CONDITION_YAW
        self._yaw_wait = False                   # a CONDITION_YAW holds back the DO items after it
        self._speed = {"xy": None, "up": None, "dn": None}   # DO_CHANGE_SPEED overrides [m/s]
        self._seen_changed = -1

    # --- public ---
    def start(self, t: float, estimate) -> None:
        """Begin (or resume) at mission.current; raises ValueError with the reason if it cannot fly."""
        reason = self.mission.flyable_reason()
        if reason is None and self.origin is None and any(
                it.frame in GLOBAL_FRAMES for it in self.mission.items[1:] if it.is_nav):
            reason = "mission uses global frames but the runner has no origin"
        if reason is not None:
            raise ValueError(reason)
        t = self._check_time(t, first=True)
        pos = np.array(estimate.position_ned, dtype=float)
        yaw = float(estimate.euler[2])
        if pos.shape != (3,) or not np.all(np.isfinite(pos)) or not math.isfinite(yaw):
            raise ValueError("estimate position_ned / euler must be finite")
        self._t = t
        self._pos, self._vel, self._acc = pos, np.zeros(3), np.zeros(3)
        self._yaw, self._yaw_rate, self._surface = yaw, 0.0, False
        self._speed = {"xy": None, "up": None, "dn": None}
        first = self.mission.current if (self.mission.current >= 1 and not self.complete) else 1
        self.complete = False
        self.started = True
        self._begin_from(first, t, estimate)

    def update(self, t: float, estimate) -> Reference:
        """Advance to time t [s] and return the reference to follow."""
        if not self.started:
            raise RuntimeError("MissionRunner.update before start")
        t = self._check_time(t)
        dt = t - self._t
        self._t = t
        if self.mission.changed != self._seen_changed:
            self._mission_changed(t, estimate)
        if not self.complete:
            self._run_do_items(t, estimate)
            self._fly(t, dt, estimate)
        return self.reference()

    def reference(self) -> Reference:
        """The reference as of the last update."""
        # The runner replaces its arrays rather than writing into them, so they can be shared.
        return Reference.trusted(self._pos, self._vel, self._acc, self._yaw, self._yaw_rate, self._surface)

    def set_speed(self, speed: float, kind: str = "xy") -> None:
        """MAV_CMD_DO_CHANGE_SPEED sent as a command: the leg speed [m/s] ("xy", "up" or "dn") until changed.

        Like the mission item of the same name; start() returns to the WPNAV_* speeds.
        """
        if kind not in self._speed or not (math.isfinite(speed) and speed > 0.0):
            raise ValueError(f"bad speed change {kind!r} {speed!r}")
        self._speed[kind] = float(speed)

    def drain_events(self) -> list[tuple]:
        events, self._events = self._events, []
        return events

    # --- sequencing ---
    def _check_time(self, t: float, first: bool = False) -> float:
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t!r}")
        if not first and t < self._t:
            raise ValueError(f"time went backwards: {t} < {self._t}")
        return t

    def _mission_changed(self, t: float, estimate) -> None:
        reason = self.mission.flyable_reason()
        if reason is not None:
            self._finish_hold()
            self.complete = True
            self._events.append(("text", _SEVERITY_WARNING, f"Mission stopped: {reason}"))
            self._sync()
            return
        # Our own set_current calls are synced, so this is a ground station's upload or
        # MISSION_SET_CURRENT: restart from the item it names, as AP_Mission::set_current_cmd.
        self.complete = False
        self._begin_from(max(1, self.mission.current), t, estimate)
        self._sync()

    def _sync(self) -> None:
        self._seen_changed = self.mission.changed

    def _set_current(self, seq: int) -> None:
        self.current = seq
        if self.mission.current != seq and 0 <= seq < len(self.mission.items):
            self.mission.set_current(seq)
        self._sync()

    def _begin_from(self, index: int, t: float, estimate) -> None:
        """Start the first NAV item at or after `index`; the DO items before it run while it flies."""
        items = self.mission.items
        nav = next((i for i in range(index, len(items)) if items[i].is_nav), None)
        self._yaw_slew = None                    # a CONDITION_YAW owns the heading until the next NAV item
        self._yaw_wait = False
        self._do_wait_until = -math.inf
        if nav is None:
            # No NAV item left: trailing DO items take effect, conditions have nothing to wait for.
            for i in range(index, len(items)):
                if items[i].command not in (MavCmd.CONDITION_DELAY, MavCmd.CONDITION_YAW):
                    self._do_item(items[i], t, estimate)
            self._finish_hold()
            self.complete = True
            self._events.append(("complete",))
            self._sync()
            return
        self._do_index = index
        self._set_current(nav)
        self._phases = self._phases_for(items[nav])

    def _nav_done(self, t: float, estimate) -> None:
        seq = self.current
        self._events.append(("reached", seq))     # the autopilot says "Reached command #N" (ArduPilot's text)
        self._begin_from(seq + 1, t, estimate)

    def _finish_hold(self) -> None:
        self._phases = []
        self._vel = np.zeros(3)
        self._acc = np.zeros(3)
        self._yaw_rate = 0.0

    # --- DO / CONDITION items ---
    def _run_do_items(self, t: float, estimate) -> None:
        items = self.mission.items
        while self._do_index < self.current:
            if t < self._do_wait_until:
                return
            if self._yaw_wait:
                if not self._yaw_slew_done(t, estimate):
                    return
                self._yaw_wait = False
            item = items[self._do_index]
            self._do_index += 1
            self._do_item(item, t, estimate)

    def _do_item(self, item: MissionItem, t: float, estimate) -> None:
        cmd = item.command
        if cmd == MavCmd.CONDITION_DELAY:
            self._do_wait_until = t + item.param1
        elif cmd == MavCmd.CONDITION_YAW:
            # param1 angle [deg], param2 rate [deg/s] (0: default), param3 -1 ccw / 0 shortest / 1 cw,
            # param4 1 relative to the current heading.
            yaw0 = self._yaw if math.isfinite(self._yaw) else float(estimate.euler[2])
            if item.param4 == 1.0:
                delta = math.radians(item.param1) * (-1.0 if item.param3 == -1.0 else 1.0)
            else:
                delta = wrap_pi(math.radians(item.param1) - yaw0)
                if item.param3 != 0.0 and delta * item.param3 < 0.0:
                    delta += 2.0 * math.pi * item.param3      # go round the way asked
            rate = math.radians(item.param2) if item.param2 > 0.0 else YAW_SLEW_DEFAULT
            self._yaw_slew = (t, yaw0, delta, rate)
            self._yaw_wait = True
        elif cmd == MavCmd.DO_CHANGE_SPEED:
            key = {0.0: "xy", 1.0: "xy", 2.0: "up", 3.0: "dn"}[item.param1]
            if item.param2 > 0.0:
                self._speed[key] = item.param2
            elif item.param2 == -2.0:
                self._speed[key] = None
        elif cmd == MavCmd.DO_SET_HOME:
            if item.param1 == 1.0:
                if self.origin is None:
                    self._events.append(("text", _SEVERITY_WARNING, "DO_SET_HOME: no origin to place home"))
                    return
                lat, lon, alt = self.origin.geo_from_ned(np.asarray(estimate.position_ned, dtype=float))
            else:
                lat, lon, alt = self._geo_of(item)
            self.home = (lat, lon, alt)
            self._events.append(("home", lat, lon, alt))

    def _yaw_slew_done(self, t: float, estimate) -> bool:
        t0, yaw0, delta, rate = self._yaw_slew
        if t - t0 < abs(delta) / rate:
            return False
        return abs(wrap_pi(float(estimate.euler[2]) - (yaw0 + delta))) <= YAW_REACHED

    def _update_yaw(self, t: float, path=None, s: float = 0.0, turn_rate: float = 0.0) -> None:
        if self._yaw_slew is not None:
            t0, yaw0, delta, rate = self._yaw_slew
            done = min(abs(delta), rate * (t - t0))
            self._yaw = wrap_pi(yaw0 + math.copysign(done, delta))
            self._yaw_rate = math.copysign(rate, delta) if done < abs(delta) else 0.0
        elif path is not None and math.isfinite(path.heading(s)):
            self._yaw = path.heading(s)
            self._yaw_rate = turn_rate
        else:
            self._yaw_rate = 0.0

    # --- NAV items ---
    def _radius(self, item_radius_m: float = 0.0) -> float:
        return item_radius_m if item_radius_m > 0.0 else self.params["WPNAV_RADIUS"] * 0.01

    def _limits(self) -> tuple[float, float, float, float]:
        """(horizontal, up, down speed [m/s], acceleration [m/s^2]) from WPNAV_* and DO_CHANGE_SPEED."""
        p, o = self.params, self._speed
        xy = o["xy"] if o["xy"] is not None else p["WPNAV_SPEED"] * 0.01
        up = o["up"] if o["up"] is not None else p["WPNAV_SPEED_UP"] * 0.01
        dn = o["dn"] if o["dn"] is not None else p["WPNAV_SPEED_DN"] * 0.01
        return xy, up, dn, p["WPNAV_ACCEL"] * 0.01

    def _target_ned(self, item: MissionItem) -> np.ndarray:
        """The item's place in NED [m]; in global frames x = y = 0 means the current horizontal point."""
        if item.frame == MavFrame.LOCAL_NED:
            return np.array([float(item.x), float(item.y), float(item.z)])
        if item.x == 0 and item.y == 0:
            north, east = self._pos[0], self._pos[1]
        else:
            north, east, _ = self.origin.ned_from_int(int(item.x), int(item.y), self.origin.alt_m)
        down = -item.z if item.frame in RELATIVE_FRAMES else self.origin.alt_m - item.z
        return np.array([north, east, down])

    def _geo_of(self, item: MissionItem) -> tuple[float, float, float]:
        if item.frame in GLOBAL_FRAMES:
            alt = item.z + self.origin.alt_m if item.frame in RELATIVE_FRAMES else item.z
            return item.x * 1e-7, item.y * 1e-7, float(alt)
        return self.origin.geo_from_ned(self._target_ned(item))

    def _phases_for(self, item: MissionItem) -> list[_Phase]:
        cmd = item.command
        if cmd == MavCmd.NAV_DELAY:
            return [_Phase(hold_s=item.param1)]
        if cmd == MavCmd.NAV_LAND:
            if item.frame == MavFrame.LOCAL_NED or item.x != 0 or item.y != 0:
                target = self._target_ned(item)
            else:
                target = self._pos.copy()
            target[2] = 0.0
            return [_Phase(_Line(self._pos, target), surface=True)]
        target = self._target_ned(item)
        if cmd == MavCmd.NAV_LOITER_TURNS:
            return self._helix_phases(item, target)
        radius = self._radius(item.param2 if cmd == MavCmd.NAV_WAYPOINT else 0.0)
        hold = math.inf if cmd == MavCmd.NAV_LOITER_UNLIM else item.param1
        return [_Phase(_Line(self._pos, target), radius=radius), _Phase(hold_s=hold)]

    def _helix_phases(self, item: MissionItem, target: np.ndarray) -> list[_Phase]:
        radius = abs(item.param3)
        entry = self._pos.copy()
        dn, de = entry[0] - target[0], entry[1] - target[1]
        # Enter at the circle's point nearest the entry point (Copter's circle "move to edge").
        start_angle = math.atan2(de, dn) if math.hypot(dn, de) > 1e-6 else self._yaw
        depth_change = target[2] - entry[2]
        if abs(depth_change) < HELIX_MIN_DEPTH_CHANGE_M:
            depth_change = 0.0
        speed = self._limits()[0]
        helix = Helix((target[0], target[1], entry[2]), radius, depth_change, item.param1, speed,
                      clockwise=item.param3 > 0.0, start_angle=start_angle)
        return [_Phase(_Line(entry, helix.start_ned), radius=self._radius()),
                _Phase(helix, radius=self._radius())]

    @staticmethod
    def _path_speed_cap(path, xy: float, up: float, dn: float, accel: float) -> float:
        """Path speed keeping the horizontal part <= xy, the vertical <= up / dn and the centripetal
        acceleration <= accel / 2 [m/s]."""
        cap = math.inf
        if path.horizontal_fraction > 1e-9:
            cap = xy / path.horizontal_fraction
        vf = path.vertical_fraction
        if abs(vf) > 1e-9:
            cap = min(cap, (dn if vf > 0.0 else up) / abs(vf))
        if path.curvature > 0.0:
            cap = min(cap, math.sqrt(0.5 * accel / path.curvature))
        return cap

    def _fly(self, t: float, dt: float, estimate) -> None:
        while self._phases and not self.complete:
            phase = self._phases[0]
            if math.isnan(phase.t0):
                phase.t0 = t
                self._surface = phase.surface
            if phase.path is None:
                self._vel, self._acc = np.zeros(3), np.zeros(3)
                self._update_yaw(t)
                if t - phase.t0 < phase.hold_s:
                    return
            else:
                if not self._follow(phase, dt, t, estimate):
                    return
            self._phases.pop(0)
            if not self._phases:
                self._nav_done(t, estimate)
            dt = 0.0       # the next phase starts from rest at this instant

    def _follow(self, phase: _Phase, dt: float, t: float, estimate) -> bool:
        """Move along phase.path for dt; True once at its end with the vehicle close enough."""
        path = phase.path
        limits = self._limits()
        accel = limits[3]
        if not phase.arrived:
            v0 = phase.s_dot
            # The fastest v1 from which the point can still stop at the end after this step:
            # s + (v0 + v1) dt / 2 + v1^2 / (2 a) <= L, solved for v1 (a discrete trapezoid that
            # lands on the end at rest, rather than braking late and stopping with a jump).
            half = 0.5 * accel * dt
            gap = path.length - phase.s - 0.5 * v0 * dt
            disc = half * half + 2.0 * accel * gap
            v_stop = -half + math.sqrt(disc) if disc > 0.0 else 0.0
            v1 = max(min(self._path_speed_cap(path, *limits), v0 + accel * dt), v0 - accel * dt)   # ramp to the cruise speed
            v1 = max(min(v1, v_stop), 0.0)
            s1 = phase.s + 0.5 * (v0 + v1) * dt
            s_ddot = (v1 - v0) / dt if dt > 0.0 else 0.0
            if s1 >= path.length - 1e-9 or path.length == 0.0:
                s1, v1, s_ddot, phase.arrived = path.length, 0.0, 0.0, True
            phase.s, phase.s_dot = s1, v1
            self._pos, self._vel, self._acc = path.state_at(s1, v1, s_ddot)
            turn_rate = path.direction * v1 / path.rho if isinstance(path, Helix) else 0.0
            self._update_yaw(t, path, s1, turn_rate)
        else:
            self._vel, self._acc = np.zeros(3), np.zeros(3)
            self._update_yaw(t)
        if not phase.arrived:
            return False
        here = np.asarray(estimate.position_ned, dtype=float)
        if phase.surface:
            return here[2] <= -self.params["SURFACE_DEPTH"] * 0.01
        return float(np.linalg.norm(here - self._pos)) <= phase.radius
