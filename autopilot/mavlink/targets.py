"""Control messages: MANUAL_CONTROL, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT.

Interpreted as ArduSub does (ArduSub/GCS_Mavlink.cpp handle_message):
- MANUAL_CONTROL: x, y, r in -1000..1000, z in 0..1000 with 500 neutral and 1000 full *up*; we hand the
  autopilot normalised axes with z positive *down* (autopilot/hal.py PilotInput). INT16_MAX marks an
  axis as unused (MAVLink): it counts as centred.
- SET_POSITION_TARGET_*: type_mask chooses position, velocity or both (acceleration is ignored, as in
  ArduSub), plus yaw or yaw rate. Frames LOCAL_NED, LOCAL_OFFSET_NED (offset from the current
  position), BODY_NED and BODY_OFFSET_NED (x, y rotated by the current heading; BODY_NED positions are
  offsets too, as ArduPilot), BODY_FRD (as BODY_OFFSET_NED); global frames GLOBAL_INT (altitude above
  mean sea level) and GLOBAL_RELATIVE_ALT_INT (altitude relative to home = -depth).
- SET_ATTITUDE_TARGET: quaternion [w, x, y, z] and thrust (0.5 holds depth; ignored thrust means 0.5);
  an ignored attitude is refused (ArduSub needs it).
Each handler returns the autopilot's Result, or a Result(False, why) for a message it cannot use; the
endpoint turns refusals into STATUSTEXT (these messages have no ACK).
"""
from __future__ import annotations

import math

import numpy as np

from autopilot import hal
from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
INT16_MAX = 32767

POS_IGNORE = 0b111
Z_IGNORE = 0b100
VEL_IGNORE = 0b111 << 3
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
ATT_RATE_IGNORE = (1, 2, 4)
ATT_THRUST_IGNORE = 1 << 6
ATT_ATTITUDE_IGNORE = 1 << 7

LOCAL_FRAMES = {M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED,
                M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
BODY_FRAMES = {M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED, M.MAV_FRAME_BODY_FRD}
OFFSET_FRAMES = {M.MAV_FRAME_LOCAL_OFFSET_NED, M.MAV_FRAME_BODY_NED, M.MAV_FRAME_BODY_OFFSET_NED,
                 M.MAV_FRAME_BODY_FRD}
GLOBAL_FRAMES = {M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}


class Refused:
    """A refusal in the autopilot's Result shape (ok, reason)."""
    ok = False

    def __init__(self, reason: str):
        self.reason = reason


def _axis(v: int, scale: float, offset: float = 0.0) -> float:
    return 0.0 if v == INT16_MAX else (v - offset) / scale


def manual_control(ap, t: float, msg):
    pilot = hal.PilotInput(t=t, x=_axis(msg.x, 1000.0), y=_axis(msg.y, 1000.0),
                           z=-_axis(msg.z, 500.0, 500.0) if msg.z != INT16_MAX else 0.0,
                           r=_axis(msg.r, 1000.0), buttons=int(msg.buttons))
    return ap.set_pilot_input(pilot)


def _rotate_yaw(v: np.ndarray, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def _apply_target(ap, mask: int, position, velocity, yaw: float, yaw_rate: float, yaw_relative: bool):
    use_pos = (mask & POS_IGNORE) == 0
    use_vel = (mask & VEL_IGNORE) == 0
    yaw_target = None if mask & YAW_IGNORE else float(yaw)
    if yaw_target is not None and yaw_relative and math.isfinite(yaw_target):
        yaw_target = yaw_target + float(ap.estimate.euler[2])
    rate_target = None if mask & YAW_RATE_IGNORE else float(yaw_rate)
    if ap.mode.number == 2 and not mask & Z_IGNORE:
        # ALT_HOLD takes the target's depth (ArduSub does; BlueOS and rov-gcs send depth this way).
        return ap.set_depth_target(float(position[2]))
    if use_pos:
        return ap.set_guided_position(position, yaw=yaw_target, velocity_ned=velocity if use_vel else None,
                                      yaw_rate=rate_target)
    if use_vel:
        return ap.set_guided_velocity(velocity, yaw=yaw_target, yaw_rate=rate_target)
    if not mask & Z_IGNORE:             # a depth alone, outside ALT_HOLD: say which mode takes it (the whole
        return Refused("depth needs ALT_HOLD")      # STATUSTEXT is 50 characters: "position target refused: ...")
    return Refused("position target ignores both position and velocity")


def _used(ignore_bits: int, values) -> np.ndarray:
    """The three axes as floats, an ignored axis (its bit set in ignore_bits: x=1, y=2, z=4) as 0."""
    return np.array([0.0 if ignore_bits & (1 << i) else float(v) for i, v in enumerate(values)])


def _non_finite(msg, position):
    """A Refused for a used field that is NaN or infinite (MAVLink lets a sender mark a field unused with
    its type_mask bit, never with NaN), or None. position: the message's three position fields."""
    mask = msg.type_mask
    for name, shift, values in (("position", 0, position), ("velocity", 3, (msg.vx, msg.vy, msg.vz))):
        for i, v in enumerate(values):
            if not (mask >> shift) & (1 << i) and not math.isfinite(v):
                return Refused(f"{name} target must be finite")
    if not mask & YAW_IGNORE and not math.isfinite(msg.yaw):
        return Refused("yaw target must be finite")
    if not mask & YAW_RATE_IGNORE and not math.isfinite(msg.yaw_rate):
        return Refused("yaw rate target must be finite")
    return None


def set_position_target_local_ned(ap, msg):
    frame = msg.coordinate_frame
    if frame not in LOCAL_FRAMES:
        return Refused(f"SET_POSITION_TARGET_LOCAL_NED frame {frame} is not supported")
    est = ap.estimate
    refused = _non_finite(msg, (msg.x, msg.y, msg.z))
    if refused is not None:
        return refused
    # Ignored fields may hold anything (NaN, inf): zero them before the body-frame rotation, where
    # inf * 0 would make NaN (and numpy warn) in the axes that are used.
    position = _used(msg.type_mask & POS_IGNORE, (msg.x, msg.y, msg.z))
    velocity = _used((msg.type_mask & VEL_IGNORE) >> 3, (msg.vx, msg.vy, msg.vz))
    if frame in BODY_FRAMES:
        yaw = float(est.euler[2])
        position = _rotate_yaw(position, yaw)
        velocity = _rotate_yaw(velocity, yaw)
    if frame in OFFSET_FRAMES:
        position = position + est.position_ned
    return _apply_target(ap, msg.type_mask, position, velocity, msg.yaw, msg.yaw_rate,
                         yaw_relative=frame == M.MAV_FRAME_BODY_OFFSET_NED)


def set_position_target_global_int(ap, msg):
    frame = msg.coordinate_frame
    if frame not in GLOBAL_FRAMES:
        return Refused(f"SET_POSITION_TARGET_GLOBAL_INT frame {frame} is not supported")
    refused = _non_finite(msg, (0.0, 0.0, msg.alt))
    if refused is not None:
        return refused
    velocity = _used((msg.type_mask & VEL_IGNORE) >> 3, (msg.vx, msg.vy, msg.vz))
    position = np.full(3, np.nan)
    if not msg.type_mask & Z_IGNORE:
        alt_amsl = msg.alt + (ap.origin.alt_m if frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT else 0.0)
        position[2] = ap.origin.alt_m - alt_amsl                  # depth: the origin's altitude is the surface
        if (msg.type_mask & POS_IGNORE) == 0:
            try:
                position = ap.origin.ned_from_int(msg.lat_int, msg.lon_int, alt_amsl)
            except ValueError as exc:
                return Refused(str(exc))
    return _apply_target(ap, msg.type_mask, position, velocity, msg.yaw, msg.yaw_rate, yaw_relative=False)


def set_attitude_target(ap, msg):
    mask = msg.type_mask
    if mask & ATT_ATTITUDE_IGNORE:
        return Refused("SET_ATTITUDE_TARGET without an attitude is not supported")
    thrust = 0.5 if mask & ATT_THRUST_IGNORE else float(msg.thrust)
    if not all(math.isfinite(v) for v in msg.q) or not math.isfinite(thrust):
        return Refused("attitude target must be finite")
    body = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
    if any(not math.isfinite(r) for bit, r in zip(ATT_RATE_IGNORE, body) if not mask & bit):
        return Refused("attitude rate target must be finite")
    rates = [math.nan if mask & bit else float(r)
             for bit, r in zip(ATT_RATE_IGNORE, body)]
    body_rates = None if all(math.isnan(r) for r in rates) else np.array(rates)
    return ap.set_guided_attitude(np.array(msg.q, dtype=float), thrust, body_rates=body_rates)
