"""Time series and event logs of `rov-gcs view`, one tree per vehicle under `rov<sysid>/` (units of
docs/telemetry.md: SI, radians, NED, body FRD; time is the vehicle's simulated clock on `sim_time`).

    dof/<x|y|z|roll|pitch|yaw>/loop     set-point and estimate of each loop (control/<dof>)
    dof/<...>/truth                      the true value (truth.eta)
    pid/<dof>                            P, I, D, feed-forward and output of each loop
    tau/command, tau/delivered           the wrench asked for and produced (control/tau)
    thrusters/command, thrusters/current per thruster u [-1, 1] and current [A]
    ekf/test_ratios, ekf/position_std, ekf/velocity_std, ekf/attitude_std
    ekf/innovations/<velocity|position|height|mag>   the raw innovations (measured - predicted) per sensor
    battery                              voltage [V], current [A], remaining [%]
    sensors/<name>                       every sensor sample's values
    events                               the vehicle's events, and mode, arming and failsafe changes, as text
Angles (roll, pitch, yaw of the loops and of the truth) are drawn unwrapped, continuous through +-180 deg as
`rov-gcs plot` draws them (gcs_tools/angles.py): each series sample by sample (angles.Unwrapper), the set-point on
the turn nearest the estimate. The 3-D poses keep the wrapped angles (a rotation is the same either way).
The EKF is shown by its raw innovations (topic `innovations`), their test ratios (innovation over its gate)
and its standard deviations.
"""
from __future__ import annotations

import math

import rerun as rr

from gcs_tools.angles import Unwrapper, unwrap_beside
from gcs_tools.client import MODE_NAMES as MODES
from gcs_tools.view.columns import TIMELINE, Columns

DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
ANGLES = ("roll", "pitch", "yaw")
FAILSAFES = ("gcs", "ekf", "depth_sensor", "leak", "battery")
# MAV_SEVERITY -> Rerun's text-log levels
LEVELS = {0: "CRITICAL", 1: "CRITICAL", 2: "CRITICAL", 3: "ERROR", 4: "WARN", 5: "INFO", 6: "INFO", 7: "DEBUG"}
SENSOR_FIELDS = {"sensors/imu": ("gyro", "accel"), "sensors/mag": ("field",), "sensors/pressure": ("pressure_pa",),
                 "sensors/dvl": ("velocity", "altitude_m"), "sensors/position": ("position_ned",),
                 "sensors/battery": ("voltage_v", "current_a"), "sensors/leak": ("leak",)}
_NAMES = {
    "loop": ["set-point", "estimate"], "truth": ["truth"], "pid": ["P", "I", "D", "FF", "output"],
    "tau": ["X [N]", "Y [N]", "Z [N]", "K [N m]", "M [N m]", "N [N m]"],
    "ekf/test_ratios": ["velocity", "position", "height", "mag"], "xyz": ["x", "y", "z"],
    "att": ["roll", "pitch", "yaw"], "battery": ["voltage [V]", "current [A]", "remaining [%]"],
}
# innovations topic field -> the series names of its values
INNOVATIONS = {"velocity": ["u [m/s]", "v [m/s]", "w [m/s]"], "position": ["north [m]", "east [m]"],
               "height": ["down [m]"], "mag": ["heading [rad]"]}


def _flat(fields: dict, names) -> list[float]:
    out: list[float] = []
    for name in names:
        v = fields[name]
        out.extend(v if hasattr(v, "__len__") else [v])
    return out


class VehicleSeries:
    """Turns one vehicle's messages into scalar rows (via Columns) and text log entries."""

    def __init__(self, sysid: int, thruster_names: tuple[str, ...], columns: Columns):
        self.sysid, self.columns, self.rec = sysid, columns, columns.recording
        self.root = f"rov{sysid}"
        self._status: dict | None = None
        # one continuous series per angle: the loop's estimate and the truth (the set-point follows the estimate)
        self._unwrap = {(kind, dof): Unwrapper() for kind in ("loop", "truth") for dof in ANGLES}
        self._static(thruster_names)

    def _names(self, entity: str, names) -> None:
        rr.log(f"{self.root}/{entity}", rr.SeriesLines(names=list(names)), static=True, recording=self.rec)

    def _static(self, thrusters) -> None:
        for dof in DOFS:
            self._names(f"dof/{dof}/loop", _NAMES["loop"])
            self._names(f"dof/{dof}/truth", _NAMES["truth"])
            self._names(f"pid/{dof}", _NAMES["pid"])
        for which in ("command", "delivered"):
            self._names(f"tau/{which}", [f"{which} {n}" for n in _NAMES["tau"]])
        self._names("thrusters/command", thrusters)
        self._names("thrusters/current", [f"{n} [A]" for n in thrusters])
        self._names("ekf/test_ratios", _NAMES["ekf/test_ratios"])
        self._names("ekf/position_std", [f"{a} [m]" for a in _NAMES["xyz"]])
        self._names("ekf/velocity_std", [f"{a} [m/s]" for a in _NAMES["xyz"]])
        self._names("ekf/attitude_std", [f"{a} [rad]" for a in _NAMES["att"]])
        self._names("battery", _NAMES["battery"])
        for field, names in INNOVATIONS.items():
            self._names(f"ekf/innovations/{field}", names)

    def on_message(self, m) -> None:
        f, t, add = m.fields, m.time_s, self.columns.scalars
        r = self.root
        topic = m.topic
        if topic.startswith("control/"):
            dof = topic[8:]
            if dof == "tau":
                add(f"{r}/tau/command", t, f["tau_command"])
                add(f"{r}/tau/delivered", t, f["tau_delivered"])
            else:
                setpoint, measurement = f["setpoint"], f["measurement"]
                if dof in ANGLES:
                    measurement = self._unwrap[("loop", dof)](measurement)
                    setpoint = float(unwrap_beside(setpoint, measurement)) if math.isfinite(measurement) else setpoint
                add(f"{r}/dof/{dof}/loop", t, (setpoint, measurement))
                add(f"{r}/pid/{dof}", t, (f["p"], f["i"], f["d"], f["ff"], f["output"]))
        elif topic == "truth":
            eta = f["eta"]
            for i, dof in enumerate(DOFS):
                add(f"{r}/dof/{dof}/truth", t, (self._unwrap[("truth", dof)](eta[i]) if i >= 3 else eta[i],))
        elif topic == "estimate":
            add(f"{r}/ekf/test_ratios", t, f["test_ratios"])
            add(f"{r}/ekf/position_std", t, f["position_std"])
            add(f"{r}/ekf/velocity_std", t, f["velocity_std"])
            add(f"{r}/ekf/attitude_std", t, f["attitude_std"])
        elif topic == "innovations":
            for field in INNOVATIONS:
                v = f[field]
                add(f"{r}/ekf/innovations/{field}", t, v if hasattr(v, "__len__") else (v,))
        elif topic == "thrusters":
            add(f"{r}/thrusters/command", t, f["u"])
            add(f"{r}/thrusters/current", t, f["current_a"])
        elif topic == "status":
            add(f"{r}/battery", t, (f["battery_voltage_v"], f["battery_current_a"], f["battery_remaining"]))
            self._on_status(t, f)
        elif topic == "events":
            self._text(t, f["text"], LEVELS.get(f["severity"], "INFO"))
        elif topic in SENSOR_FIELDS:
            add(f"{r}/{topic}", t, _flat(f, SENSOR_FIELDS[topic]))

    def _text(self, t: float, text: str, level: str) -> None:
        rr.set_time(TIMELINE, duration=t, recording=self.rec)
        rr.log(f"{self.root}/events", rr.TextLog(text, level=level), recording=self.rec)

    def _on_status(self, t: float, f: dict) -> None:
        """Mode, arming and failsafe changes as text entries (the vehicle's own events say why)."""
        old, self._status = self._status, f
        if old is None:
            self._text(t, f"rov{self.sysid}: {MODES.get(f['mode'], f['mode'])}, "
                          f"{'armed' if f['armed'] else 'disarmed'}", "INFO")
            return
        if f["mode"] != old["mode"]:
            self._text(t, f"mode {MODES.get(old['mode'], old['mode'])} -> {MODES.get(f['mode'], f['mode'])}", "INFO")
        if f["armed"] != old["armed"]:
            self._text(t, "armed" if f["armed"] else "disarmed", "INFO")
        changed = int(f["failsafe"]) ^ int(old["failsafe"])
        for bit, name in enumerate(FAILSAFES):
            if changed >> bit & 1:
                on = int(f["failsafe"]) >> bit & 1
                self._text(t, f"failsafe {name} {'raised' if on else 'cleared'}", "WARN" if on else "INFO")
