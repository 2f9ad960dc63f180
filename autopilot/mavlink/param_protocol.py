"""The MAVLink parameter protocol with ArduPilot's conventions (GCS_Param.cpp).

- PARAM_REQUEST_LIST: every PARAM_VALUE with its index and the count, streamed a bounded number per
  poll (`pump`) so a list request never stalls the control loop; a new request restarts the stream.
- PARAM_REQUEST_READ: by index when param_index >= 0, else by name.
- PARAM_SET: unknown names and NaN/Inf values get no reply (ArduPilot ignores them; MAVProxy then reports
  the name unknown). A read-only parameter, or a value the store refuses, is answered with the unchanged
  value and a STATUSTEXT saying why ("Param write denied (NAME)" as ArduPilot). A valid set is saved by
  the store and echoed as PARAM_VALUE on every link, which is what MAVProxy and QGC wait for.
- Integer parameters keep their MAV_PARAM_TYPE but travel as the number cast to float (ArduPilot's
  "float cast" convention, not PX4's bytewise one).
"""
from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

PARAMS_PER_POLL = 128   # PARAM_VALUEs sent per poll while a list is streaming


def _name(raw) -> str:
    if isinstance(raw, (bytes, bytearray)):
        raw = raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0].strip()


def param_value_message(params, name: str) -> mavlink.MAVLink_param_value_message:
    """PARAM_VALUE for one parameter (float-cast value, its own MAV_PARAM_TYPE, index and count)."""
    return mavlink.MAVLink_param_value_message(
        name.encode("ascii"), float(params[name]), int(params.definition(name).type),
        len(params), params.index(name))


def wire_value(definition, value: float):
    """The value a PARAM_SET carries, as the store expects it: integer types rounded when the float is an
    integer to within float32 precision (a float32 cannot hold every int32), else left for the store to
    refuse."""
    if definition.type.is_integer:
        nearest = round(value)
        if abs(value - nearest) <= max(1e-3, abs(nearest) * 1e-7):
            return int(nearest)
    return float(value)


class ParamProtocol:
    """Parameter protocol state: which peers are being sent the list, and from which index."""

    def __init__(self):
        self._streams: dict[object, int] = {}   # peer -> next index to send

    def request_list(self, peer) -> None:
        """Start (or restart) streaming the whole list to a peer."""
        self._streams[peer] = 0

    def forget(self, peer) -> None:
        self._streams.pop(peer, None)

    @property
    def streaming(self) -> bool:
        return bool(self._streams)

    def pump(self, params, budget: int = PARAMS_PER_POLL, may_send=None) -> list:
        """The next PARAM_VALUEs of the running list streams: [(peer, message)], at most `budget`.
        may_send(peer) -> bool, asked before each value: False pauses that peer's stream (the receive budget)."""
        out = []
        if params is None:
            return out
        names = params.names()
        for peer in list(self._streams):
            if getattr(peer, "closed", False):
                del self._streams[peer]
                continue
            i = self._streams[peer]
            while i < len(names) and len(out) < budget and (may_send is None or may_send(peer)):
                out.append((peer, param_value_message(params, names[i])))
                i += 1
            if i >= len(names):
                del self._streams[peer]
            else:
                self._streams[peer] = i
            if len(out) >= budget:
                break
        return out

    def request_read(self, params, msg):
        """PARAM_VALUE answering PARAM_REQUEST_READ, or None for an unknown index or name."""
        names = params.names()
        if msg.param_index >= 0:
            if msg.param_index >= len(names):
                return None
            return param_value_message(params, names[msg.param_index])
        name = _name(msg.param_id)
        if name not in params:
            return None
        return param_value_message(params, name)

    def set(self, params, msg):
        """Apply PARAM_SET. Returns (param_value or None, statustext or None); (None, None) = no reply."""
        name = _name(msg.param_id)
        value = msg.param_value
        if not name or name not in params or not math.isfinite(value):
            return None, None
        definition = params.definition(name)
        if definition.read_only:
            return (param_value_message(params, name),
                    (mavlink.MAV_SEVERITY_WARNING, f"Param write denied ({name})"))
        try:
            params[name] = wire_value(definition, value)
        except ValueError as exc:
            return (param_value_message(params, name),
                    (mavlink.MAV_SEVERITY_WARNING, f"Param write denied ({name}): {exc}"))
        return param_value_message(params, name), None
