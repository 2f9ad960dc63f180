"""System-wide parameters: identity, frame, arming, failsafes, navigation speeds, loop rate, statistics.

Names, ranges, units and meanings are ArduSub's (ArduPilot master, 2025) wherever ArduSub has the concept:
  ArduSub/Parameters.cpp, ArduSub/config.h, ArduSub/defines.h  (SURFACE_DEPTH, FS_*, PILOT_*, JS_*, FRAME_CONFIG)
  libraries/GCS_MAVLink/GCS.cpp                                   (MAV_SYSID, MAV_GCS_SYSID)
  libraries/AP_Arming/AP_Arming.cpp                               (ARMING_CHECK)
  libraries/AP_BattMonitor/AP_BattMonitor_Params.cpp              (BATT_*)
  libraries/AC_WPNav/AC_WPNav.cpp                                 (WPNAV_*)
  libraries/AP_Scheduler/AP_Scheduler.cpp                         (SCHED_LOOP_RATE)
  libraries/AP_Baro/AP_Baro.cpp                                   (BARO_SPEC_GRAV)
  libraries/AP_Stats/AP_Stats.cpp                                 (STAT_BOOTCNT)
Where our default differs from ArduSub's, the description says so and why.
"""
from __future__ import annotations

from autopilot.params.definition import ParamDef, ParamType

INT8, INT16, INT32, REAL32 = ParamType.INT8, ParamType.INT16, ParamType.INT32, ParamType.REAL32

# ArduSub defines.h: FS_GCS_DISABLED .. FS_GCS_SURFACE.
_FS_GCS_VALUES = {0: "Disabled", 1: "Warn only", 2: "Disarm", 3: "Enter depth hold mode",
                  4: "Enter surface mode"}
# ArduSub Parameters.cpp FRAME_CONFIG @Values; 7 Custom is how we select the paper's 5-thruster layout.
_FRAME_VALUES = {0: "BlueROV1", 1: "Vectored (BlueROV2, 6 thrusters)",
                 2: "Vectored 6DOF (BlueROV2 Heavy, 8 thrusters)", 3: "Vectored 6DOF 90",
                 4: "SimpleROV-3", 5: "SimpleROV-4", 6: "SimpleROV-5",
                 7: "Custom (the paper's 5-thruster layout, paper eq. 15)"}

PARAMS: tuple[ParamDef, ...] = (
    # --- identity (GCS.cpp; the MAV_ names replaced SYSID_THISMAV / SYSID_MYGCS in 2025) ---
    ParamDef(name="MAV_SYSID", type=INT16, default=1, min=1, max=255, units="",
             description="MAVLink system ID of this vehicle; also names its Zenoh topics (rov/<sysid>/...).",
             reboot_required=True),
    ParamDef(name="MAV_GCS_SYSID", type=INT16, default=255, min=1, max=255, units="",
             description="MAVLink system ID of the ground station whose HEARTBEAT and MANUAL_CONTROL are obeyed and "
                         "reset the GCS failsafe timer."),
    # A link budget as ArduPilot's per-channel bandwidth estimate from SERIALn_BAUD (GCS_MAVLINK::txspace):
    # telemetry streams are skipped when a link has spent its bytes; HEARTBEAT and replies never are.
    ParamDef(name="MAV_LINK_BPS", type=INT32, default=0, min=0, max=12_500_000, units="B/s",
             description="Bytes per second each MAVLink link may carry (0: no cap; 960 is a 9600-baud radio). "
                         "Telemetry streams are throttled to fit; HEARTBEAT, command ACKs and protocol replies "
                         "are always sent and count against the budget."),
    # No ArduPilot counterpart (its links are serial ports: a flood is bounded by the baud rate). Over UDP a
    # peer can send 10,000 datagrams a second; see autopilot/mavlink/receive_budget.py.
    ParamDef(name="MAV_RX_PEER_MAX", type=INT32, default=500, min=0, max=1_000_000, units="Hz",
             description="Frames per wall second the vehicle parses from one MAVLink source (UDP address or TCP "
                         "connection) that sends more than a ground station does (0: no cap). A quiet source is "
                         "served in full; sources over it share this many frames per second per link, and the "
                         "rest are dropped unparsed, counted and reported by STATUSTEXT."),
    # Older ArduPilot (ArduSub 3.x/4.0) had SYSID_SW_TYPE, 40 for ArduSub; QGC's APM plugin names it as the
    # parameter that marks the autopilot component (getDefaultComponentIdParam). Harmless, so kept.
    ParamDef(name="SYSID_SW_TYPE", type=INT8, default=40, min=0, max=127, units="",
             description="Software type ground stations use to recognise the firmware (read-only).", read_only=True,
             values={0: "ArduPlane", 4: "AntennaTracker", 10: "Copter", 20: "Rover", 40: "ArduSub"}),
    # --- frame (ArduSub Parameters.cpp) ---
    ParamDef(name="FRAME_CONFIG", type=INT8, default=2, min=0, max=7, units="",
             description="Thruster layout the allocator assumes (the nominal frame; it may differ from the true "
                         "vehicle).", reboot_required=True, values=_FRAME_VALUES),
    # --- arming (AP_Arming.cpp) ---
    ParamDef(name="ARMING_CHECK", type=INT32, default=1, min=0, max=2**31 - 1, units="",
             description="Pre-arm checks bitmask as ArduPilot: 0 none, 1 (bit 0) all; other bits select single "
                         "checks. A failed check refuses arming with its reason unless the arm is forced."),
    # --- GCS failsafe (ArduSub Parameters.cpp, config.h FS_GCS_TIMEOUT_S 5.0, defines.h) ---
    ParamDef(name="FS_GCS_ENABLE", type=INT8, default=2, min=0, max=4, units="",
             description="Action when the GCS heartbeat is lost for FS_GCS_TIMEOUT (only once a GCS has been seen, "
                         "and while armed). Depth hold is ALT_HOLD; if the mode cannot be entered the vehicle "
                         "disarms (ArduSub).", values=_FS_GCS_VALUES),
    ParamDef(name="FS_GCS_TIMEOUT", type=REAL32, default=5.0, min=0.1, max=120.0, units="s",
             description="Time without a GCS heartbeat before the GCS failsafe acts. rov-vehicle counts wall seconds "
                         "at any --speedup (ArduSub SITL counts simulated ones); an in-process SimulatedVehicle, "
                         "simulated seconds."),
    # --- EKF failsafe (ArduSub Parameters.cpp, config.h FS_EKF_ACTION_DEFAULT disabled, threshold 0.8) ---
    ParamDef(name="FS_EKF_ACTION", type=INT8, default=0, min=0, max=2, units="",
             description="Action when the EKF's velocity or compass variance exceeds FS_EKF_THRESH.",
             values={0: "Disabled", 1: "Warn only", 2: "Disarm"}),
    ParamDef(name="FS_EKF_THRESH", type=REAL32, default=0.8, min=0.0, max=10.0, units="",
             description="EKF failsafe threshold on the normalised innovation test ratios (1.0 = at the gate).",
             values={0.6: "Strict", 0.8: "Default", 1.0: "Relaxed"}),
    # --- leak, internal pressure and temperature (ArduSub Parameters.cpp, defines.h) ---
    ParamDef(name="FS_LEAK_ENABLE", type=INT8, default=1, min=0, max=2, units="",
             description="Action when the leak detector reports water inside the enclosure.",
             values={0: "Disabled", 1: "Warn only", 2: "Enter surface mode"}),
    # --- pilot input (ArduSub Parameters.cpp: default 2 Disarm, but ArduSub compiles the check out of
    #     SITL builds (failsafe.cpp #if CONFIG_HAL_BOARD != HAL_BOARD_SITL); we are a SITL whose
    #     missions and GUIDED tests fly without a joystick, so our default is Disabled) ---
    ParamDef(name="FS_PILOT_INPUT", type=INT8, default=0, min=0, max=2, units="",
             description="Action when no pilot input (MANUAL_CONTROL) arrives for FS_PILOT_TIMEOUT while armed. "
                         "Default Disabled (ArduSub: Disarm, but its SITL never runs this check).",
             values={0: "Disabled", 1: "Warn only", 2: "Disarm"}),
    ParamDef(name="FS_PILOT_TIMEOUT", type=REAL32, default=3.0, min=0.1, max=3.0, units="s",
             description="Time without pilot input before the pilot input failsafe acts."),
    # --- battery (AP_BattMonitor_Params.cpp). ArduSub's FS_BATT_ENABLE became BATT_FS_LOW_ACT
    #     (Parameters.cpp conversion_table); we use the current name. Defaults for the Blue Robotics
    #     14.8 V 18 Ah Li-ion pack (4 cells, 3.2 V a cell is low) instead of ArduPilot's 3300 mAh / 10.5 V. ---
    ParamDef(name="BATT_CAPACITY", type=INT32, default=18000, min=0, max=1_000_000, units="mAh",
             description="Capacity of the pack when full (Blue Robotics 14.8 V 18 Ah Li-ion)."),
    ParamDef(name="BATT_LOW_VOLT", type=REAL32, default=12.8, min=0.0, max=100.0, units="V",
             description="Low battery voltage (3.2 V a cell on the 4-cell pack); below it for 10 s the low-battery "
                         "failsafe acts. 0 disables the voltage check."),
    ParamDef(name="BATT_LOW_MAH", type=INT32, default=0, min=0, max=1_000_000, units="mAh",
             description="Remaining capacity below which the low-battery failsafe acts. 0 disables it."),
    ParamDef(name="BATT_FS_LOW_ACT", type=INT8, default=0, min=0, max=3, units="",
             description="Action on low battery (ArduSub's values; Sub has no 1). ArduSub's older name: "
                         "FS_BATT_ENABLE.", values={0: "Warn only", 2: "Disarm", 3: "Enter surface mode"}),
    # --- depth (ArduSub Parameters.cpp, config.h SURFACE_DEPTH_DEFAULT -10 cm) ---
    ParamDef(name="SURFACE_DEPTH", type=REAL32, default=-10.0, min=-100.0, max=0.0, units="cm",
             description="Depth reading at which the vehicle counts as surfaced (negative: below the surface); "
                         "SURFACE mode stops climbing here and depth targets shallower than it are refused."),
    ParamDef(name="BARO_SPEC_GRAV", type=REAL32, default=1.0, min=0.9, max=1.1, units="",
             description="Specific gravity of the water for depth from pressure: depth = (P - P_ground) / (9800 * "
                         "BARO_SPEC_GRAV) as ArduSub's AP_Baro.", values={1.0: "Freshwater", 1.024: "Saltwater"}),
    # --- waypoint navigation (AC_WPNav.cpp ranges). ArduPilot's defaults (500, 250, 150 cm/s) are
    #     copter figures far above the BlueROV2 Heavy's top speed (0.73-0.85 m/s surge); ours are
    #     speeds it can hold, so missions track their reference. ---
    ParamDef(name="WPNAV_SPEED", type=REAL32, default=50.0, min=10.0, max=2000.0, units="cm/s",
             description="Horizontal speed along mission legs (ArduPilot default 500, too fast for an ROV)."),
    ParamDef(name="WPNAV_RADIUS", type=REAL32, default=50.0, min=5.0, max=1000.0, units="cm",
             description="Distance to a waypoint at which it counts as reached, unless the item gives its own."),
    ParamDef(name="WPNAV_SPEED_UP", type=REAL32, default=30.0, min=10.0, max=1000.0, units="cm/s",
             description="Climbing speed on mission legs (ArduPilot default 250)."),
    ParamDef(name="WPNAV_SPEED_DN", type=REAL32, default=30.0, min=10.0, max=500.0, units="cm/s",
             description="Descending speed on mission legs (ArduPilot default 150)."),
    ParamDef(name="WPNAV_ACCEL", type=REAL32, default=50.0, min=50.0, max=500.0, units="cm/s/s",
             description="Horizontal acceleration of the mission reference (ArduPilot default 100; its minimum 50 is "
                         "ours too)."),
    # --- depth limits (autopilot/depth_limits.py). ArduSub refuses a GUIDED destination outside its fence
    #     (mode_guided.cpp guided_set_destination -> AC_Fence check_location_within_fence, FENCE_ALT_MIN the
    #     deepest) and has no sea floor parameter; ours are two plain limits with one action, as a fence that
    #     only stops: targets beyond them are refused, descents at a rate stop at them (announced once),
    #     mission items beyond them are refused at upload. The enclosure's rating, and a margin above the
    #     floor the DVL sees. ---
    ParamDef(name="NAV_DEPTH_MAX", type=REAL32, default=100.0, min=0.0, max=1000.0, units="m",
             description="Deepest depth the vehicle is sent to (the BlueROV2's 100 m depth rating): deeper GUIDED and "
                         "ALT_HOLD depth targets and mission items are refused with the reason (mission: MISSION_ACK "
                         "INVALID_PARAM7), as ArduSub refuses destinations outside FENCE_ALT_MIN; a descent at a "
                         "rate (pilot climb stick in ALT_HOLD/POSHOLD, GUIDED velocity or attitude thrust) stops "
                         "here with one STATUSTEXT. 0: no limit."),
    ParamDef(name="NAV_FLOOR_MARGIN", type=REAL32, default=1.0, min=0.0, max=20.0, units="m",
             description="Targets, descents and mission items stay this far above the sea floor the DVL sees "
                         "(estimated depth + DVL altitude, from a reading under 2 s old), as for NAV_DEPTH_MAX. "
                         "Without a DVL altitude only NAV_DEPTH_MAX applies."),
    # --- pilot (ArduSub Parameters.cpp, config.h PILOT_VELZ_MAX 500, PILOT_SPEED_DEFAULT 200) ---
    ParamDef(name="PILOT_SPEED_UP", type=REAL32, default=500.0, min=20.0, max=500.0, units="cm/s",
             description="Largest climbing speed the pilot may command in depth-holding modes."),
    ParamDef(name="PILOT_SPEED_DN", type=REAL32, default=0.0, min=0.0, max=500.0, units="cm/s",
             description="Largest descending speed the pilot may command; 0 means use PILOT_SPEED_UP (ArduSub)."),
    ParamDef(name="PILOT_SPEED", type=REAL32, default=200.0, min=10.0, max=500.0, units="cm/s",
             description="Largest horizontal speed the pilot may command in position-holding modes."),
    ParamDef(name="JS_GAIN_DEFAULT", type=REAL32, default=0.5, min=0.1, max=1.0, units="",
             description="Joystick gain at boot: pilot inputs are scaled by it (ArduSub)."),
    # --- scheduling (AP_Scheduler.cpp SCHED_LOOP_RATE, values 50..400 Hz). ArduSub runs 400 Hz; we run
    #     50 Hz: the vehicle's fastest closed-loop dynamics are a few rad/s (roll/pitch restoring
    #     1.7-1.9 rad/s, thruster 20 ms time constant), so 50 Hz is still > 25x the bandwidth, and the
    #     whole vehicle must run >= 200x real time in Python (400 Hz would cost 8x the control work). ---
    ParamDef(name="SCHED_LOOP_RATE", type=INT16, default=50, min=50, max=400, units="Hz",
             description="Rate of the control loop (estimator output, modes, PIDs, allocation). ArduSub: 400 Hz; "
                         "ours 50 Hz, ample for an ROV and cheap enough for fast simulation.", reboot_required=True,
             values={50: "50Hz", 100: "100Hz", 200: "200Hz", 250: "250Hz", 300: "300Hz", 400: "400Hz"}),
    # --- statistics (AP_Stats.cpp) ---
    ParamDef(name="STAT_BOOTCNT", type=INT32, default=0, min=0, max=2**31 - 1, units="",
             description="Number of times this vehicle has started with its parameter store (counted by the store).",
             read_only=True),
)
