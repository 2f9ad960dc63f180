"""Builds each telemetry message from the autopilot's state, as ArduSub fills them (ArduSub/GCS_Mavlink.cpp,
GCS_MAVLINK/GCS_Common.cpp).

`BUILDERS[msg_id](ap, t) -> (message class, constructor values) or None` where `ap` is the Autopilot and
`t` the simulated time since boot [s]; None means "nothing honest to send yet" (e.g. no IMU sample
received). The streams send the values as they are (FrameEncoder.encode_values: no message object per
frame); `build(msg_id, ap, t)` makes the pymavlink message, for requests. Units on the wire are
MAVLink's: time_boot_ms from simulated time, angles rad (ATTITUDE) or cdeg (hdg), positions mm / 1e-7 deg,
speeds cm/s; NED frames, depth = -altitude.

Raw sensor messages (RAW_IMU, SCALED_IMU, SCALED_PRESSURE2) need the last HAL sample of each kind, read
from `ap.last_samples` (a dict of class name -> sample) when the autopilot offers it; without it they are
not sent rather than made up.
"""
from __future__ import annotations

import math
import time

import numpy as np

from autopilot import hal
from autopilot.rotations import quat_from_euler
from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink
G0 = 9.80665                      # m/s^2 per g: RAW_IMU accelerations are in milli-g
FLIGHT_SW_VERSION = (4, 5, 0, 255)    # major, minor, patch, FIRMWARE_VERSION_TYPE_OFFICIAL (255)
SW_NAME_HASH = b"rovsitl\x00"          # flight_custom_version: 8 bytes (ArduPilot puts its git hash here)
UINT16_MAX = 65535

# Modes in which ArduSub sets MAV_MODE_FLAG_GUIDED_ENABLED (ArduSub/GCS_Mavlink.cpp base_mode()).
GUIDED_MODES = frozenset({3, 4, 7, 16})

# What we really support, announced in AUTOPILOT_VERSION.capabilities.
CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | M.MAV_PROTOCOL_CAPABILITY_FTP | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2)

# SYS_STATUS sensor bits (ArduSub MAVLINK_SENSOR_PRESENT_DEFAULT plus depth, mag and battery).
SENSORS_PRESENT = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                   | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | M.MAV_SYS_STATUS_AHRS | M.MAV_SYS_STATUS_SENSOR_BATTERY | M.MAV_SYS_STATUS_PREARM_CHECK)
DEPTH_MODES = frozenset({2, 3, 4, 7, 9, 16})    # modes with depth (and position) control on
SENSOR_STALE_S = 1.0


def boot_ms(t: float) -> int:
    """time_boot_ms (uint32) from simulated seconds since boot."""
    return int(t * 1000.0) & 0xFFFFFFFF


def boot_us(t: float) -> int:
    return int(t * 1e6)


def _finite(v: float, default: float = 0.0) -> float:
    return float(v) if math.isfinite(v) else default


def _cdeg(angle_rad: float) -> int:
    return int(round(math.degrees(angle_rad) * 100.0)) % 36000


def base_mode(ap) -> int:
    mode = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
            | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
    if ap.mode.number in GUIDED_MODES:
        mode |= M.MAV_MODE_FLAG_GUIDED_ENABLED
    if ap.armed:
        mode |= M.MAV_MODE_FLAG_SAFETY_ARMED
    return mode


def heartbeat(ap, t):
    return M.MAVLink_heartbeat_message, (M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode(ap),
                                         ap.mode.number, ap.system_status, 3)


def autopilot_version(ap, t, system: int):
    major, minor, patch, kind = FLIGHT_SW_VERSION
    version = (major << 24) | (minor << 16) | (patch << 8) | kind
    return M.MAVLink_autopilot_version_message(CAPABILITIES, version, 0, 0, 0, SW_NAME_HASH, b"\x00" * 8,
                                               b"\x00" * 8, 0, 0, system, [0] * 18)


def _samples(ap) -> dict:
    return getattr(ap, "last_samples", None) or {}


def _battery_remaining(ap) -> int:
    capacity_mah = ap.params["BATT_CAPACITY"]
    if capacity_mah <= 0 or not math.isfinite(ap.battery.consumed_ah):
        return -1
    return int(max(0.0, min(100.0, 100.0 * (1.0 - ap.battery.consumed_ah * 1000.0 / capacity_mah))))


def sys_status(ap, t):
    est = ap.estimate
    enabled = SENSORS_PRESENT & ~(M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                                  | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
    if ap.mode.number in DEPTH_MODES:
        enabled |= M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    if ap.armed:
        enabled |= M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    # ArduPilot reports a geofence that has not failed as healthy even when absent (GCS_MAVLINK::
    # update_sensor_status_flags); without the bit MAVProxy announces "fence breach".
    health = SENSORS_PRESENT | M.MAV_SYS_STATUS_GEOFENCE
    if ap.prearm_failure():       # ArduPilot: PREARM_CHECK healthy when arming would pass (MAVSDK is_armable)
        health &= ~M.MAV_SYS_STATUS_PREARM_CHECK
    for bits, kind in ((M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL, "ImuSample"),
                       (M.MAV_SYS_STATUS_SENSOR_3D_MAG, "MagSample"),
                       (M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, "PressureSample"),
                       (M.MAV_SYS_STATUS_SENSOR_BATTERY, "BatterySample")):
        if not ap.sensor_age(kind) <= SENSOR_STALE_S:
            health &= ~bits
    if not est.attitude_ok:
        health &= ~M.MAV_SYS_STATUS_AHRS
    voltage = ap.battery.voltage_v
    voltage_mv = int(voltage * 1000.0) if math.isfinite(voltage) else UINT16_MAX
    current_ca = int(ap.battery.current_a * 100.0) if math.isfinite(ap.battery.current_a) else -1
    return M.MAVLink_sys_status_message, (SENSORS_PRESENT, enabled, health, 0, min(voltage_mv, UINT16_MAX),
                                          max(-1, min(current_ca, 32767)), _battery_remaining(ap), 0, 0, 0, 0, 0,
                                          0)


def system_time(ap, t):
    return M.MAVLink_system_time_message, (int(time.time() * 1e6), boot_ms(t))


def attitude(ap, t):
    est = ap.estimate
    return M.MAVLink_attitude_message, (boot_ms(t), *est.euler.tolist(), *est.omega_body.tolist())


_NO_REPR_OFFSET = (0.0, 0.0, 0.0, 0.0)


def attitude_quaternion(ap, t):
    est = ap.estimate
    return M.MAVLink_attitude_quaternion_message, (boot_ms(t), *est.quaternion.tolist(), *est.omega_body.tolist(),
                                                   _NO_REPR_OFFSET)


def local_position_ned(ap, t):
    est = ap.estimate
    return M.MAVLink_local_position_ned_message, (boot_ms(t), *est.position_ned.tolist(),
                                                  *est.velocity_ned.tolist())


def global_position_int(ap, t):
    est = ap.estimate
    p = est.position_ned
    x, y, z = p.tolist()
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return None
    lat, lon, alt_m = ap.origin.int_from_ned(p)
    vx, vy, vz = est.velocity_ned.tolist()
    return M.MAVLink_global_position_int_message, (
        boot_ms(t), lat, lon, int(round(alt_m * 1000.0)), int(round(-z * 1000.0)),
        int(round(vx * 100.0)), int(round(vy * 100.0)), int(round(vz * 100.0)), _cdeg(float(est.euler[2])))


def vfr_hud(ap, t):
    est = ap.estimate
    vn, ve, vd = est.velocity_ned.tolist()
    speed = math.hypot(vn, ve)
    heading = int(round(math.degrees(est.euler[2]))) % 360
    # ArduSub reports motors.get_throttle(); ours: the largest thruster command, percent.
    u = ap.last_command.u
    throttle = int(round(100.0 * max(map(abs, u.tolist())))) if ap.last_command.armed and len(u) else 0
    return M.MAVLink_vfr_hud_message, (speed, speed, heading, throttle, -float(est.position_ned[2]), -vd)


def scaled_pressure2(ap, t):
    s = _samples(ap).get("PressureSample")
    if s is None:
        return None
    return M.MAVLink_scaled_pressure2_message, (boot_ms(s.t), s.pressure_pa / 100.0, 0.0,
                                                int(round(s.temperature_c * 100.0)), 0)


def _int16(v: float) -> int:
    return int(max(-32768, min(32767, round(v)))) if math.isfinite(v) else 0


_imu_cache: list = [None, None, None]     # (imu sample, mag sample, fields): RAW_IMU and SCALED_IMU share one


def _imu_fields(ap):
    samples = _samples(ap)
    imu = samples.get("ImuSample")
    if imu is None:
        return None
    mag_sample = samples.get("MagSample")
    if _imu_cache[0] is imu and _imu_cache[1] is mag_sample:
        return imu, _imu_cache[2]
    acc = [a / G0 * 1000.0 for a in np.asarray(imu.accel, float).tolist()]          # milli-g
    gyro = [w * 1000.0 for w in np.asarray(imu.gyro, float).tolist()]              # mrad/s
    mag = [b * 1000.0 for b in np.asarray(mag_sample.field, float).tolist()] if mag_sample is not None \
        else [0.0, 0.0, 0.0]                                                          # mgauss
    fields = [_int16(v) for v in (*acc, *gyro, *mag)]
    _imu_cache[:] = [imu, mag_sample, fields]
    return imu, fields


def raw_imu(ap, t):
    fields = _imu_fields(ap)
    if fields is None:
        return None
    imu, values = fields
    return M.MAVLink_raw_imu_message, (boot_us(imu.t), *values, 0, 0)


def scaled_imu(ap, t):
    fields = _imu_fields(ap)
    if fields is None:
        return None
    imu, values = fields
    return M.MAVLink_scaled_imu_message, (boot_ms(imu.t), *values, 0)


def servo_output_raw(ap, t):
    cmd = ap.last_command
    u = cmd.u[:16].tolist()
    pwm = [hal.pwm_from_command(x) for x in u] if cmd.armed else [hal.pwm_from_command(0.0)] * len(u)
    pwm += [0] * (16 - len(pwm))
    return M.MAVLink_servo_output_raw_message, (boot_us(t) & 0xFFFFFFFF, 0, *pwm)


def ekf_status_report(ap, t):
    est = ap.estimate
    flags = 0
    if est.attitude_ok:
        flags |= M.EKF_ATTITUDE
    if est.velocity_ok:
        flags |= M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT
    if est.horiz_pos_ok:
        flags |= M.EKF_POS_HORIZ_REL | M.EKF_POS_HORIZ_ABS | M.EKF_PRED_POS_HORIZ_REL | M.EKF_PRED_POS_HORIZ_ABS
    if est.depth_ok:
        flags |= M.EKF_POS_VERT_ABS
    if est.attitude_ok and not est.horiz_pos_ok:
        flags |= M.EKF_CONST_POS_MODE
    return M.MAVLink_ekf_status_report_message, (flags, _finite(est.velocity_test_ratio),
                                                 _finite(est.position_test_ratio), _finite(est.height_test_ratio),
                                                 _finite(est.mag_test_ratio), 0.0, 0.0)


def battery_status(ap, t):
    b = ap.battery
    voltages = [UINT16_MAX] * 10
    if math.isfinite(b.voltage_v):
        voltages[0] = int(min(b.voltage_v * 1000.0, UINT16_MAX - 1))
    current = int(b.current_a * 100.0) if math.isfinite(b.current_a) else -1
    consumed = int(b.consumed_ah * 1000.0) if math.isfinite(b.consumed_ah) else -1
    return M.MAVLink_battery_status_message, (0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_LION, 32767,
                                              voltages, max(-1, min(current, 32767)), consumed, -1,
                                              _battery_remaining(ap), 0, 0, (0, 0, 0, 0), 0, 0)


def home_position(ap, t):
    # ap.home, not the NED origin: DO_SET_HOME moves home while the local frame stays put (ArduPilot
    # likewise keeps the EKF origin and the home location apart); x, y, z is home in that local frame.
    lat, lon, alt = ap.home
    x, y, z = ap.origin.ned_from_geo(lat, lon, alt).tolist()
    return M.MAVLink_home_position_message, (int(round(lat * 1e7)), int(round(lon * 1e7)),
                                             int(round(alt * 1000.0)), x, y, z, (1.0, 0.0, 0.0, 0.0),
                                             0.0, 0.0, 0.0, boot_us(t))


def extended_sys_state(ap, t):
    # A submarine never lands; "in air" while armed is what MAVSDK's in_air reads.
    landed = M.MAV_LANDED_STATE_IN_AIR if ap.armed else M.MAV_LANDED_STATE_ON_GROUND
    return M.MAVLink_extended_sys_state_message, (M.MAV_VTOL_STATE_UNDEFINED, landed)


def mission_current(ap, t):
    mission = ap.mission
    n = len(mission)
    if n <= 1:
        state = M.MISSION_STATE_NO_MISSION
    elif ap.mode.number == 3:
        state = M.MISSION_STATE_COMPLETE if getattr(ap.runner, "complete", False) else M.MISSION_STATE_ACTIVE
    else:
        state = M.MISSION_STATE_NOT_STARTED
    return M.MAVLink_mission_current_message, (mission.current, max(0, n - 1), state,
                                               1 if ap.mode.number == 3 else 0)


def nav_controller_output(ap, t):
    sp = ap.position_target
    est = ap.estimate
    att = getattr(sp, "attitude", None)
    att = np.full(3, np.nan) if att is None else np.asarray(att, float)
    target = getattr(sp, "position_ned", None)
    target = np.full(3, np.nan) if target is None else np.asarray(target, float)
    d = target - est.position_ned
    horizontal = math.hypot(d[0], d[1]) if math.isfinite(d[0]) and math.isfinite(d[1]) else 0.0
    bearing = int(round(math.degrees(math.atan2(d[1], d[0])))) if horizontal > 0 else 0
    alt_error = -float(d[2]) if math.isfinite(d[2]) else 0.0
    return M.MAVLink_nav_controller_output_message, (
        math.degrees(_finite(att[0])), math.degrees(_finite(att[1])),
        int(round(math.degrees(_finite(att[2], est.euler[2])))), bearing, int(min(horizontal, UINT16_MAX)),
        alt_error, 0.0, 0.0)


_NAN3 = (math.nan, math.nan, math.nan)


def _vec(sp, name) -> list[float]:
    """A set-point field as three floats (nan = not controlled)."""
    v = getattr(sp, name, None)
    return list(_NAN3) if v is None else np.asarray(v, float).tolist()


def position_target_local_ned(ap, t):
    sp = ap.position_target
    p, v, a = _vec(sp, "position_ned"), _vec(sp, "velocity_ned"), _vec(sp, "accel_ned")
    att = _vec(sp, "attitude")
    mask = 0
    for i, bit in enumerate((1, 2, 4)):
        if not math.isfinite(p[i]):
            mask |= bit
        if not math.isfinite(v[i]):
            mask |= bit << 3
        if not math.isfinite(a[i]):
            mask |= bit << 6
    if not math.isfinite(att[2]):
        mask |= 1 << 10
    mask |= 1 << 11          # no yaw-rate target reported
    return M.MAVLink_position_target_local_ned_message, (
        boot_ms(t), M.MAV_FRAME_LOCAL_NED, mask, *[_finite(x) for x in p + v + a], _finite(att[2]), 0.0)


def attitude_target(ap, t):
    sp = ap.position_target
    att = _vec(sp, "attitude")
    euler = ap.estimate.euler.tolist()
    roll, pitch, yaw = (_finite(att[i], euler[i]) for i in range(3))
    q = list(quat_from_euler(roll, pitch, yaw))
    rates = _vec(sp, "rates")
    mask = 0
    for i, bit in enumerate((1, 2, 4)):
        if not math.isfinite(rates[i]):
            mask |= bit
    mask |= 64   # thrust not reported
    return M.MAVLink_attitude_target_message, (boot_ms(t), mask, q, *(_finite(r) for r in rates), 0.0)


BUILDERS = {
    M.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE2: scaled_pressure2,
    M.MAVLINK_MSG_ID_RAW_IMU: raw_imu,
    M.MAVLINK_MSG_ID_SCALED_IMU: scaled_imu,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: ekf_status_report,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: nav_controller_output,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
}


def build_values(msg_id: int, ap, t: float):
    """(message class, constructor values) for msg_id from the autopilot's state, or None when there is
    nothing to send (or no builder)."""
    builder = BUILDERS.get(msg_id)
    return None if builder is None else builder(ap, t)


def build(msg_id: int, ap, t: float):
    """The pymavlink message for msg_id from the autopilot's state, or None when there is nothing to send."""
    built = build_values(msg_id, ap, t)
    return None if built is None else built[0](*built[1])
