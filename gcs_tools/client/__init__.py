"""A ground station's connection to one ArduSub-compatible vehicle, on pymavlink: `Vehicle` is the front door.

    from gcs_tools.client import Vehicle
    with Vehicle("udpin:127.0.0.1:14550") as v:
        v.set_mode("GUIDED"); v.arm(); v.goto(5, 0, 3); v.wait_position(5, 0, 3, tol=0.3, timeout=120)
        v.param.set("PSC_POSXY_P", 1.2); v.mission.download()

Files: vehicle.py (`Vehicle`: state, arming, modes, waits; the behaviour it follows), connection.py (the link,
reader and heartbeat threads, waits, COMMAND_LONG/ACK), params.py (`vehicle.param`), missions.py
(`vehicle.mission`, the helix), targets.py (`vehicle.targets`: GUIDED position, depth, attitude), errors.py.
"""
import os

os.environ.setdefault("MAVLINK20", "1")      # before pymavlink loads its dialect: signing needs MAVLink 2

from gcs_tools.client.connection import (  # noqa: E402
    DEFAULT_URL, GCS_COMPID, GCS_SYSID, MAX_HEARTBEAT_HZ, M, Connection, Text, check_port_free, check_url,
    load_signing_key, write_tlog_frame)
from gcs_tools.client.errors import BadInput, GcsError, NoVehicle, PortInUse, Refused, TimedOut  # noqa: E402
from gcs_tools.client.missions import (  # noqa: E402
    HOLDABLE_SPEED_M_S, PAPER_DEPTH_PER_TURN_M, PAPER_RADIUS_M, Missions)
from gcs_tools.client.params import Params  # noqa: E402
from gcs_tools.client.targets import Targets  # noqa: E402
from gcs_tools.client.vehicle import (  # noqa: E402
    ARM_FORCE, DISARM_FORCE, MODE_NAMES, MODES, STATE_NAMES, Vehicle, connect, mode_number)

__all__ = ["ARM_FORCE", "DEFAULT_URL", "DISARM_FORCE", "GCS_COMPID", "GCS_SYSID", "HOLDABLE_SPEED_M_S", "M",
           "MAX_HEARTBEAT_HZ", "MODES", "MODE_NAMES", "PAPER_DEPTH_PER_TURN_M", "PAPER_RADIUS_M", "STATE_NAMES",
           "BadInput", "Connection", "GcsError", "Missions", "NoVehicle", "Params", "PortInUse", "Refused", "Targets",
           "Text", "TimedOut", "Vehicle", "check_port_free", "check_url", "connect", "load_signing_key", "mode_number",
           "write_tlog_frame"]
