"""Parameters the flight modes read (names as ArduSub where it has them)."""
from autopilot.params.definition import ParamDef, ParamType

PARAMS = (
    ParamDef("PILOT_YAW_RATE", ParamType.REAL32, 60.0, 5.0, 180.0, "deg/s",
             "Yaw rate commanded by a full yaw stick (STABILIZE, ALT_HOLD, POSHOLD, ACRO)"),
    ParamDef("CIRCLE_RADIUS", ParamType.REAL32, 500.0, 50.0, 20000.0, "cm",
             "CIRCLE mode radius; the centre is placed this far ahead of the vehicle (ArduPilot CIRCLE_RADIUS)"),
    ParamDef("CIRCLE_RATE", ParamType.REAL32, 5.0, -90.0, 90.0, "deg/s",
             "CIRCLE mode turn rate, positive clockwise seen from above (ArduPilot CIRCLE_RATE)"),
)
