"""Parameters the flight modes read (names as ArduSub where it has them)."""
from autopilot.params.definition import ParamDef, ParamType

PARAMS = (
    ParamDef(name="PILOT_YAW_RATE", type=ParamType.REAL32, default=60.0, min=5.0, max=180.0, units="deg/s",
             description="Yaw rate commanded by a full yaw stick (STABILIZE, ALT_HOLD, POSHOLD, ACRO)"),
    ParamDef(name="CIRCLE_RADIUS", type=ParamType.REAL32, default=500.0, min=50.0, max=20000.0, units="cm",
             description="CIRCLE mode radius; the centre is placed this far ahead of the vehicle (ArduPilot "
                         "CIRCLE_RADIUS)"),
    ParamDef(name="CIRCLE_RATE", type=ParamType.REAL32, default=5.0, min=-90.0, max=90.0, units="deg/s",
             description="CIRCLE mode turn rate, positive clockwise seen from above (ArduPilot CIRCLE_RATE)"),
)
