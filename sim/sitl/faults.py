"""Fault injection through parameters, as ArduPilot SITL's SIM_* parameters: set them over MAVLink (`rov-gcs
param set SIM_LEAK 1`, MAVProxy `param set SIM_ENGINE_MUL 0`) and the plant gets the fault at once.

They live in the vehicle's parameter list (sitl_definitions adds them to the autopilot's registry, as ArduPilot
SITL serves its SIM_ parameters beside the firmware's), are persisted in its store like any other (as in
ArduPilot: a fault left set is still set after a restart, and the console says so at start-up), and are applied
through the plant's own fault API: a sensor's inject("stop") / inject(("bias", value, field)) and Plant.leaking;
a failed thruster's command is scaled in the bridge before it reaches the plant (ArduPilot SITL scales the motor
output the same way). The autopilot never reads them.

| parameter | ArduPilot SITL | fault |
|---|---|---|
| SIM_ENGINE_FAIL, SIM_ENGINE_MUL | same names | thrusters in the mask (bit 0 = thruster 1) get SIM_ENGINE_MUL times their command |
| SIM_DVL_DISABLE | (none; cf. SIM_GPS_DISABLE) | the DVL stops reporting |
| SIM_DVL_VBIAS_X/_Y/_Z | (none) | bias on the DVL's body FRD velocity [m/s] |
| SIM_GPS_DISABLE | same name | the position fix stops |
| SIM_POS_BIAS_N/_E | cf. SIM_GPS_GLITCH_X/Y | bias on the position fix, NED [m] |
| SIM_BARO_DISABLE | same name | the pressure (depth) sensor stops |
| SIM_DEPTH_BIAS | cf. SIM_BARO_DRIFT | bias on the depth the pressure sensor reads [m], as pressure rho g d |
| SIM_LEAK | (none) | water in the enclosure: the leak detector trips |
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from autopilot.params.definition import ParamDef, ParamType

INT8, INT32, REAL32 = ParamType.INT8, ParamType.INT32, ParamType.REAL32
_OFF_ON = {0: "Healthy", 1: "Failed"}

def _fault(name: str, type_: ParamType, maximum: float, units: str, description: str, minimum: float = 0.0,
           default: float = 0.0, **kw) -> ParamDef:
    return ParamDef(name=name, type=type_, default=default, min=minimum, max=maximum, units=units,
                    description="SITL fault: " + description, **kw)


PARAMS: tuple[ParamDef, ...] = (
    _fault("SIM_ENGINE_FAIL", INT32, 255, "", "bitmask of the thrusters (bit 0 = thruster 1) whose command "
           "SIM_ENGINE_MUL scales (ArduPilot SITL's engine fail mask). Bits past the vehicle's thrusters are ignored."),
    _fault("SIM_ENGINE_MUL", REAL32, 1.0, "", "command multiplier of the thrusters in SIM_ENGINE_FAIL: 0 dead, "
           "1 healthy.", default=1.0),
    _fault("SIM_DVL_DISABLE", INT8, 1, "", "1 stops the DVL (dropout).", values=_OFF_ON),
    _fault("SIM_DVL_VBIAS_X", REAL32, 2.0, "m/s", "bias on the DVL's forward velocity.", minimum=-2.0),
    _fault("SIM_DVL_VBIAS_Y", REAL32, 2.0, "m/s", "bias on the DVL's starboard velocity.", minimum=-2.0),
    _fault("SIM_DVL_VBIAS_Z", REAL32, 2.0, "m/s", "bias on the DVL's downward velocity.", minimum=-2.0),
    _fault("SIM_GPS_DISABLE", INT8, 1, "", "1 stops the position fix (ArduPilot SITL's SIM_GPS_DISABLE).",
           values=_OFF_ON),
    _fault("SIM_POS_BIAS_N", REAL32, 100.0, "m", "bias on the position fix, north.", minimum=-100.0),
    _fault("SIM_POS_BIAS_E", REAL32, 100.0, "m", "bias on the position fix, east.", minimum=-100.0),
    _fault("SIM_BARO_DISABLE", INT8, 1, "", "1 stops the pressure (depth) sensor (ArduPilot SITL's "
           "SIM_BARO_DISABLE).", values=_OFF_ON),
    _fault("SIM_DEPTH_BIAS", REAL32, 20.0, "m", "bias on the depth the pressure sensor reads (added as pressure "
           "rho g bias).", minimum=-20.0),
    _fault("SIM_LEAK", INT8, 1, "", "1 floods the enclosure: the leak detector trips.",
           values={0: "Dry", 1: "Leaking"}),
)
NAMES = tuple(d.name for d in PARAMS)
DEFAULTS = {d.name: d.default for d in PARAMS}

# sensor -> (its disable parameter, the field its bias parameters load, those parameters)
_SENSORS = {"dvl": ("SIM_DVL_DISABLE", "velocity", ("SIM_DVL_VBIAS_X", "SIM_DVL_VBIAS_Y", "SIM_DVL_VBIAS_Z")),
            "position": ("SIM_GPS_DISABLE", "position_ned", ("SIM_POS_BIAS_N", "SIM_POS_BIAS_E")),
            "pressure": ("SIM_BARO_DISABLE", "pressure_pa", ("SIM_DEPTH_BIAS",))}


class FaultInjector:
    """Keeps the plant's faults equal to the SIM_ parameters of a SimulatedVehicle, across reboots."""

    def __init__(self, vehicle) -> None:
        self.vehicle = vehicle
        vehicle.reboot_hooks.append(lambda v: self.adopt())
        self.adopt()

    def adopt(self) -> None:
        """The (new) parameters: apply every SIM_ value and follow their changes."""
        params = self.vehicle.params
        params.subscribe(lambda name, value: self.apply(name), NAMES)
        for name in ("SIM_ENGINE_FAIL", "SIM_LEAK", *_SENSORS):
            self.apply(name)

    def active(self) -> dict[str, float]:
        """The SIM_ parameters away from their defaults (the faults in force)."""
        params = self.vehicle.params
        return {n: params[n] for n in NAMES if params[n] != DEFAULTS[n]}

    def apply(self, name: str) -> None:
        v, p = self.vehicle, self.vehicle.params
        if name in ("SIM_ENGINE_FAIL", "SIM_ENGINE_MUL"):
            n = len(v.model.thrusters)
            mask, mul = int(p["SIM_ENGINE_FAIL"]), float(p["SIM_ENGINE_MUL"])
            scale = np.array([mul if mask >> i & 1 else 1.0 for i in range(n)])
            v.thrust_scale = None if np.all(scale == 1.0) else scale
        elif name == "SIM_LEAK":
            v.plant.leaking = bool(p["SIM_LEAK"])
        else:
            sensor = name if name in _SENSORS else next(s for s, (off, _, bias) in _SENSORS.items()
                                                        if name == off or name in bias)
            self._apply_sensor(sensor)

    def _apply_sensor(self, sensor: str) -> None:
        """A sensor's fault state from scratch (its fault API holds one stop and one bias at a time)."""
        v, p = self.vehicle, self.vehicle.params
        off, field, bias_names = _SENSORS[sensor]
        target = v.plant.sensors[sensor]
        target.clear_fault()
        if p[off]:
            target.inject("stop")
        bias = [float(p[b]) for b in bias_names]
        if any(bias):
            if sensor == "pressure":
                value = bias[0] * v.model.rho * v.model.g           # depth bias [m] as hydrostatic pressure
            else:
                value = np.array(bias + [0.0] * (3 - len(bias)))    # position: N, E, D=0
            target.inject(("bias", value, field))


DOCS_PATH = Path(__file__).resolve().parents[2] / "docs" / "sim_parameters.md"
REGENERATE = ".venv/bin/python -m sim.sitl.faults"


def reference_markdown() -> str:
    """docs/sim_parameters.md: the module's table of faults, then the parameters in the reference's format."""
    from autopilot.params.docs import table
    intro = __doc__.split("\n\n", 1)[1].strip()
    return "\n".join(["# SITL fault-injection parameters (SIM_*)", "",
                      f"Generated from `sim/sitl/faults.py` by `{REGENERATE}`; do not edit by hand. The autopilot's "
                      "own parameters are in [parameters.md](parameters.md).", "", intro, ""]
                     + table(sorted(PARAMS, key=lambda d: d.name)) + [""])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Write (or --check) docs/sim_parameters.md.")
    parser.add_argument("--check", action="store_true", help="exit 1 if the file is out of date")
    args = parser.parse_args(argv)
    text = reference_markdown()
    current = DOCS_PATH.read_text(encoding="utf-8") if DOCS_PATH.exists() else None
    if current == text:
        return 0
    if args.check:
        print(f"out of date: docs/sim_parameters.md; run {REGENERATE}")
        return 1
    DOCS_PATH.write_text(text, encoding="utf-8")
    print("wrote docs/sim_parameters.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
