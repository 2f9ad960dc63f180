"""Missions (`vehicle.mission`): upload, download, clear and start with the MISSION_ITEM_INT protocol, and
the paper's helix as a mission (DO_CHANGE_SPEED, then NAV_LOITER_TURNS in LOCAL_NED).

Item 0 is home (HOME_POSITION, GLOBAL frame); items are `gcs_tools.waypoints.Waypoint`s.
"""
from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

from gcs_tools import waypoints
from gcs_tools.client.connection import M
from gcs_tools.client.errors import BadInput, Refused, TimedOut
from gcs_tools.waypoints import Waypoint

# Resend timeouts [s, wall] (MAVLink's mission protocol recommends 1.5 s, and 250 ms for items; an item's round
# trip here must fit links of 100 +- 50 ms each way, so 0.5 s)
RESEND_S = 1.0          # MISSION_COUNT, MISSION_REQUEST_LIST
ITEM_RESEND_S = 0.5     # a mission item (upload) or its request (download)

if TYPE_CHECKING:
    from gcs_tools.client.connection import _Watch
    from gcs_tools.client.vehicle import Vehicle

PAPER_RADIUS_M = 100.0             # paper eq. 16: x = 100 cos t, y = 100 sin t
PAPER_DEPTH_PER_TURN_M = 4.0 * math.pi   # paper eq. 16: z = -2 t, 2 m per radian
HOLDABLE_SPEED_M_S = 0.5          # path speed the BlueROV2 Heavy holds with margin (tops out near 0.85 m/s)


class Missions:
    """The vehicle's mission: upload, download, clear, start, home_item, helix."""

    def __init__(self, vehicle: "Vehicle"):
        self.vehicle = vehicle

    def _refusal(self, w: "_Watch", what: str, result: int) -> Refused:
        e = M.enums["MAV_MISSION_RESULT"].get(result)
        reasons = w.texts()
        return Refused(f"{what} refused ({e.name[len('MAV_MISSION_'):] if e else result})"
                       + (f": {'; '.join(reasons)}" if reasons else ""))

    def upload(self, items: list[Waypoint], timeout: float | None = None) -> dict:
        """Upload items (item 0 is home) with the MISSION_ITEM_INT protocol; Refused with the vehicle's reason.

        timeout [s]: TimedOut when the vehicle answers nothing for that long (a long mission over a slow link
        takes longer in all). Losses are recovered as MAVLink's mission protocol asks: MISSION_COUNT is sent
        again until the first MISSION_REQUEST_INT comes, and an item the vehicle has not answered within
        ITEM_RESEND_S is sent again (the vehicle answers a repeat of an item it has with its request for the next
        one, re-asks for one that got lost after 1 s, and answers a repeat of the last item with its MISSION_ACK
        again, for a lost ACK). An ACCEPTED that comes before the last item was sent answers an earlier upload (a
        datagram late or duplicated on the way) and is not taken for this one's.
        The vehicle replaces its mission only when the last item has come: a cut-off upload changes nothing."""
        timeout = self.vehicle._timeout(timeout)
        if not items:
            raise BadInput("a mission needs at least item 0 (home)")
        items = waypoints.renumbered(items)
        fields = [w.to_message_fields() for w in items]
        v = self.vehicle

        def send_count(mav):
            mav.mission_count_send(v.target_system, v.target_component, len(items), M.MAV_MISSION_TYPE_MISSION)

        def send_item(seq):
            f = fields[seq]
            v._send(lambda mav: mav.mission_item_int_send(
                v.target_system, v.target_component, f["seq"], f["frame"], f["command"], f["current"],
                f["autocontinue"], f["param1"], f["param2"], f["param3"], f["param4"], f["x"], f["y"], f["z"],
                M.MAV_MISSION_TYPE_MISSION))

        answers = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
        with v._watch(*answers, "STATUSTEXT") as w:
            v._send(send_count)
            last_answer, sent = time.monotonic(), None       # sent: the item last sent, None before the first
            while True:
                resend_s = RESEND_S if sent is None else ITEM_RESEND_S
                msg = w.get(lambda m: m.get_type() in answers, resend_s)
                if msg is None:
                    if time.monotonic() - last_answer >= timeout:
                        raise TimedOut(f"mission upload: no answer from the vehicle within {timeout:g} s"
                                       + ("" if sent is None else f" (after item {sent} of {len(items)})"))
                    v._send(send_count) if sent is None else send_item(sent)
                    continue
                last_answer = time.monotonic()
                if msg.get_type() == "MISSION_ACK":
                    if msg.type == M.MAV_MISSION_INVALID_SEQUENCE:
                        continue        # our resend of an item it already had (ArduPilot's answer to it): MAVLink
                                        # counts out-of-sequence items recoverable, not errors
                    if msg.type == M.MAV_MISSION_ACCEPTED:
                        if sent != len(items) - 1:
                            continue    # not ours: the vehicle accepts only after the last item, so this is a late
                                        # or duplicated ACK of an earlier upload
                        return {"command": "mission upload", "items": len(items)}
                    raise self._refusal(w, "mission upload", msg.type)
                if not 0 <= msg.seq < len(items):
                    raise Refused(f"mission upload: the vehicle asked for item {msg.seq} of {len(items)}")
                sent = msg.seq
                send_item(sent)

    def download(self, timeout: float | None = None) -> list[Waypoint]:
        """The vehicle's stored mission (item 0 home first). MISSION_REQUEST_LIST and each MISSION_REQUEST_INT
        are idempotent, so each is resent until answered (the list request every RESEND_S, an item request
        every ITEM_RESEND_S). timeout [s]: TimedOut when nothing is answered for that long."""
        timeout = self.vehicle._timeout(timeout)
        v = self.vehicle

        def ask(send, match, resend_s: float, what: str):
            """send() until a message for which match(msg) holds comes; TimedOut after `timeout` without one."""
            deadline = time.monotonic() + timeout
            while True:
                send()
                msg = w.get(match, min(resend_s, max(0.0, deadline - time.monotonic())))
                if msg is not None:
                    return msg
                if time.monotonic() >= deadline:
                    raise TimedOut(f"mission download: {what} not received within {timeout:g} s")

        with v._watch("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK") as w:
            count = ask(lambda: v._send(lambda mav: mav.mission_request_list_send(
                            v.target_system, v.target_component, M.MAV_MISSION_TYPE_MISSION)),
                        lambda m: m.get_type() == "MISSION_COUNT", RESEND_S, "MISSION_COUNT").count
            items = []
            for seq in range(count):
                msg = ask(lambda: v._send(lambda mav: mav.mission_request_int_send(
                              v.target_system, v.target_component, seq, M.MAV_MISSION_TYPE_MISSION)),
                          lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq, ITEM_RESEND_S,
                          f"item {seq} of {count}")
                items.append(waypoints.from_message(msg))
            v._send(lambda mav: mav.mission_ack_send(v.target_system, v.target_component,
                                                     M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION))
        return items

    def clear(self, timeout: float | None = None) -> dict:
        timeout = self.vehicle._timeout(timeout)
        with self.vehicle._watch("MISSION_ACK", "STATUSTEXT") as w:
            self.vehicle._send(lambda mav: mav.mission_clear_all_send(
                self.vehicle.target_system, self.vehicle.target_component, M.MAV_MISSION_TYPE_MISSION))
            msg = w.get(lambda m: m.get_type() == "MISSION_ACK", timeout)
            if msg is None:
                raise TimedOut(f"mission clear: no MISSION_ACK within {timeout:g} s")
            if msg.type != M.MAV_MISSION_ACCEPTED:
                raise self._refusal(w, "mission clear", msg.type)
        return {"command": "mission clear"}

    def start(self, timeout: float | None = None) -> dict:
        """MISSION_START (armed only; the vehicle switches to AUTO from item 1). Sent once: a resent one arriving
        later would restart the mission from item 1. The MISSION_CURRENT heard before its ACK is forgotten: it
        may be the previous mission's COMPLETE (the vehicle reports one until it starts the next), which
        wait_mission_complete would take for this one's; every one sent after the ACK is about this start.
        A mission not running when the start is sent that is then reported ACTIVE was started, so a lost ACK is
        not a failure (Connection.command's effect)."""
        before = getattr(self.vehicle.latest.get("MISSION_CURRENT"), "mission_state", None)
        effect = None if before == M.MISSION_STATE_ACTIVE else (
            "MISSION_CURRENT", lambda m: getattr(m, "mission_state", None) == M.MISSION_STATE_ACTIVE,
            "MISSION_CURRENT ACTIVE")
        result = self.vehicle.command(M.MAV_CMD_MISSION_START, 0, 0, name="mission start", timeout=timeout,
                                      retry=False, effect=effect)
        self.vehicle.latest.pop("MISSION_CURRENT", None)
        return result

    def home_item(self) -> Waypoint:
        """Item 0 for an upload: home from HOME_POSITION (GLOBAL frame, degrees, altitude m)."""
        self.vehicle.wait_for(lambda s: "HOME_POSITION" in s, what="HOME_POSITION")
        h = self.vehicle.latest["HOME_POSITION"]
        return Waypoint(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=h.latitude / 1e7, y=h.longitude / 1e7,
                        z=h.altitude / 1000.0)

    def helix(self, centre: tuple[float, float] | None = None, radius: float = PAPER_RADIUS_M,
              depth_per_turn: float = PAPER_DEPTH_PER_TURN_M, turns: float = 1.0,
              speed: float = HOLDABLE_SPEED_M_S, clockwise: bool = True, start: bool = True,
              timeout: float | None = None) -> dict:
        """Upload a helix mission (DO_CHANGE_SPEED, then NAV_LOITER_TURNS in LOCAL_NED) and start it.

        Defaults: the paper's eq. 16 geometry (100 m radius, 2 m of depth per radian, descending) at a path
        speed the vehicle can hold. centre (north, east) [m]: default one radius south of the vehicle, so it
        starts on the circle at the paper's t = 0 point (x = R, y = 0 from the centre). The vehicle must be
        armed to start (MISSION_START refuses otherwise)."""
        for label, v in (("radius", radius), ("turns", turns), ("speed", speed)):
            if not (math.isfinite(v) and v > 0):
                raise BadInput(f"helix {label} must be > 0, got {v!r}")
        if not math.isfinite(depth_per_turn):
            raise BadInput(f"helix depth per turn must be finite, got {depth_per_turn!r}")
        n, e, d = self.vehicle.position()
        cn, ce = (n - radius, e) if centre is None else (float(centre[0]), float(centre[1]))
        end_depth = d + depth_per_turn * turns
        if end_depth < 0:
            raise BadInput(f"the helix would end {-end_depth:.2f} m above the surface")
        items = [self.home_item(),
                 Waypoint(1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=speed, param3=-1),
                 Waypoint(2, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LOITER_TURNS, param1=turns,
                          param3=radius if clockwise else -radius, x=cn, y=ce, z=end_depth)]
        self.upload(items, timeout)
        length = turns * math.hypot(2 * math.pi * radius, depth_per_turn)
        out = {"command": "helix", "centre_ne": [cn, ce], "radius": radius, "depth_per_turn": depth_per_turn,
               "turns": turns, "speed": speed, "start_depth": d, "end_depth": end_depth,
               "path_length_m": length, "duration_s": length / speed}
        if start:
            self.start(timeout)
        return out

