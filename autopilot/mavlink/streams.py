"""Telemetry message intervals on simulated time: ArduSub's default rates, SET/GET_MESSAGE_INTERVAL and
the older REQUEST_DATA_STREAM groups.

One `StreamScheduler` per link (ArduPilot keeps stream rates per channel, its SRx_ parameters). Times are
simulated seconds since boot, so a `--speedup` run streams the same number of messages per simulated
second. Each message keeps its own due time and advances by whole intervals, so the achieved mean rate is
the requested one whatever the poll period; a scheduler that fell behind (a paused loop) skips rather than
bursting.
"""
from __future__ import annotations

import math
from collections.abc import Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

M = mavlink

# ArduSub's stream groups (ArduSub/GCS_Mavlink.cpp, STREAM_*_msgs), restricted to what we build.
# Deviations: ATTITUDE_QUATERNION rides with ATTITUDE in EXTRA1, and POSITION_TARGET_LOCAL_NED,
# ATTITUDE_TARGET and EXTENDED_SYS_STATE ride in EXTENDED_STATUS, because the issue asks for them by
# default (ArduPilot sends them only on request).
GROUPS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (M.MAVLINK_MSG_ID_RAW_IMU, M.MAVLINK_MSG_ID_SCALED_IMU,
                                    M.MAVLINK_MSG_ID_SCALED_PRESSURE, M.MAVLINK_MSG_ID_SCALED_PRESSURE2),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_MISSION_CURRENT,
                                        M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
                                        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
                                        M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
                                        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_RC_CHANNELS: (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,),
    M.MAV_DATA_STREAM_EXTRA1: (M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_BATTERY_STATUS,
                               M.MAVLINK_MSG_ID_EKF_STATUS_REPORT),
}

# ArduSub's default rates [Hz]: the defaults of its SRn_* stream-rate parameters (ArduSub 4.x,
# ArduSub/GCS_Mavlink.cpp), as MAVProxy and QGroundControl receive them from an unconfigured vehicle.
DEFAULT_GROUP_RATES_HZ: dict[int, float] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: 2.0,
    M.MAV_DATA_STREAM_EXTENDED_STATUS: 2.0,
    M.MAV_DATA_STREAM_RC_CHANNELS: 2.0,
    M.MAV_DATA_STREAM_POSITION: 3.0,
    M.MAV_DATA_STREAM_EXTRA1: 10.0,
    M.MAV_DATA_STREAM_EXTRA2: 10.0,
    M.MAV_DATA_STREAM_EXTRA3: 3.0,
}

# Outside every group. HOME_POSITION streams at 1 Hz because QGC re-requests its streams when it has been
# silent for 10 s (ArduPilot sends it on change and on request).
UNGROUPED_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 1.0,
}

MAX_RATE_HZ = 400.0   # no message faster than this (ArduPilot caps at its loop rate)
# HEARTBEAT never slower than this on any link, whatever a peer asks: MAVLink's heartbeat protocol has every
# component broadcast it regularly, and a ground station that connects later finds the vehicle by it.
# ArduPilot lets SET_MESSAGE_INTERVAL silence it; we refuse (README, "Connecting a ground station").
HEARTBEAT_MAX_INTERVAL_S = 1.0


def heartbeat_refusal(msg_id: int, interval_us: float) -> str | None:
    """Why an interval request for msg_id may not be granted (only HEARTBEAT slower than 1 Hz or stopped), or None."""
    if msg_id != M.MAVLINK_MSG_ID_HEARTBEAT:
        return None
    if interval_us == -1 or interval_us > HEARTBEAT_MAX_INTERVAL_S * 1e6:
        return "HEARTBEAT stays at 1 Hz or faster on every link (stop or slower refused)"
    return None


def default_intervals() -> dict[int, float]:
    """Message id -> default interval [s]."""
    out = {mid: 1.0 / hz for mid, hz in UNGROUPED_RATES_HZ.items()}
    for group, ids in GROUPS.items():
        for mid in ids:
            out[mid] = 1.0 / DEFAULT_GROUP_RATES_HZ[group]
    return out


class StreamScheduler:
    """Which telemetry messages fall due at simulated time t, per message id.

    supported: the ids the telemetry builder can make (others are refused by set_interval_us).
    """

    def __init__(self, supported: Iterable[int]):
        self.supported = frozenset(supported)
        self._defaults = {k: v for k, v in default_intervals().items() if k in self.supported}
        self._interval: dict[int, float] = dict(self._defaults)
        self._next: dict[int, float] = {mid: 0.0 for mid in self._interval}
        self._earliest = 0.0      # no due time is before this (a lower bound), so most polls return at once
        self._last_t = 0.0

    def interval_us(self, msg_id: int) -> int:
        """The current interval [us], -1 when the message is not streamed (MESSAGE_INTERVAL's convention)."""
        interval = self._interval.get(msg_id)
        return -1 if interval is None else int(round(interval * 1e6))

    def set_interval_us(self, msg_id: int, interval_us: float, t: float) -> bool:
        """SET_MESSAGE_INTERVAL: interval [us]; 0 restores the default, -1 stops. False (and no change)
        for an unsupported id or a meaningless interval."""
        if msg_id not in self.supported or not math.isfinite(interval_us):
            return False
        if heartbeat_refusal(msg_id, interval_us):
            return False
        if interval_us == -1:
            self._interval.pop(msg_id, None)
            self._next.pop(msg_id, None)
            return True
        if interval_us == 0:
            default = self._defaults.get(msg_id)
            if default is None:
                self._interval.pop(msg_id, None)
                self._next.pop(msg_id, None)
                return True
            interval = default
        elif interval_us > 0:
            interval = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ)
        else:
            return False
        self._interval[msg_id] = interval
        self._next[msg_id] = t
        self._earliest = min(self._earliest, t)
        return True

    def set_group_rate(self, stream_id: int, rate_hz: float, start: bool, t: float) -> bool:
        """REQUEST_DATA_STREAM: every message of the group (all groups for MAV_DATA_STREAM_ALL) at rate_hz;
        rate 0 or start False stops them. False for an unknown group or a non-finite or negative rate."""
        if not math.isfinite(rate_hz) or rate_hz < 0:
            return False
        if stream_id == M.MAV_DATA_STREAM_ALL:
            groups = list(GROUPS)
        elif stream_id in GROUPS:
            groups = [stream_id]
        else:
            return False
        interval_us = -1 if (not start or rate_hz == 0) else 1e6 / min(rate_hz, MAX_RATE_HZ)
        for group in groups:
            for mid in GROUPS[group]:
                if mid in self.supported:
                    self.set_interval_us(mid, interval_us, t)
        return True

    def due(self, t: float) -> list[int]:
        """The ids due at t (and advance their schedule). A clock that went back (a reboot) rebases."""
        if t < self._last_t:
            for mid in self._next:
                self._next[mid] = t
            self._earliest = t
        self._last_t = t
        if t < self._earliest:
            return []
        out = []
        earliest = math.inf
        for mid, next_t in self._next.items():
            if t >= next_t:
                out.append(mid)
                interval = self._interval[mid]
                next_t += interval
                if next_t <= t:        # fell behind by more than one interval: skip, do not burst
                    next_t = t + interval
                self._next[mid] = next_t
            if next_t < earliest:
                earliest = next_t
        self._earliest = earliest
        return out


# A budget holds at most this many seconds of bytes: a link that was idle may burst one second's worth.
LINK_BURST_S = 1.0
FRAME_OVERHEAD = 12       # MAVLink 2 header (10) and CRC (2) around a payload


def frame_bytes(cls) -> int:
    """The largest MAVLink 2 frame of a message class [bytes] (v2 trims trailing zeros, so often less)."""
    return cls.unpacker.size + FRAME_OVERHEAD


class LinkBudget:
    """Bytes per second a link may carry (MAV_LINK_BPS), as a token bucket on simulated time, so a
    50 Hz-everything request cannot flood a slow radio. Everything sent on the link is paid for (refill()
    reads the link's byte counter), but only telemetry streams ask first: HEARTBEAT and replies (ACKs,
    PARAM_VALUE, mission items) go out whatever the balance, and the streams wait until it recovers.

    Streams take turns: a message due while the budget is short waits (`waiting`, oldest first, each id
    once) and goes when its bytes are there, before anything that fell due after it, so every stream slows
    down together, as ArduPilot's stream slowdown does. (Skipping a due message instead let the small ones,
    MISSION_CURRENT, take every refill, and ATTITUDE never went out on a 960 B/s link.)
    """

    def __init__(self):
        self.tokens = 0.0           # bytes that may still be sent [B]; negative after unasked-for traffic
        self.throttled = 0          # polls on which the oldest waiting stream message did not fit
        self.waiting: dict[int, None] = {}    # stream message ids due and not yet sent, oldest first
        self._last_t: float | None = None
        self._last_bytes = 0
        self._pending = 0

    def in_turn(self, due: list[int]) -> list[int]:
        """The ids to try this poll, in turn: HEARTBEAT if due (never waits), then the waiting ones oldest
        first, with those newly due joined at the end."""
        first = [mid for mid in due if mid == M.MAVLINK_MSG_ID_HEARTBEAT]
        for mid in due:
            if mid != M.MAVLINK_MSG_ID_HEARTBEAT:
                self.waiting.setdefault(mid, None)
        return first + list(self.waiting)

    def refill(self, rate_bps: float, t: float, bytes_out: int) -> None:
        """Credit rate_bps for the simulated time since the last refill and debit what was sent since."""
        dt = 0.0 if self._last_t is None or t < self._last_t else t - self._last_t
        self.tokens = min(self.tokens + rate_bps * dt - (bytes_out - self._last_bytes), rate_bps * LINK_BURST_S)
        self._last_t, self._last_bytes, self._pending = t, bytes_out, 0

    def allows(self, n_bytes: int) -> bool:
        """Whether a stream message of n_bytes fits this poll (what it spends is debited at the next refill)."""
        if self.tokens - self._pending < n_bytes:
            self.throttled += 1
            return False
        self._pending += n_bytes
        return True
