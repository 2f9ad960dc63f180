"""Mission items: MAVLink MISSION_ITEM_INT-shaped values and the MAV_CMD / MAV_FRAME numbers we fly.

A `MissionItem` holds the fields of MISSION_ITEM_INT in its order (without the target ids), so the
MAVLink layer maps one to the other field by field. Two conventions to know:

- x, y: for the global frames (GLOBAL 0, GLOBAL_RELATIVE_ALT 3, GLOBAL_INT 5,
  GLOBAL_RELATIVE_ALT_INT 6) latitude and longitude as integers in 1e-7 degrees, whatever the
  frame's _INT suffix (a MISSION_ITEM in float degrees is scaled by the MAVLink layer). For
  LOCAL_NED (1) north and east in metres from the home origin (MISSION_ITEM_INT carries
  metres * 1e4 there: the MAVLink layer divides). For MISSION (2) unused.
- z: in the global frames altitude in metres, up. Depth is negative altitude: in the relative
  frames (3, 6) z = -depth, so z <= 0 under water (ArduSub); in the absolute frames (0, 5) z is
  above mean sea level and the surface is the home origin's altitude. In LOCAL_NED z is down, as
  the frame's name says (z >= 0 under water).

In the global frames x = y = 0 means "here" (the current horizontal position), as in ArduPilot.
MAVLink's NaN means "default" in a few parameters (the yaw param4 of the NAV items, which
QGroundControl sends as NaN); we accept it there only (see mission.py).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink   # the one dialect the vehicle loads (the endpoint speaks it)


class MavCmd(IntEnum):
    """The MAV_CMD numbers a mission may hold (ArduSub's list, ardusub_conventions.md "Missions")."""
    NAV_WAYPOINT = mavlink.MAV_CMD_NAV_WAYPOINT              # 16: param1 hold [s], param2 acceptance radius [m]
    NAV_LOITER_UNLIM = mavlink.MAV_CMD_NAV_LOITER_UNLIM      # 17: hold at x, y, z until the mission is changed
    NAV_LOITER_TURNS = mavlink.MAV_CMD_NAV_LOITER_TURNS      # 18: param1 turns, param3 radius [m] (+ clockwise)
    NAV_LOITER_TIME = mavlink.MAV_CMD_NAV_LOITER_TIME        # 19: param1 time [s] at x, y, z
    NAV_LAND = mavlink.MAV_CMD_NAV_LAND                      # 21: surface (at x, y if given)
    NAV_DELAY = mavlink.MAV_CMD_NAV_DELAY                    # 93: param1 hold position for [s]
    CONDITION_DELAY = mavlink.MAV_CMD_CONDITION_DELAY        # 112: param1 delay the DO items after it [s]
    CONDITION_YAW = mavlink.MAV_CMD_CONDITION_YAW            # 115: param1 deg, param2 deg/s, param3 dir, param4 rel
    DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED        # 178: param1 type, param2 speed [m/s]
    DO_SET_HOME = mavlink.MAV_CMD_DO_SET_HOME                # 179: param1 1 = here, else x, y, z


class MavFrame(IntEnum):
    """The MAV_FRAME numbers an item may use."""
    GLOBAL = mavlink.MAV_FRAME_GLOBAL                                     # 0
    LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED                               # 1
    MISSION = mavlink.MAV_FRAME_MISSION                                   # 2
    GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT           # 3
    GLOBAL_INT = mavlink.MAV_FRAME_GLOBAL_INT                             # 5
    GLOBAL_RELATIVE_ALT_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT   # 6


# Navigation commands: the vehicle moves or holds while one runs (AP_Mission::is_nav_cmd: id < MAV_CMD_NAV_LAST).
NAV_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TURNS,
                          MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LAND, MavCmd.NAV_DELAY})
# Commands whose x, y, z are a place (NAV_LAND's is optional: 0, 0 surfaces where the vehicle is).
LOCATION_COMMANDS = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TURNS,
                               MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LAND})
GLOBAL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT,
                           MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
RELATIVE_FRAMES = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One MISSION_ITEM_INT without its target ids. Units and frames: see the module docstring."""
    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int | float = 0
    y: int | float = 0
    z: float = 0.0
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def is_nav(self) -> bool:
        """True for a navigation command (the vehicle flies it); False for DO_ and CONDITION_ items."""
        return self.command in NAV_COMMANDS

    @classmethod
    def waypoint_ned(cls, seq: int, north: float, east: float, down: float,
                     hold_s: float = 0.0, radius_m: float = 0.0) -> MissionItem:
        """A NAV_WAYPOINT in LOCAL_NED [m]; radius 0 means WPNAV_RADIUS."""
        return cls(seq, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, param1=hold_s, param2=radius_m,
                   x=north, y=east, z=down)

    @classmethod
    def waypoint_global(cls, seq: int, lat_deg: float, lon_deg: float, depth_m: float,
                        hold_s: float = 0.0, radius_m: float = 0.0) -> MissionItem:
        """A NAV_WAYPOINT in GLOBAL_RELATIVE_ALT_INT at depth_m below the surface (z = -depth)."""
        return cls(seq, MavFrame.GLOBAL_RELATIVE_ALT_INT, MavCmd.NAV_WAYPOINT, param1=hold_s, param2=radius_m,
                   x=int(round(lat_deg * 1e7)), y=int(round(lon_deg * 1e7)), z=-depth_m)

    @classmethod
    def helix_ned(cls, seq: int, centre_north: float, centre_east: float, end_down: float,
                  radius_m: float, turns: float, clockwise: bool = True) -> MissionItem:
        """A NAV_LOITER_TURNS in LOCAL_NED: flown as a helix when end_down differs from the depth at entry."""
        return cls(seq, MavFrame.LOCAL_NED, MavCmd.NAV_LOITER_TURNS, param1=turns,
                   param3=radius_m if clockwise else -radius_m, x=centre_north, y=centre_east, z=end_down)

    @classmethod
    def action(cls, seq: int, command: int, param1: float = 0.0, param2: float = 0.0,
                param3: float = 0.0, param4: float = 0.0) -> MissionItem:
        """A DO_ / CONDITION_ / NAV_DELAY item in the MISSION frame."""
        return cls(seq, MavFrame.MISSION, command, param1=param1, param2=param2, param3=param3, param4=param4)
