"""One parameter's definition: name, MAVLink type, default, range, units and meaning.

The model is ArduPilot's AP_Param var_info entry (name, type, default) together with the
@Range / @Units / @Values / @ReadOnly / @RebootRequired documentation tags, which ArduPilot keeps
in comments and we keep in the data so that the store can enforce them.

Every definition is checked when it is built (that is, when the module declaring it is imported):
a bad definition fails at once with ParamDefinitionError naming the parameter.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from enum import IntEnum
from numbers import Real
from typing import Mapping

from pymavlink.dialects.v20 import ardupilotmega as mavlink   # the one dialect the vehicle loads (the endpoint speaks it)

# ArduPilot names: upper case letters, digits and underscores, at most 16 characters
# (MAVLink PARAM_VALUE.param_id is char[16], not NUL-terminated when full).
NAME_MAX_LEN = 16
_NAME_RE = re.compile(r"[A-Z][A-Z0-9_]{0,15}\Z")


class ParamType(IntEnum):
    """The MAVLink MAV_PARAM_TYPE of a parameter (the number PARAM_VALUE.param_type carries)."""

    INT8 = mavlink.MAV_PARAM_TYPE_INT8
    INT16 = mavlink.MAV_PARAM_TYPE_INT16
    INT32 = mavlink.MAV_PARAM_TYPE_INT32
    REAL32 = mavlink.MAV_PARAM_TYPE_REAL32

    @property
    def is_integer(self) -> bool:
        return self is not ParamType.REAL32

    @property
    def c_range(self) -> tuple[float, float]:
        """The values the C type can hold (REAL32: the finite float32 range)."""
        return _C_RANGE[self]


_FLOAT32_MAX = 3.4028234663852886e38
_C_RANGE = {
    ParamType.INT8: (-(2**7), 2**7 - 1),
    ParamType.INT16: (-(2**15), 2**15 - 1),
    ParamType.INT32: (-(2**31), 2**31 - 1),
    ParamType.REAL32: (-_FLOAT32_MAX, _FLOAT32_MAX),
}


class ParamDefinitionError(ValueError):
    """A parameter definition is malformed (a programming error in a PARAMS table)."""


def _is_number(value: object) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class ParamDef:
    """A parameter's definition.

    name: ArduPilot style, upper case, <= 16 characters (e.g. "FS_GCS_TIMEOUT").
    type: ParamType (MAV_PARAM_TYPE); integer types hold Python ints, REAL32 holds floats.
    default, min, max: in `units`; min <= default <= max, and inside the C type's range.
    units: ArduPilot unit names ("s", "cm", "cm/s", "Hz", "V", "mAh", ...), "" when unitless.
    description: one or two sentences; what it does and what the values mean.
    read_only: only the autopilot writes it (Params.set(..., force=True)), e.g. STAT_BOOTCNT.
    reboot_required: a change takes effect at the next boot (e.g. FRAME_CONFIG).
    values: optional {value: label} map (ArduPilot's @Values). For integer types it is the
      complete set of allowed values (an enum): writes outside it are refused. For REAL32 the
      labels name notable values only (e.g. BARO_SPEC_GRAV 1.0 fresh, 1.024 salt).
    """

    name: str
    type: ParamType
    default: float
    min: float
    max: float
    units: str
    description: str
    read_only: bool = False
    reboot_required: bool = False
    values: Mapping[float, str] | None = field(default=None)

    def __post_init__(self) -> None:
        problem = self._problem()
        if problem:
            raise ParamDefinitionError(f"parameter {self.name!r}: {problem}")
        # Store integer figures as ints and real ones as floats, so reads need no conversion.
        cast = int if self.type.is_integer else float
        for attr in ("default", "min", "max"):
            object.__setattr__(self, attr, cast(getattr(self, attr)))
        if self.values is not None:
            object.__setattr__(self, "values", {cast(k): v for k, v in sorted(self.values.items())})

    def _problem(self) -> str | None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            return (f"name must be 1..{NAME_MAX_LEN} characters of A-Z, 0-9 and _, "
                    "starting with a letter")
        if not isinstance(self.type, ParamType):
            return f"type must be a ParamType, not {self.type!r}"
        for attr in ("default", "min", "max"):
            v = getattr(self, attr)
            if not _is_number(v) or not math.isfinite(v):
                return f"{attr} must be a finite number, not {v!r}"
            if self.type.is_integer and v != int(v):
                return f"{attr} {v!r} is not an integer but the type is {self.type.name}"
        lo, hi = self.type.c_range
        if not lo <= self.min <= self.max <= hi:
            return f"range {self.min}..{self.max} is empty or outside {self.type.name} ({lo}..{hi})"
        if not self.min <= self.default <= self.max:
            return f"default {self.default} is outside its range {self.min}..{self.max}"
        if not isinstance(self.units, str) or not isinstance(self.description, str):
            return "units and description must be strings"
        if not self.description.strip():
            return "description is empty"
        if self.values is not None:
            if not isinstance(self.values, Mapping) or not self.values:
                return "values must be a non-empty {value: label} mapping"
            for k, label in self.values.items():
                if not _is_number(k) or not self.min <= k <= self.max:
                    return f"values key {k!r} is not a number inside {self.min}..{self.max}"
                if self.type.is_integer and k != int(k):
                    return f"values key {k!r} is not an integer"
                if not isinstance(label, str) or not label.strip():
                    return f"values label for {k!r} is empty"
            if self.type.is_integer and self.default not in self.values:
                return f"default {self.default} is not one of its values {sorted(self.values)}"
        return None

    def check(self, value: object) -> int | float:
        """The value as this parameter stores it (int or float), or ValueError saying why not.

        Refused: non-numbers, NaN, infinities, fractions for integer types, anything outside
        min..max, and for integer enums anything that is not one of `values`. Nothing is clamped.
        read_only is not checked here (Params.set decides who may write).
        """
        if not _is_number(value):
            raise ValueError(f"{self.name}: {value!r} is not a number")
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{self.name}: {value!r} is not a finite number")
        if self.type.is_integer:
            if v != math.floor(v):
                raise ValueError(f"{self.name}: {value!r} is not an integer ({self.type.name})")
            v = int(value) if isinstance(value, int) else int(v)
        if not self.min <= v <= self.max:
            raise ValueError(f"{self.name}: {value!r} is outside its range {self.min!r}..{self.max!r}"
                             + (f" {self.units}" if self.units else ""))
        if self.type.is_integer and self.values is not None and v not in self.values:
            allowed = ", ".join(f"{k} {label}" for k, label in self.values.items())
            raise ValueError(f"{self.name}: {value!r} is not one of its values ({allowed})")
        return v
