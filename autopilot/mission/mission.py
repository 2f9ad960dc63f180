"""The stored mission: the list of items a ground station uploaded, checked before it is accepted.

Like ArduPilot's AP_Mission: item 0 is home (stored, never flown), the runner starts at item 1;
`current` is the item MISSION_CURRENT reports; `changed` counts every change (items or current) so
the MAVLink layer knows when to send MISSION_CURRENT again.

set_items checks the whole list and either takes all of it or raises MissionError (a ValueError)
whose message lists every problem with its item number, and whose `result` is the MAV_MISSION_RESULT
for MISSION_ACK; on error nothing changes. Checks:
- sequence numbers 0..n-1 in order (no hole, no repeat), mission_type MISSION;
- supported commands and frames (a NAV item with a place needs a global or LOCAL_NED frame);
- numbers finite; NaN only where MAVLink means "default" (param4 yaw of the NAV items), or in
  parameters this vehicle ignores;
- latitude / longitude in range for global frames;
- nothing above the surface: relative frames z <= 0, absolute frames z <= the origin's altitude
  (the surface; 0 m above MSL when no origin is known), LOCAL_NED z >= 0 (down);
- nothing deeper than the vehicle's depth limits (`depth_check`, the autopilot's NAV_DEPTH_MAX and
  NAV_FLOOR_MARGIN above the sea floor the DVL sees; autopilot/depth_limits.py), MAV_MISSION_INVALID_PARAM7 as
  ArduPilot answers an altitude it cannot fly; NAV_LAND (it surfaces) and DO_SET_HOME are not targets;
- per command: hold time, radius, turns, delays >= 0 (turns, radius of NAV_LOITER_TURNS non-zero),
  CONDITION_YAW angle within 0..360, direction -1/0/1, relative 0/1; DO_CHANGE_SPEED type 0..3 and
  speed > 0 or -1 (no change) / -2 (default); NAV_DELAY by time of day (param1 -1) is not supported.
Item 0 (home) is checked for shape and finiteness only: ground stations send whatever home they know.

With a `MissionStore` (the vehicle's store directory) the mission is loaded at boot and every change of the
item list is written atomically before it takes effect (storage.py); `current` is not stored (ArduPilot
starts a stored mission from item 1 too).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink   # the one dialect the vehicle loads (the endpoint speaks it)

from autopilot.geo import GeoOrigin
from autopilot.mission.items import (GLOBAL_FRAMES, LOCATION_COMMANDS, MISSION_TYPE_MISSION, NAV_COMMANDS,
                                     RELATIVE_FRAMES, MavCmd, MavFrame, MissionItem)
from autopilot.mission.storage import MissionStore

_COMMANDS = frozenset(int(c) for c in MavCmd)
_FRAMES = frozenset(int(f) for f in MavFrame)
_PARAMS = ("param1", "param2", "param3", "param4")
# Parameters where NaN is allowed: MAVLink's "use the default" (yaw) and the ones we do not read.
_NAN_OK = {
    MavCmd.NAV_WAYPOINT: {"param3", "param4"},
    MavCmd.NAV_LOITER_UNLIM: {"param1", "param2", "param3", "param4"},
    MavCmd.NAV_LOITER_TURNS: {"param2", "param4"},
    MavCmd.NAV_LOITER_TIME: {"param2", "param3", "param4"},
    MavCmd.NAV_LAND: {"param1", "param2", "param3", "param4"},
    MavCmd.NAV_DELAY: {"param2", "param3", "param4"},
    MavCmd.CONDITION_DELAY: {"param2", "param3", "param4"},
    MavCmd.CONDITION_YAW: set(),
    MavCmd.DO_CHANGE_SPEED: {"param3", "param4"},
    MavCmd.DO_SET_HOME: {"param2", "param3", "param4"},
}


class MissionError(ValueError):
    """A mission or a request about it was refused; `result` is the MAV_MISSION_RESULT to ACK with."""

    def __init__(self, reason: str, result: int = mavlink.MAV_MISSION_ERROR) -> None:
        super().__init__(reason)
        self.reason = reason
        self.result = result


def _is_int_like(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and float(v) == int(v)


def _has_place(item: MissionItem) -> bool:
    if item.command == MavCmd.NAV_LAND:
        return item.frame in GLOBAL_FRAMES and (item.x != 0 or item.y != 0) or item.frame == MavFrame.LOCAL_NED
    if item.command == MavCmd.DO_SET_HOME:
        return item.param1 != 1
    return item.command in LOCATION_COMMANDS


class Mission:
    """The stored mission. origin: the home origin (its altitude is the surface), or None. store: where it is
    kept (None: in memory only). depth_check: callable (depth [m down], what) -> why the depth is beyond the
    vehicle's limits ("" when it is not), or None.

    Attributes: items (tuple of MissionItem), current (int), changed (int, counts every change),
    revision (int, counts changes of the item list only).
    """

    def __init__(self, origin: GeoOrigin | None = None, store: MissionStore | None = None,
                 depth_check=None) -> None:
        self.origin = origin
        self.store = store
        self.depth_check = depth_check     # before the stored mission loads: it is checked as an upload is
        self.items: tuple[MissionItem, ...] = ()
        self.current = 0
        self.changed = 0
        self.revision = 0
        if store is not None:
            self._load(store)

    def _load(self, store: MissionStore) -> None:
        items = store.load()
        problems = self.problems(items)
        if problems:
            # a readable file the checks now refuse (e.g. NAV_DEPTH_MAX lowered since): not a corrupt store
            store.set_aside("holds a mission the checks refuse: " + "; ".join(r for r, _ in problems[:3]),
                            "Stored mission refused by the checks, no mission")
            return
        self.items = items
        self.current = 1 if len(items) > 1 else 0

    def _save(self, items: tuple[MissionItem, ...]) -> None:
        """Store items before they take effect: once a MISSION_ACK says accepted, a crash cannot lose them."""
        if self.store is None:
            return
        try:
            self.store.save(items)
        except OSError as e:
            raise MissionError(f"mission store write failed ({e.strerror or e}); mission unchanged") from None

    def __len__(self) -> int:
        return len(self.items)

    # --- checks ---
    def problems(self, items: Sequence[MissionItem]) -> list[tuple[str, int]]:
        """Every problem with `items` as (reason, MAV_MISSION_RESULT); empty when they are acceptable."""
        out: list[tuple[str, int]] = []
        for i, item in enumerate(items):
            if not isinstance(item, MissionItem):
                out.append((f"item {i}: not a MissionItem ({type(item).__name__})", mavlink.MAV_MISSION_ERROR))
                continue
            if item.seq != i:
                out.append((f"item {i}: seq {item.seq} out of order (a hole or a repeat in the sequence)",
                             mavlink.MAV_MISSION_INVALID_SEQUENCE))
            out.extend(self._item_problems(item, home=(i == 0)))
        return out

    def _item_problems(self, item: MissionItem, home: bool) -> list[tuple[str, int]]:
        n = item.seq
        out: list[tuple[str, int]] = []
        if item.mission_type != MISSION_TYPE_MISSION:
            out.append((f"item {n}: mission_type {item.mission_type} (fence / rally) is not supported",
                        mavlink.MAV_MISSION_UNSUPPORTED))
        if item.command not in _COMMANDS:
            out.append((f"item {n}: command {item.command} is not supported", mavlink.MAV_MISSION_UNSUPPORTED))
            return out
        cmd = MavCmd(item.command)
        if item.frame not in _FRAMES:
            out.append((f"item {n}: frame {item.frame} is not supported", mavlink.MAV_MISSION_UNSUPPORTED_FRAME))
            return out
        for name in _PARAMS:
            v = getattr(item, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                out.append((f"item {n}: {name} is not a number", mavlink.MAV_MISSION_ERROR))
            elif math.isinf(v) or (math.isnan(v) and name not in _NAN_OK[cmd]):
                out.append((f"item {n}: {name} is {v} (must be finite)", mavlink.MAV_MISSION_ERROR))
        for name in ("x", "y", "z"):
            v = getattr(item, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                out.append((f"item {n}: {name} is {v!r} (must be finite)", mavlink.MAV_MISSION_ERROR))
        if out or home:
            return out
        if _has_place(item):
            out.extend(self._place_problems(item))
        out.extend(self._param_problems(cmd, item))
        return out

    def _place_problems(self, item: MissionItem) -> list[tuple[str, int]]:
        n, frame = item.seq, item.frame
        out: list[tuple[str, int]] = []
        if frame == MavFrame.MISSION:
            return [(f"item {n}: {MavCmd(item.command).name} needs a place, not frame MISSION (2)",
                     mavlink.MAV_MISSION_UNSUPPORTED_FRAME)]
        if frame in GLOBAL_FRAMES:
            if not _is_int_like(item.x) or abs(item.x) > 900_000_000:
                out.append((f"item {n}: latitude x = {item.x} is not an integer within +-90e7 (1e-7 deg)",
                            mavlink.MAV_MISSION_INVALID_PARAM5_X))
            if not _is_int_like(item.y) or abs(item.y) > 1_800_000_000:
                out.append((f"item {n}: longitude y = {item.y} is not an integer within +-180e7 (1e-7 deg)",
                            mavlink.MAV_MISSION_INVALID_PARAM6_Y))
            if frame in RELATIVE_FRAMES:
                if item.z > 0.0:
                    out.append((f"item {n}: altitude {item.z} m is above the surface (depth is negative "
                                f"altitude: z <= 0 in relative frames)", mavlink.MAV_MISSION_INVALID_PARAM7))
            else:
                surface = self.origin.alt_m if self.origin is not None else 0.0
                if item.z > surface:
                    out.append((f"item {n}: altitude {item.z} m above MSL is above the surface ({surface} m)",
                                mavlink.MAV_MISSION_INVALID_PARAM7))
        elif frame == MavFrame.LOCAL_NED and item.z < 0.0:
            out.append((f"item {n}: down {item.z} m is above the surface (LOCAL_NED z is down, >= 0)",
                        mavlink.MAV_MISSION_INVALID_PARAM7))
        if not out and self.depth_check is not None and item.command not in (MavCmd.NAV_LAND, MavCmd.DO_SET_HOME):
            reason = self.depth_check(self._depth(item), "depth")
            if reason:
                out.append((f"item {n}: {reason}", mavlink.MAV_MISSION_INVALID_PARAM7))
        return out

    def _depth(self, item: MissionItem) -> float:
        """The depth [m down] of a place-holding item (its frame's z; see items.py)."""
        if item.frame == MavFrame.LOCAL_NED:
            return float(item.z)
        if item.frame in RELATIVE_FRAMES:
            return -float(item.z)
        return (self.origin.alt_m if self.origin is not None else 0.0) - float(item.z)

    @staticmethod
    def _param_problems(cmd: MavCmd, item: MissionItem) -> list[tuple[str, int]]:
        n, p1, p2, p3, p4 = item.seq, item.param1, item.param2, item.param3, item.param4
        bad1, bad2 = mavlink.MAV_MISSION_INVALID_PARAM1, mavlink.MAV_MISSION_INVALID_PARAM2
        bad3, bad4 = mavlink.MAV_MISSION_INVALID_PARAM3, mavlink.MAV_MISSION_INVALID_PARAM4
        out: list[tuple[str, int]] = []
        if cmd == MavCmd.NAV_WAYPOINT:
            if p1 < 0.0:
                out.append((f"item {n}: hold time {p1} s is negative", bad1))
            if p2 < 0.0:
                out.append((f"item {n}: acceptance radius {p2} m is negative", bad2))
        elif cmd == MavCmd.NAV_LOITER_TURNS:
            if not p1 > 0.0:
                out.append((f"item {n}: turns {p1} must be > 0", bad1))
            if p3 == 0.0:
                out.append((f"item {n}: radius 0 (param3 gives radius and direction: > 0 clockwise)", bad3))
        elif cmd in (MavCmd.NAV_LOITER_TIME, MavCmd.CONDITION_DELAY):
            if p1 < 0.0:
                out.append((f"item {n}: time {p1} s is negative", bad1))
        elif cmd == MavCmd.NAV_DELAY:
            if p1 == -1.0:
                out.append((f"item {n}: a delay until a time of day (param1 -1) is not supported", bad1))
            elif p1 < 0.0:
                out.append((f"item {n}: delay {p1} s is negative", bad1))
        elif cmd == MavCmd.CONDITION_YAW:
            if not 0.0 <= p1 <= 360.0:
                out.append((f"item {n}: yaw angle {p1} deg is outside 0..360", bad1))
            if p2 < 0.0:
                out.append((f"item {n}: yaw rate {p2} deg/s is negative", bad2))
            if p3 not in (-1.0, 0.0, 1.0):
                out.append((f"item {n}: direction {p3} must be -1 (ccw), 0 (shortest) or 1 (cw)", bad3))
            if p4 not in (0.0, 1.0):
                out.append((f"item {n}: param4 {p4} must be 0 (absolute) or 1 (relative)", bad4))
        elif cmd == MavCmd.DO_CHANGE_SPEED:
            if p1 not in (0.0, 1.0, 2.0, 3.0):
                out.append((f"item {n}: speed type {p1} must be 0..3 (air, ground, climb, descent)", bad1))
            if not (p2 > 0.0 or p2 in (-1.0, -2.0)):
                out.append((f"item {n}: speed {p2} m/s must be > 0, -1 (no change) or -2 (default)", bad2))
        elif cmd == MavCmd.DO_SET_HOME:
            if p1 not in (0.0, 1.0):
                out.append((f"item {n}: param1 {p1} must be 1 (here) or 0 (the item's place)", bad1))
        return out

    def flyable_reason(self) -> str | None:
        """Why AUTO cannot run this mission (ArduSub auto_init needs items past home), or None."""
        if len(self.items) < 2:
            return "no mission: nothing beyond home (item 0)"
        if not any(it.command in NAV_COMMANDS for it in self.items[1:]):
            return "mission has no navigation command"
        if self.origin is None and any(it.frame in GLOBAL_FRAMES and _has_place(it) for it in self.items[1:]):
            return "mission uses global frames but no home origin is known"
        return None

    # --- changes ---
    def set_items(self, items: Iterable[MissionItem]) -> None:
        """Replace the mission with `items` (item 0 = home), or raise MissionError and change nothing."""
        items = tuple(items)
        problems = self.problems(items)
        if problems:
            raise MissionError("; ".join(reason for reason, _ in problems), problems[0][1])
        self._save(items)
        self.items = items
        self.current = 1 if len(items) > 1 else 0
        self.revision += 1
        self.changed += 1

    def clear(self) -> None:
        """Remove every item (MISSION_CLEAR_ALL); MissionError (nothing changes) if the store refuses."""
        self._save(())
        self.items = ()
        self.current = 0
        self.revision += 1
        self.changed += 1

    def set_current(self, seq: int) -> None:
        """Make item `seq` the current one (MISSION_SET_CURRENT), or raise MissionError and change nothing."""
        if isinstance(seq, bool) or not isinstance(seq, int):
            raise MissionError(f"current item must be an integer, got {seq!r}", mavlink.MAV_MISSION_INVALID_SEQUENCE)
        if not 0 <= seq < len(self.items):
            raise MissionError(f"no item {seq}: the mission has {len(self.items)} items",
                               mavlink.MAV_MISSION_INVALID_SEQUENCE)
        self.current = seq
        self.changed += 1
