"""`rov-gcs fault ...`: simulated faults as the parameter changes that cause them, ArduPilot SITL's way.

The simulated vehicle serves SIM_* parameters beside the autopilot's (sim/sitl/faults.py, docs/sim_parameters.md);
setting one over MAVLink injects the fault at once, and setting it back heals it. This module only turns a
command line into those parameter values; the client sets them (PARAM_SET, each echoed back).

    fault thruster N --off | --on | --scale X   SIM_ENGINE_FAIL bit N-1 (thruster 1 = bit 0), SIM_ENGINE_MUL
    fault dvl dropout | ok | bias VX VY VZ       SIM_DVL_DISABLE, SIM_DVL_VBIAS_X/_Y/_Z [m/s, body FRD]
    fault position dropout | ok | bias N E       SIM_GPS_DISABLE, SIM_POS_BIAS_N/_E [m]
    fault depth dropout | ok | bias D            SIM_BARO_DISABLE, SIM_DEPTH_BIAS [m]
    fault leak [--off]                           SIM_LEAK
    fault clear                                  every SIM_ fault parameter healthy
    fault show                                   their values
"""
from __future__ import annotations

# Every fault parameter's healthy value (tests/test_gcs_files.py holds this equal to sim/sitl/faults.py's).
HEALTHY = {"SIM_ENGINE_FAIL": 0, "SIM_ENGINE_MUL": 1.0, "SIM_DVL_DISABLE": 0, "SIM_DVL_VBIAS_X": 0.0,
           "SIM_DVL_VBIAS_Y": 0.0, "SIM_DVL_VBIAS_Z": 0.0, "SIM_GPS_DISABLE": 0, "SIM_POS_BIAS_N": 0.0,
           "SIM_POS_BIAS_E": 0.0, "SIM_BARO_DISABLE": 0, "SIM_DEPTH_BIAS": 0.0, "SIM_LEAK": 0}
SENSORS = {"dvl": ("SIM_DVL_DISABLE", ("SIM_DVL_VBIAS_X", "SIM_DVL_VBIAS_Y", "SIM_DVL_VBIAS_Z"), "VX VY VZ [m/s]"),
           "position": ("SIM_GPS_DISABLE", ("SIM_POS_BIAS_N", "SIM_POS_BIAS_E"), "N E [m]"),
           "depth": ("SIM_BARO_DISABLE", ("SIM_DEPTH_BIAS",), "D [m]")}
KINDS = ("thruster", *SENSORS, "leak", "clear", "show")
USAGE = ("fault thruster N --off|--on|--scale X | fault dvl|position|depth dropout|ok|bias VALUES... | "
         "fault leak [--off] | fault clear | fault show")


class FaultUsage(ValueError):
    """A fault command line that names no fault; str() is the one-line reason."""


def _numbers(values: list[str], n: int, what: str) -> list[float]:
    try:
        out = [float(v) for v in values]
    except ValueError:
        out = []
    if len(out) != n:
        raise FaultUsage(f"{what} needs {n} number{'s' if n > 1 else ''}, got {' '.join(values) or 'none'}")
    return out


def changes(kind: str, args: list[str], current: dict[str, float], off: bool = False, on: bool = False,
            scale: float | None = None) -> dict[str, float]:
    """The SIM_ parameter values a fault command sets, given the vehicle's current values (for the thruster
    mask). FaultUsage for a command line that does not name a fault."""
    if kind == "clear":
        return {n: v for n, v in HEALTHY.items() if n in current}
    if kind == "leak":
        if args:
            raise FaultUsage("usage: fault leak [--off]")
        return {"SIM_LEAK": 0 if off else 1}
    if kind == "thruster":
        if len(args) != 1 or not args[0].isdigit() or not 1 <= int(args[0]) <= 31:
            raise FaultUsage("usage: fault thruster N --off|--on|--scale X (N: the thruster's number, 1..)")
        if sum((off, on, scale is not None)) > 1:
            raise FaultUsage("fault thruster: one of --off, --on, --scale")
        bit = 1 << (int(args[0]) - 1)
        mask = int(current.get("SIM_ENGINE_FAIL", 0))
        if on:
            mask &= ~bit
            return {"SIM_ENGINE_FAIL": mask, **({"SIM_ENGINE_MUL": 1.0} if mask == 0 else {})}
        if scale is not None and not 0.0 <= scale <= 1.0:
            raise FaultUsage(f"fault thruster --scale must be in 0..1, got {scale:g}")
        # One multiplier for every failed thruster (ArduPilot SITL's SIM_ENGINE_MUL).
        return {"SIM_ENGINE_FAIL": mask | bit, "SIM_ENGINE_MUL": 0.0 if scale is None else scale}
    if kind in SENSORS:
        disable, biases, units = SENSORS[kind]
        what = args[0] if args else ""
        if what in ("dropout", "ok") and len(args) == 1:
            return {disable: 1 if what == "dropout" else 0}
        if what == "bias":
            return dict(zip(biases, _numbers(args[1:], len(biases), f"fault {kind} bias")))
        raise FaultUsage(f"usage: fault {kind} dropout | ok | bias {units}")
    raise FaultUsage(f"unknown fault {kind!r} (one of {', '.join(KINDS)}): {USAGE}")
