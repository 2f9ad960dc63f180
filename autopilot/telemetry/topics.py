"""The telemetry topics and their schemas: the one table that the publisher, the tests and docs/telemetry.md share.

Every topic is published under the key expression `rov/<sysid>/<name>`. Its payload is the frame of
`encoding.py` (a 24-byte header, then `n_values` little-endian float64 values, then UTF-8 text for text
topics). The values are the topic's fields, flattened in the order listed here; a field of `size` k
takes k consecutive values. A field of size `N` (VARIABLE) takes N values where N is the same for every
variable field of the topic and follows from the frame: N = (n_values - fixed values) / variable fields
(the thrusters topic: N = number of thrusters).

Integers and booleans travel as float64 too (exact up to 2**53; booleans are 0.0 / 1.0) so that every
payload is one numpy.frombuffer away from an array; `kind` says how a decoder should present them.
Conventions: SI units, radians, earth frame NED, body frame FRD, time = simulated seconds.

`docs/telemetry.md` embeds `markdown()` verbatim; tests/test_zenoh_telemetry.py checks they agree.
"""
from __future__ import annotations

from dataclasses import dataclass

VARIABLE = 0
"""Size of a field whose length is given by the frame (number of thrusters)."""

KINDS = ("float", "int", "bool")

DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
"""Controller degrees of freedom: one control/<dof> topic each, in Fossen's order (surge .. yaw)."""

ESTIMATE_FLAGS = ("attitude_ok", "velocity_ok", "depth_ok", "horiz_pos_ok")
"""Bit i of estimate.flags is set when ESTIMATE_FLAGS[i] holds."""

FAILSAFE_BITS = ("gcs", "ekf", "depth_sensor", "leak", "battery")
"""Bit i of status.failsafe is set while the failsafe FAILSAFE_BITS[i] is active."""


@dataclass(frozen=True, slots=True)
class Field:
    """One named group of consecutive float64 values in a frame."""
    name: str
    size: int
    unit: str
    description: str
    kind: str = "float"


@dataclass(frozen=True, slots=True)
class Topic:
    """A telemetry topic: key suffix, schema id (carried in every frame), default rate, fields.

    rate_hz: the most frames per second of simulated time the publisher sends (0 = every frame, never
      rate-limited: events must not be lost).
    text: True when the frame ends with a UTF-8 text after the values (events).
    """
    name: str
    schema_id: int
    rate_hz: float
    fields: tuple[Field, ...]
    description: str
    text: bool = False

    @property
    def fixed_size(self) -> int:
        """Number of values taken by the fixed-size fields."""
        return sum(f.size for f in self.fields)

    @property
    def variable_fields(self) -> int:
        """Number of fields of VARIABLE size."""
        return sum(1 for f in self.fields if f.size == VARIABLE)

    def n_values(self, n_variable: int = 0) -> int:
        """Values in a frame whose variable fields hold n_variable values each."""
        return self.fixed_size + self.variable_fields * n_variable

    def variable_length(self, n_values: int) -> int:
        """N from a frame's value count; ValueError when the count cannot belong to this topic."""
        extra = n_values - self.fixed_size
        k = self.variable_fields
        if k == 0:
            if extra != 0:
                raise ValueError(f"topic {self.name!r} takes {self.fixed_size} values, got {n_values}")
            return 0
        if extra < 0 or extra % k:
            raise ValueError(f"topic {self.name!r} takes {self.fixed_size} + {k}*N values, got {n_values}")
        return extra // k


def _f(name: str, size: int, unit: str, description: str, kind: str = "float") -> Field:
    return Field(name, size, unit, description, kind)


_EULER = "zyx Euler angles phi, theta, psi"


def _control(dof: str, schema_id: int) -> Topic:
    linear = dof in ("x", "y", "z")
    unit, out = ("m", "N") if linear else ("rad", "N m")
    return Topic(
        f"control/{dof}", schema_id, 50.0, (
            _f("setpoint", 1, unit, f"target of the {dof} loop (NED position for x, y, z; Euler angle for roll, pitch, yaw)"),
            _f("measurement", 1, unit, "the estimate the loop compares against the set-point"),
            _f("error", 1, unit, "setpoint - measurement (angles wrapped to [-pi, pi])"),
            _f("p", 1, out, "proportional term of the output"),
            _f("i", 1, out, "integrator term of the output"),
            _f("d", 1, out, "derivative term of the output"),
            _f("ff", 1, out, "feed-forward term of the output"),
            _f("output", 1, out, f"the loop's wrench component (body FRD {'force' if linear else 'moment'}), after limits"),
        ), f"The {dof} controller: set-point, measurement, error and the PID terms (nan when the loop is inactive).")


TOPICS: tuple[Topic, ...] = (
    Topic("truth", 1, 50.0, (
        _f("eta", 6, "m, rad", f"true pose: NED position x, y, z then {_EULER} (Fossen eta)"),
        _f("nu", 6, "m/s, rad/s", "true body FRD velocity u, v, w then angular rate p, q, r (Fossen nu)"),
        _f("nu_dot", 6, "m/s^2, rad/s^2", "time derivative of nu, body FRD"),
        _f("current_ned", 3, "m/s", "water current velocity at the vehicle, NED"),
    ), "The simulator's true state (SITL only; a real vehicle has no such topic)."),
    Topic("sensors/imu", 2, 200.0, (
        _f("gyro", 3, "rad/s", "angular rate, body FRD"),
        _f("accel", 3, "m/s^2", "specific force (about -9.8 on z when level at rest), body FRD"),
        _f("dt", 1, "s", "sampling interval the reading represents"),
    ), "Each IMU sample (up to the rate; time = the sample's time)."),
    Topic("sensors/mag", 3, 50.0, (
        _f("field", 3, "gauss", "Earth's magnetic field, body FRD"),
    ), "Magnetometer samples."),
    Topic("sensors/pressure", 4, 50.0, (
        _f("pressure_pa", 1, "Pa", "absolute external pressure"),
        _f("temperature_c", 1, "degC", "water temperature"),
    ), "External (depth) pressure sensor samples."),
    Topic("sensors/dvl", 5, 30.0, (
        _f("velocity", 3, "m/s", "velocity over the sea floor, body FRD (meaningful only when valid)"),
        _f("altitude_m", 1, "m", "distance to the sea floor (nan when unknown)"),
        _f("valid", 1, "", "bottom lock", "bool"),
    ), "Doppler velocity log samples."),
    Topic("sensors/position", 6, 5.0, (
        _f("position_ned", 3, "m", "acoustic position fix relative to the origin, NED"),
        _f("std_m", 1, "m", "one-sigma horizontal accuracy reported by the device"),
    ), "Acoustic position fixes; time = the fix's time of validity (it arrives later)."),
    Topic("sensors/battery", 7, 10.0, (
        _f("voltage_v", 1, "V", "pack voltage"),
        _f("current_a", 1, "A", "current drawn"),
        _f("consumed_ah", 1, "A h", "charge consumed"),
    ), "Power monitor samples."),
    Topic("sensors/leak", 8, 10.0, (
        _f("leak", 1, "", "water detected inside the enclosure", "bool"),
    ), "Leak detector samples."),
    Topic("estimate", 9, 50.0, (
        _f("eta", 6, "m, rad", f"estimated NED position then {_EULER}"),
        _f("nu", 6, "m/s, rad/s", "estimated body FRD velocity then angular rate"),
        _f("gyro_bias", 3, "rad/s", "estimated gyro bias, body FRD"),
        _f("accel_bias", 3, "m/s^2", "estimated accelerometer bias, body FRD"),
        _f("position_std", 3, "m", "one-sigma of the NED position (square root of the covariance diagonal)"),
        _f("velocity_std", 3, "m/s", "one-sigma of the NED velocity"),
        _f("attitude_std", 3, "rad", "one-sigma of roll, pitch, yaw"),
        _f("test_ratios", 4, "", "innovation test ratios velocity, position, height, mag (> 1 means rejected)"),
        _f("flags", 1, "", "bit mask: bit 0 attitude_ok, 1 velocity_ok, 2 depth_ok, 3 horiz_pos_ok", "int"),
    ), "The EKF estimate with its covariance summary and innovation checks."),
    Topic("innovations", 20, 50.0, (
        _f("velocity", 3, "m/s", "DVL velocity innovation (measured - predicted), body FRD"),
        _f("position", 2, "m", "position-fix innovation, north and east"),
        _f("height", 1, "m", "depth innovation, down"),
        _f("mag", 1, "rad", "magnetometer heading innovation"),
    ), "The EKF's raw innovations: each aiding sensor's last reading minus the filter's prediction of it, "
       "whether it passed its gate or not (nan before the first)."),
    *(_control(dof, 10 + i) for i, dof in enumerate(DOFS)),
    Topic("control/tau", 16, 50.0, (
        _f("tau_command", 6, "N, N m", "wrench the controller asks for: X, Y, Z, K, M, N, body FRD (Fossen tau)"),
        _f("tau_delivered", 6, "N, N m", "wrench the thrusters actually produce (configuration matrix times thrust)"),
    ), "Commanded against delivered wrench (allocation and saturation losses show as their difference)."),
    Topic("thrusters", 17, 50.0, (
        _f("u", VARIABLE, "", "command per thruster, normalised to [-1, 1] (PWM 1100..1900 us)"),
        _f("thrust_n", VARIABLE, "N", "thrust each thruster produces"),
        _f("current_a", VARIABLE, "A", "current each thruster draws"),
    ), "Per-thruster command, thrust and current; N = number of thrusters = n_values / 3."),
    Topic("status", 18, 10.0, (
        _f("mode", 1, "", "ArduSub custom_mode number (0 STABILIZE, 2 ALT_HOLD, 3 AUTO, 4 GUIDED, 19 MANUAL, ...)", "int"),
        _f("armed", 1, "", "motors armed", "bool"),
        _f("system_status", 1, "", "MAV_STATE (3 STANDBY, 4 ACTIVE, 5 CRITICAL, ...)", "int"),
        _f("failsafe", 1, "", "bit mask: bit 0 gcs, 1 ekf, 2 depth_sensor, 3 leak, 4 battery", "int"),
        _f("battery_voltage_v", 1, "V", "pack voltage"),
        _f("battery_current_a", 1, "A", "current drawn"),
        _f("battery_remaining", 1, "%", "remaining capacity, 0..100 (nan when unknown)"),
    ), "Mode, arming, failsafes and battery, the vehicle's headline state."),
    Topic("events", 19, 0.0, (
        _f("severity", 1, "", "MAV_SEVERITY: 0 emergency .. 7 debug (2 critical, 4 warning, 6 info)", "int"),
    ), "Every event (STATUSTEXT-like), never rate-limited; the text follows the values.", text=True),
)

BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}
BY_SCHEMA_ID: dict[int, Topic] = {t.schema_id: t for t in TOPICS}
assert len(BY_NAME) == len(BY_SCHEMA_ID) == len(TOPICS), "topic names and schema ids must be unique"


def topic(name: str) -> Topic:
    """The topic called name (e.g. 'sensors/imu'); ValueError naming the known topics otherwise."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown telemetry topic {name!r}; known: {', '.join(BY_NAME)}") from None


def key(sysid: int, name: str) -> str:
    """The zenoh key expression of a topic, e.g. key(1, 'control/z') == 'rov/1/control/z'."""
    return f"rov/{sysid}/{topic(name).name}"


BUNDLE_PREFIX = "rov-bundle"
"""The bundle key is `rov-bundle/<sysid>`: outside `rov/<sysid>/**`, so a subscriber to every topic key does not
also receive the same frames bundled (docs/telemetry.md, "The bundle")."""


def bundle_key(sysid: int) -> str:
    return f"{BUNDLE_PREFIX}/{sysid}"


def markdown() -> str:
    """The topic tables of docs/telemetry.md, rendered from TOPICS (index = position of the field's first value)."""
    lines = ["| key (under `rov/<sysid>/`) | schema id | rate (Hz) | values | meaning |",
             "|---|---|---|---|---|"]
    for t in TOPICS:
        rate = "every frame" if t.rate_hz == 0 else f"{t.rate_hz:g}"
        count = str(t.fixed_size)
        if t.variable_fields:
            count = f"{t.variable_fields}N" if not t.fixed_size else f"{count} + {t.variable_fields}N"
        lines.append(f"| `{t.name}` | {t.schema_id} | {rate} | {count}{' + text' if t.text else ''} | {t.description} |")
    for t in TOPICS:
        lines += ["", f"### `rov/<sysid>/{t.name}` (schema {t.schema_id})", "",
                  "| index | field | values | type | unit | meaning |", "|---|---|---|---|---|---|"]
        index, n_var = 0, 0
        for f in t.fields:
            at = str(index) if not n_var else (f"{n_var}N" if index == 0 else f"{index} + {n_var}N")
            size = "N" if f.size == VARIABLE else str(f.size)
            lines.append(f"| {at} | `{f.name}` | {size} | {f.kind} | {f.unit} | {f.description} |")
            index += f.size
            n_var += f.size == VARIABLE
        if t.text:
            lines.append("| after the values | `text` | rest of the payload | UTF-8 | | the event's message |")
    return "\n".join(lines) + "\n"
