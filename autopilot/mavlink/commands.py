"""COMMAND_LONG / COMMAND_INT handlers, ArduSub's way (GCS_Common.cpp handle_command_*, ArduSub/GCS_Mavlink.cpp).

Each handler takes the endpoint's command context and the seven parameters and returns
(MAV_RESULT, reason). The endpoint answers every command with COMMAND_ACK and, when the result is
DENIED or FAILED, a STATUSTEXT with the reason. Handlers never change state when they refuse.

The context (`ctx`) is the endpoint; handlers use `ctx.autopilot`, `ctx.params`, `ctx.request_message(peer,
msg_id)`, `ctx.set_message_interval(peer, msg_id, interval_us)`, `ctx.message_interval(peer, msg_id)`,
`ctx.schedule_reboot()`, `ctx.reply_after_ack(peer, msg)` and `ctx.statustext(severity, text)`.
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from autopilot.mavlink.streams import heartbeat_refusal

M = mavlink
ACCEPTED, DENIED, FAILED, UNSUPPORTED = (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_DENIED, M.MAV_RESULT_FAILED,
                                         M.MAV_RESULT_UNSUPPORTED)
ARM_MAGIC_FORCE_ARM = 2989       # ArduPilot: param2 forces arming
ARM_MAGIC_FORCE = 21196          # ArduPilot: param2 forces arming or disarming
BANNER = "rov-sitl V0.1.0 (ArduSub-compatible SITL)"


def _whole(v: float) -> bool:
    return math.isfinite(v) and v == int(v)


def _result(res) -> tuple[int, str]:
    """An autopilot Result(ok, reason) as (MAV_RESULT, reason)."""
    return (ACCEPTED, "") if res.ok else (FAILED, res.reason)


def arm_disarm(ctx, peer, p):
    ap = ctx.autopilot
    if not (math.isfinite(p[0]) and math.isfinite(p[1])):
        return DENIED, "arm/disarm parameters must be finite"
    if p[0] == 1:
        return _result(ap.arm(force=p[1] in (ARM_MAGIC_FORCE_ARM, ARM_MAGIC_FORCE)))
    if p[0] == 0:
        return _result(ap.disarm(force=p[1] == ARM_MAGIC_FORCE))
    return UNSUPPORTED, "param1 must be 1 (arm) or 0 (disarm)"


def set_mode(ctx, base_mode: float, custom_mode: float):
    """DO_SET_MODE and the SET_MODE message: custom_mode only, with CUSTOM_MODE_ENABLED (ArduPilot)."""
    if not (_whole(base_mode) and _whole(custom_mode)):
        return DENIED, "mode numbers must be whole numbers"
    if not int(base_mode) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return UNSUPPORTED, "only custom modes (base_mode with CUSTOM_MODE_ENABLED) are supported"
    return _result(ctx.autopilot.set_mode(int(custom_mode)))


def do_set_mode(ctx, peer, p):
    return set_mode(ctx, p[0], p[1])


def mission_start(ctx, peer, p):
    return _result(ctx.autopilot.mission_start())


def nav_loiter_unlim(ctx, peer, p):
    return _result(ctx.autopilot.set_mode("POSHOLD"))


def nav_land(ctx, peer, p):
    return _result(ctx.autopilot.set_mode("SURFACE"))


def condition_yaw(ctx, peer, p):
    angle, rate, direction, relative = p[0], p[1], p[2], p[3]
    if not all(math.isfinite(v) for v in (angle, rate, direction, relative)):
        return DENIED, "CONDITION_YAW parameters must be finite"
    if direction not in (-1, 0, 1) or relative not in (0, 1):
        return DENIED, "CONDITION_YAW direction must be -1, 0 or 1 and relative 0 or 1"
    return _result(ctx.autopilot.condition_yaw(angle, rate, int(direction), relative == 1))


def change_speed(ctx, peer, p):
    speed = p[1]
    if speed in (-1.0, -2.0):        # MAVLink: -1 no change, -2 default (ArduPilot accepts both)
        return ACCEPTED, ""
    return _result(ctx.autopilot.change_speed(speed))


def preflight_storage(ctx, peer, p):
    """ArduSub: every PARAM_SET is already saved, so only param1 = 2 (reset to defaults) does anything."""
    if not _whole(p[0]):
        return DENIED, "PREFLIGHT_STORAGE param1 must be a whole number"
    if int(p[0]) != 2:
        return FAILED, "parameters are saved on every set; only param1=2 (reset to defaults) is supported"
    if ctx.autopilot.armed:
        return DENIED, "disarm before resetting parameters"
    ctx.params.reset_defaults()
    ctx.statustext(M.MAV_SEVERITY_WARNING, "All parameters reset, reboot board")
    return ACCEPTED, ""


def preflight_reboot(ctx, peer, p):
    """param1 1 (or 3, bootloader) restarts the autopilot with its stored parameters once acknowledged."""
    if not _whole(p[0]):
        return DENIED, "PREFLIGHT_REBOOT_SHUTDOWN param1 must be a whole number"
    action = int(p[0])
    if action == 0:
        return ACCEPTED, ""
    if action not in (1, 3):
        return UNSUPPORTED, "only reboot (param1=1) is supported"
    if ctx.autopilot.armed:
        return FAILED, "Reboot refused: armed"
    ctx.schedule_reboot()
    return ACCEPTED, ""


def request_autopilot_capabilities(ctx, peer, p):
    if p[0] != 1:
        return ACCEPTED, ""
    ctx.request_message(peer, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    return ACCEPTED, ""


def request_message(ctx, peer, p):
    if not _whole(p[0]) or not 0 <= p[0] < 2**24:
        return DENIED, "REQUEST_MESSAGE param1 must be a message id"
    if not ctx.request_message(peer, int(p[0])):
        return UNSUPPORTED, ""
    return ACCEPTED, ""


def set_message_interval(ctx, peer, p):
    if not _whole(p[0]) or not 0 <= p[0] < 2**24 or not math.isfinite(p[1]):
        return DENIED, "SET_MESSAGE_INTERVAL needs a message id and a finite interval"
    refusal = heartbeat_refusal(int(p[0]), p[1])
    if refusal:
        return DENIED, refusal
    if not ctx.set_message_interval(peer, int(p[0]), p[1]):
        return FAILED, f"cannot stream message {int(p[0])} at interval {p[1]:g} us"
    return ACCEPTED, ""


def get_message_interval(ctx, peer, p):
    if not _whole(p[0]) or not 0 <= p[0] < 2**24:
        return DENIED, "GET_MESSAGE_INTERVAL param1 must be a message id"
    ctx.reply_after_ack(peer, M.MAVLink_message_interval_message(int(p[0]), ctx.message_interval(peer, int(p[0]))))
    return ACCEPTED, ""


def set_mission_current(ctx, peer, p):
    if not _whole(p[0]):
        return DENIED, "DO_SET_MISSION_CURRENT param1 must be an item number"
    try:
        ctx.autopilot.mission.set_current(int(p[0]))
    except ValueError as exc:
        return FAILED, str(exc)
    return ACCEPTED, ""


def send_banner(ctx, peer, p):
    ctx.statustext(M.MAV_SEVERITY_INFO, BANNER)
    return ACCEPTED, ""


HANDLERS = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    M.MAV_CMD_DO_SET_MODE: do_set_mode,
    M.MAV_CMD_MISSION_START: mission_start,
    M.MAV_CMD_NAV_LOITER_UNLIM: nav_loiter_unlim,
    M.MAV_CMD_NAV_LAND: nav_land,
    M.MAV_CMD_CONDITION_YAW: condition_yaw,
    M.MAV_CMD_DO_CHANGE_SPEED: change_speed,
    M.MAV_CMD_PREFLIGHT_STORAGE: preflight_storage,
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: preflight_reboot,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: request_autopilot_capabilities,
    M.MAV_CMD_REQUEST_MESSAGE: request_message,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: set_message_interval,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: get_message_interval,
    M.MAV_CMD_DO_SET_MISSION_CURRENT: set_mission_current,
    M.MAV_CMD_DO_SEND_BANNER: send_banner,
}


def params_of(msg) -> list[float]:
    """The seven parameters of COMMAND_LONG, or of COMMAND_INT (x, y as numbers, as ArduPilot converts)."""
    if msg.get_type() == "COMMAND_INT":
        return [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
    return [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]


def handle(ctx, peer, msg) -> tuple[int, str]:
    """Run one command; (MAV_RESULT, reason). Unknown commands are UNSUPPORTED."""
    handler = HANDLERS.get(msg.command)
    if handler is None:
        return UNSUPPORTED, ""
    return handler(ctx, peer, params_of(msg))
