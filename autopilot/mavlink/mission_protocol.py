"""The MAVLink mission protocol (ArduPilot's MissionItemProtocol, GCS_MAVLink/MissionItemProtocol.cpp).

Upload: MISSION_COUNT, then the vehicle asks for each item in turn with MISSION_REQUEST_INT (MISSION_REQUEST
to a peer that sends the float MISSION_ITEM), re-asks after 1 s without an answer, gives up after 8 s
("Mission upload timeout", MISSION_ACK OPERATION_CANCELLED) and ends with MISSION_ACK: ACCEPTED, or the
MAV_MISSION_RESULT the mission store gives with a STATUSTEXT listing the problems. The stored mission is
replaced only then, when the last item has come: an upload cut off or refused leaves the old one whole
(MAVLink's mission protocol: "a new mission should be fully uploaded and accepted before the old mission is
replaced"). A repeat of an item already received is answered with the request for the awaited one (the
request it answers was lost); a repeat of the last item after the end is
answered with the same MISSION_ACK again, since it means the ground station lost that ACK (as PX4 does;
ArduPilot answers it with an error, so a GCS that lost the ACK reports a failed upload that was accepted).
Only one upload at a time; another peer meanwhile gets DENIED. Item 0 is home.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT, each MISSION_REQUEST(_INT) -> MISSION_ITEM(_INT).
Fence and rally lists (which QGC downloads on connect) are empty: requests for them get a count of 0,
uploads of them UNSUPPORTED. MISSION_CLEAR_ALL and MISSION_SET_CURRENT change the stored mission.

Timeouts count wall-clock seconds (the injectable `clock`), not simulated time: they wait for a ground
station and a network, which do not speed up with --speedup.
"""
from __future__ import annotations

import math
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mission.items import GLOBAL_FRAMES, MavFrame, MissionItem

RETRY_S = 1.0
REPEAT_ANSWER_S = 0.3     # a repeated item is answered with a request only this long after the last one [s]
UPLOAD_TIMEOUT_S = 8.0
MAX_ITEMS = 1000
LOCAL_INT_SCALE = 1e4    # MISSION_ITEM_INT carries LOCAL_NED x, y as metres * 1e4
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
OTHER_TYPES = (mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY)


def item_from_message(msg) -> MissionItem:
    """MISSION_ITEM_INT or MISSION_ITEM to our MissionItem (lat/lon in 1e-7 deg, local x, y in metres)."""
    is_int = msg.get_type() == "MISSION_ITEM_INT"
    x, y = msg.x, msg.y
    if msg.frame in GLOBAL_FRAMES:
        if not is_int:
            x = int(round(x * 1e7)) if math.isfinite(x) else x
            y = int(round(y * 1e7)) if math.isfinite(y) else y
    elif msg.frame == MavFrame.LOCAL_NED and is_int:
        x, y = x / LOCAL_INT_SCALE, y / LOCAL_INT_SCALE
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                       autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                       param3=msg.param3, param4=msg.param4, x=x, y=y, z=msg.z,
                       mission_type=getattr(msg, "mission_type", MISSION))


def _int32(v) -> int:
    return int(max(-2**31, min(2**31 - 1, round(v)))) if math.isfinite(v) else 0


def message_from_item(item: MissionItem, target_system: int, target_component: int, as_int: bool,
                      current: int):
    """Our MissionItem as MISSION_ITEM_INT (as_int) or MISSION_ITEM, addressed to a ground station."""
    x, y = item.x, item.y
    if item.frame in GLOBAL_FRAMES:
        if not as_int:
            x, y = x / 1e7, y / 1e7
    elif item.frame == MavFrame.LOCAL_NED and as_int:
        x, y = x * LOCAL_INT_SCALE, y * LOCAL_INT_SCALE
    cls = mavlink.MAVLink_mission_item_int_message if as_int else mavlink.MAVLink_mission_item_message
    if as_int:
        x, y = _int32(x), _int32(y)
    return cls(target_system, target_component, item.seq, item.frame, item.command,
               1 if item.seq == current else 0, item.autocontinue, item.param1, item.param2, item.param3,
               item.param4, x, y, item.z, item.mission_type)


class MissionProtocol:
    """Upload and download state. Methods take the peer and message and return [(peer, reply)] to send,
    plus STATUSTEXT lines as (peer, severity, text) through `texts`."""

    def __init__(self, system: int, component: int, clock=time.monotonic):
        self.system = system
        self.component = component
        self.clock = clock
        self.texts: list[tuple[object, int, str]] = []
        self._finished = None       # (peer, gcs, last seq, result) of the last upload that ended with its last item
        self._reset_upload()

    def _reset_upload(self):
        self.uploading_peer = None
        self._count = 0
        self._items: list[MissionItem] = []
        self._gcs = (0, 0)
        self._use_int = True
        self._last_request = 0.0
        self._last_progress = 0.0

    # --- messages ---------------------------------------------------------------------------------
    def _ack(self, peer, gcs, result: int, mission_type: int = MISSION):
        return peer, mavlink.MAVLink_mission_ack_message(gcs[0], gcs[1], result, mission_type)

    def _request(self):
        seq = len(self._items)
        cls = mavlink.MAVLink_mission_request_int_message if self._use_int else mavlink.MAVLink_mission_request_message
        self._last_request = self.clock()
        return self.uploading_peer, cls(self._gcs[0], self._gcs[1], seq, MISSION)

    @staticmethod
    def _gcs_of(msg):
        return msg.get_srcSystem(), msg.get_srcComponent()

    # --- upload -----------------------------------------------------------------------------------
    def handle_count(self, peer, msg, mission) -> list:
        gcs = self._gcs_of(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if self.uploading_peer is not None and self.uploading_peer is not peer:
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_DENIED)]
        self._finished = None
        if msg.count > MAX_ITEMS:
            self._reset_upload()
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_NO_SPACE)]
        if msg.count == 0:
            self._reset_upload()
            return self._clear(peer, gcs, mission)
        self._reset_upload()
        self.uploading_peer = peer
        self._count = msg.count
        self._gcs = gcs
        self._last_progress = self.clock()
        return [self._request()]

    def handle_item(self, peer, msg, mission) -> list:
        gcs = self._gcs_of(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if self.uploading_peer is not peer:
            done = self._finished
            if done is not None and done[0] is peer and done[1] == gcs and msg.seq == done[2]:
                return [self._ack(peer, gcs, done[3])]        # the last item again: our MISSION_ACK was lost
            # Not uploading (or another peer is): ArduPilot answers a stray item with an error ACK.
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_ERROR)]
        self._use_int = msg.get_type() == "MISSION_ITEM_INT"
        expected = len(self._items)
        if msg.seq < expected:
            # A repeat of one we have: the ground station resends an item when our request for the next one was
            # lost, so the answer is that request again (ArduPilot answers INVALID_SEQUENCE and waits for its
            # 1 s re-ask: at 30 % loss each way a 5 s client timeout then expired in about one upload in six).
            # Not within REPEAT_ANSWER_S of our last request: that repeat crossed it (a duplicated datagram),
            # and answering would make every later item come twice.
            if self.clock() - self._last_request < REPEAT_ANSWER_S:
                return []
            return [self._request()]
        if msg.seq > expected:
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_INVALID_SEQUENCE), self._request()]
        self._items.append(item_from_message(msg))
        self._last_progress = self.clock()
        if len(self._items) < self._count:
            return [self._request()]
        items = self._items
        self._reset_upload()
        result = mavlink.MAV_MISSION_ACCEPTED
        try:
            mission.set_items(items)              # all or nothing: a refused list leaves the old mission
        except ValueError as exc:
            result = getattr(exc, "result", mavlink.MAV_MISSION_ERROR)
            self.texts.append((peer, mavlink.MAV_SEVERITY_WARNING, f"Mission refused: {exc}"))
        self._finished = (peer, gcs, msg.seq, result)
        return [self._ack(peer, gcs, result)]

    def update(self) -> list:
        """Re-ask for the awaited item after RETRY_S, cancel after UPLOAD_TIMEOUT_S without progress."""
        if self.uploading_peer is None:
            return []
        now = self.clock()
        peer = self.uploading_peer
        if getattr(peer, "closed", False) or now - self._last_progress > UPLOAD_TIMEOUT_S:
            gcs = self._gcs
            self._reset_upload()
            self.texts.append((peer, mavlink.MAV_SEVERITY_WARNING, "Mission upload timeout"))
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_OPERATION_CANCELLED)]
        if now - self._last_request >= RETRY_S:
            return [self._request()]
        return []

    # --- download and the rest ------------------------------------------------------------------------
    def handle_request_list(self, peer, msg, mission) -> list:
        gcs = self._gcs_of(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        count = len(mission) if mission_type == MISSION else 0
        if mission_type not in (MISSION, *OTHER_TYPES):
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        return [(peer, mavlink.MAVLink_mission_count_message(gcs[0], gcs[1], count, mission_type))]

    def handle_request(self, peer, msg, mission) -> list:
        gcs = self._gcs_of(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        if not 0 <= msg.seq < len(mission):
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_INVALID_SEQUENCE)]
        as_int = msg.get_type() == "MISSION_REQUEST_INT"
        item = mission.items[msg.seq]
        return [(peer, message_from_item(item, gcs[0], gcs[1], as_int, mission.current))]

    def handle_clear(self, peer, msg, mission) -> list:
        gcs = self._gcs_of(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_ACCEPTED, mission_type)]
        return self._clear(peer, gcs, mission)

    def _clear(self, peer, gcs, mission) -> list:
        try:
            mission.clear()
        except ValueError as exc:            # the store refused the write: nothing changed
            self.texts.append((peer, mavlink.MAV_SEVERITY_WARNING, f"Mission clear refused: {exc}"))
            return [self._ack(peer, gcs, mavlink.MAV_MISSION_ERROR)]
        return [self._ack(peer, gcs, mavlink.MAV_MISSION_ACCEPTED)]

    def handle_set_current(self, peer, msg, mission) -> list:
        """MISSION_SET_CURRENT: answered by MISSION_CURRENT (the endpoint sends it on the change)."""
        try:
            mission.set_current(int(msg.seq))
        except ValueError as exc:
            self.texts.append((peer, mavlink.MAV_SEVERITY_WARNING, f"Mission set current refused: {exc}"))
        return []
