"""The MAVLink endpoint: ground stations (QGroundControl, MAVProxy, MAVSDK, pymavlink) see an ArduSub vehicle.

`MavlinkEndpoint(host, urls, home=None, signing_key=None)`; `poll(t)` once per control tick.
Files: links (a link from its URL), link (what the link kinds share: peers, parsing), udp_link and tcp_link (the
sockets), receive_budget (frames parsed per source per wall second), signing (MAVLink 2
message signing), framing (packing frames), streams (message intervals), messages (messages from the autopilot's
state), commands (COMMAND_LONG/INT), targets (MANUAL_CONTROL, SET_*_TARGET), param_protocol, mission_protocol,
ftp (MAVFTP param.pck), endpoint (composes them).
"""
from autopilot.mavlink.endpoint import MavlinkEndpoint

__all__ = ["MavlinkEndpoint"]
