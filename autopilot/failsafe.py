"""Failsafes with ArduSub's semantics (ArduSub/failsafe.cpp): each watches one thing and asks for one action.

The checks only decide; the autopilot carries the action out (warn, disarm, or change mode), so the
rules stay readable and testable on their own. Every trigger and every recovery produces a message
that the MAVLink side sends as STATUSTEXT.

| failsafe | trigger | parameters | actions |
|---|---|---|---|
| GCS | no GCS heartbeat for FS_GCS_TIMEOUT (wall seconds under rov-vehicle, see Autopilot.gcs_silence), once a GCS has been seen, while armed | FS_GCS_ENABLE | 1 warn, 2 disarm, 3 depth hold, 4 surface |
| pilot input | no MANUAL_CONTROL for FS_PILOT_TIMEOUT, once seen, while armed | FS_PILOT_INPUT | 1 warn, 2 disarm |
| EKF | estimate unhealthy (attitude lost, or test ratios above FS_EKF_THRESH) for 2 s | FS_EKF_ACTION | 1 warn, 2 disarm |
| depth sensor | no pressure sample for 1 s | always on | depth/position modes fall back to MANUAL |
| position | horizontal position lost in a mode that needs it | always on | ALT_HOLD (MANUAL without depth) |
| leak | the leak detector reports water | FS_LEAK_ENABLE | 1 warn, 2 surface |
| battery | voltage below BATT_LOW_VOLT for 10 s, or less than BATT_LOW_MAH left | BATT_FS_LOW_ACT | 0 warn, 2 disarm, 3 surface |
"""
from __future__ import annotations

import math
from dataclasses import dataclass

EKF_BAD_FOR_S = 2.0          # ArduSub's failsafe_ekf_check: sustained for 2 s
BATT_LOW_FOR_S = 10.0        # ArduPilot BATT_LOW_TIMER default
DEPTH_SENSOR_TIMEOUT_S = 1.0


@dataclass(frozen=True, slots=True)
class Action:
    """What a failsafe asks for: kind "warn", "disarm", "mode" (with mode name) or "clear"; text for STATUSTEXT."""
    failsafe: str
    kind: str
    text: str
    mode: str = ""
    severity: int = 2   # MAV_SEVERITY_CRITICAL


@dataclass(slots=True)
class Inputs:
    """What the failsafes look at this tick (the autopilot gathers it; nothing here reads sensors directly)."""
    t: float
    armed: bool
    mode_needs_depth: bool
    mode_needs_position: bool
    gcs_seen: bool               # a GCS heartbeat has been heard since boot
    gcs_silent_s: float          # seconds since it (inf before), on the autopilot's GCS clock
    last_pilot_t: float          # -inf when no pilot input was ever seen
    last_pressure_t: float        # 0 (boot) until the first sample
    ekf_healthy: bool
    horiz_pos_ok: bool
    depth_ok: bool
    leak: bool
    battery_v: float             # nan when no power monitor
    battery_used_mah: float


# What each failsafe does per its enable parameter's value (built once: check() runs every control tick).
GCS_ACTIONS = {1: Action("gcs", "warn", "GCS Failsafe"),
               2: Action("gcs", "disarm", "GCS Failsafe: disarming"),
               3: Action("gcs", "mode", "GCS Failsafe: holding depth", mode="ALT_HOLD"),
               4: Action("gcs", "mode", "GCS Failsafe: surfacing", mode="SURFACE")}
PILOT_ACTIONS = {1: Action("pilot", "warn", "Lost manual control"),
                 2: Action("pilot", "disarm", "Lost manual control: disarming")}
EKF_ACTIONS = {1: Action("ekf", "warn", "EKF Failsafe"),
               2: Action("ekf", "disarm", "EKF Failsafe: disarming")}
LEAK_ACTIONS = {1: Action("leak", "warn", "Leak Detected", severity=1),
                2: Action("leak", "mode", "Leak Detected: surfacing", mode="SURFACE", severity=1)}
DEPTH_TO_MANUAL = Action("depth", "mode", "Depth sensor error: switching to MANUAL", mode="MANUAL")
DEPTH_WARN = Action("depth", "warn", "Depth sensor error", severity=4)
POSITION_FALLBACK = {m: Action("position", "mode", f"Position estimate lost: switching to {m}", mode=m)
                     for m in ("ALT_HOLD", "MANUAL")}


class Failsafes:
    """The set of failsafe checks. `check(inputs) -> list[Action]`; `active` names the ones triggered now."""

    NAMES = ("gcs", "pilot", "ekf", "depth", "position", "leak", "battery")
    # The parameters check() reads every tick; a Params that can `subscribe` has them cached (see _cache).
    PARAMS = ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FS_PILOT_INPUT", "FS_PILOT_TIMEOUT", "FS_EKF_ACTION",
              "FS_LEAK_ENABLE", "BATT_LOW_VOLT", "BATT_CAPACITY", "BATT_LOW_MAH", "BATT_FS_LOW_ACT")

    def __init__(self, params) -> None:
        self.params = params
        self.active: dict[str, bool] = {name: False for name in self.NAMES}
        self._ekf_bad_since = math.inf
        self._batt_low_since = math.inf
        # A plain dict copy of the values read per tick: ~12 Params.__getitem__ calls a tick cost ~0.7 us;
        # the subscription keeps the copy current (a set or a loaded file takes effect on the next tick).
        self._p = params
        if hasattr(params, "subscribe"):
            self._p = {name: params[name] for name in self.PARAMS}
            params.subscribe(self._cache, self.PARAMS)

    def _cache(self, name: str, value) -> None:
        self._p[name] = value

    @property
    def any_active(self) -> bool:
        return any(self.active.values())

    def check(self, x: Inputs) -> list[Action]:
        p = self._p
        actions: list[Action] = []
        self._gcs(x, p, actions)
        self._pilot(x, p, actions)
        self._ekf(x, p, actions)
        self._depth(x, actions)
        self._position(x, actions)
        self._leak(x, p, actions)
        self._battery(x, p, actions)
        return actions

    # Each check: rising edge -> its action; falling edge -> "clear" (text only, no action undone, as ArduSub).
    def _edge(self, name: str, bad: bool, on: Action | None, clear_text: str, actions: list[Action]) -> None:
        if bad and not self.active[name]:
            self.active[name] = True
            if on is not None:
                actions.append(on)
        elif not bad and self.active[name]:
            self.active[name] = False
            actions.append(Action(name, "clear", clear_text, severity=6))

    def _gcs(self, x: Inputs, p, actions: list[Action]) -> None:
        enable = p["FS_GCS_ENABLE"]
        # Triggers only while armed; once triggered it stays until the GCS is heard again (ArduSub).
        lost = (enable > 0 and x.gcs_seen and (x.armed or self.active["gcs"])
                and x.gcs_silent_s > p["FS_GCS_TIMEOUT"])
        self._edge("gcs", lost, GCS_ACTIONS.get(int(enable)), "GCS Failsafe Cleared", actions)

    def _pilot(self, x: Inputs, p, actions: list[Action]) -> None:
        enable = p["FS_PILOT_INPUT"]
        seen = x.last_pilot_t > -math.inf
        lost = (enable > 0 and seen and (x.armed or self.active["pilot"])
                and (x.t - x.last_pilot_t) > p["FS_PILOT_TIMEOUT"])
        self._edge("pilot", lost, PILOT_ACTIONS.get(int(enable)), "Manual control regained", actions)

    def _ekf(self, x: Inputs, p, actions: list[Action]) -> None:
        if x.ekf_healthy:
            self._ekf_bad_since = math.inf
        elif self._ekf_bad_since == math.inf:
            self._ekf_bad_since = x.t
        act = int(p["FS_EKF_ACTION"])
        bad = act > 0 and x.t - self._ekf_bad_since >= EKF_BAD_FOR_S
        self._edge("ekf", bad, EKF_ACTIONS.get(act), "EKF Failsafe Cleared", actions)

    def _depth(self, x: Inputs, actions: list[Action]) -> None:
        # The clock starts at boot, so a sensor gets DEPTH_SENSOR_TIMEOUT_S to deliver its first sample.
        lost = (x.t - x.last_pressure_t) > DEPTH_SENSOR_TIMEOUT_S or (not x.depth_ok and x.t > DEPTH_SENSOR_TIMEOUT_S)
        if lost and x.mode_needs_depth:
            # Every tick while a depth mode runs without depth (ArduSub failsafe_sensors_check): MANUAL.
            actions.append(DEPTH_TO_MANUAL)
            self.active["depth"] = True
        else:
            self._edge("depth", lost, DEPTH_WARN, "Depth sensor recovered", actions)

    def _position(self, x: Inputs, actions: list[Action]) -> None:
        lost = x.mode_needs_position and not x.horiz_pos_ok
        if lost:
            # Every tick while in a position mode without position: the mode must not keep flying blind.
            actions.append(POSITION_FALLBACK["ALT_HOLD" if x.depth_ok else "MANUAL"])
            self.active["position"] = True
        elif self.active["position"] and x.horiz_pos_ok:
            self._edge("position", False, None, "Position estimate recovered", actions)

    def _leak(self, x: Inputs, p, actions: list[Action]) -> None:
        enable = int(p["FS_LEAK_ENABLE"])
        self._edge("leak", x.leak and enable > 0, LEAK_ACTIONS.get(enable), "Leak cleared", actions)

    def _battery(self, x: Inputs, p, actions: list[Action]) -> None:
        low_v = p["BATT_LOW_VOLT"] > 0 and not math.isnan(x.battery_v) and x.battery_v < p["BATT_LOW_VOLT"]
        if low_v and self._batt_low_since == math.inf:
            self._batt_low_since = x.t
        elif not low_v:
            self._batt_low_since = math.inf
        capacity, reserve = p["BATT_CAPACITY"], p["BATT_LOW_MAH"]
        low_mah = reserve > 0 and capacity > 0 and (capacity - x.battery_used_mah) < reserve
        low = (x.t - self._batt_low_since >= BATT_LOW_FOR_S) or low_mah
        # A battery failsafe never clears by itself (ArduPilot latches it).
        if low and not self.active["battery"]:
            self.active["battery"] = True
            act = int(p["BATT_FS_LOW_ACT"])     # ArduSub's FS_BATT_ENABLE under its current name
            text = f"Battery failsafe: {x.battery_v:.1f} V, {x.battery_used_mah:.0f} mAh used"
            actions.append({2: Action("battery", "disarm", text + ": disarming"),
                            3: Action("battery", "mode", text + ": surfacing", mode="SURFACE")}.get(
                act, Action("battery", "warn", text)))
