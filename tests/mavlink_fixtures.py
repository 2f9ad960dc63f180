"""Shared helpers for the MAVLink tests: a simulated vehicle with its endpoint running in a thread at a
speedup, and pymavlink ground stations on 127.0.0.1 ephemeral ports.

Imported by tests/test_mavlink_*.py as `from tests.mavlink_fixtures import ...` (see tests/conftest.py).
"""
from __future__ import annotations

import math
import socket
import threading
import time
from contextlib import contextmanager

import pytest
from pymavlink import mavutil

from autopilot.mavlink import MavlinkEndpoint
from sim.sitl import SimulatedVehicle
from sim.sitl.main import run_paced

GCS_SYSID = 255


class Out:
    """A file-like that collects the frames a pymavlink MAVLink object packs: MAVLink(Out(), system, component)."""

    def __init__(self):
        self.frames: list[bytes] = []

    def write(self, buf):
        self.frames.append(bytes(buf))


def polled_endpoint(vehicle: SimulatedVehicle, rcvbuf: int | None = None) -> tuple[MavlinkEndpoint, socket.socket]:
    """An endpoint of `vehicle` on udpin:127.0.0.1 (a free port), polled at every control tick of the test's own
    vehicle.run(), and a ground UDP socket bound to 127.0.0.1 (non-blocking, with a receive buffer of `rcvbuf`
    bytes, when rcvbuf is given). The caller closes both."""
    ep = MavlinkEndpoint(vehicle, ["udpin:127.0.0.1:0"])
    vehicle.control_hooks.append(lambda v: ep.poll(v.time_s))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if rcvbuf is not None:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.bind(("127.0.0.1", 0))
    if rcvbuf is not None:
        s.setblocking(False)
    return ep, s


class RunningVehicle:
    """A SimulatedVehicle whose endpoint is polled every control tick, stepped in a background thread at
    `speedup` x real time. `lock` serialises the test's direct reads of the vehicle with the stepping."""

    def __init__(self, urls, speedup: float = 10.0, signing_key=None, **vehicle_kwargs):
        self.vehicle = SimulatedVehicle(**vehicle_kwargs)
        self.endpoint = MavlinkEndpoint(self.vehicle, urls, signing_key=signing_key)
        self.vehicle.control_hooks.append(lambda v: self.endpoint.poll(v.time_s))
        self.speedup = speedup
        self.lock = threading.Lock()
        self._stop = {"now": False}
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.error: BaseException | None = None

    def port(self, i: int = 0) -> int:
        return self.endpoint.links[i].local_address[1]

    def _run(self) -> None:
        try:
            # rov-vehicle's own pacing loop: the endpoint answers between control ticks too.
            run_paced(self.vehicle, self.speedup, math.inf, self._stop, endpoint=self.endpoint, lock=self.lock)
        except BaseException as exc:  # noqa: BLE001 - reported by stop()
            self.error = exc

    def start(self) -> "RunningVehicle":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop["now"] = True
        self._thread.join(timeout=10)
        self.endpoint.close()
        if self.error is not None:
            raise self.error
        assert self.endpoint.counts["handler_errors"] == 0, self.endpoint.last_error


@contextmanager
def running_vehicle(urls=("udpin:127.0.0.1:0",), speedup: float = 10.0, **kwargs):
    rv = RunningVehicle(list(urls), speedup=speedup, **kwargs).start()
    try:
        yield rv
    finally:
        rv.stop()


@contextmanager
def gcs(url: str, source_system: int = GCS_SYSID, **kwargs):
    """A pymavlink ground station; closed on exit."""
    conn = mavutil.mavlink_connection(url, source_system=source_system, source_component=190, **kwargs)
    if hasattr(conn, "port") and hasattr(conn.port, "setsockopt"):
        # A test that pauses reading (sleeps) must not lose the reply it then waits for: at --speedup 10 the
        # streams fill the default UDP receive buffer (~200 datagrams) in a fraction of a second.
        conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 * 1024 * 1024)
    try:
        yield conn
    finally:
        conn.close()


def hello(conn, timeout: float = 10.0):
    """Send heartbeats until the vehicle's heartbeat arrives (the vehicle answers a udpin peer once heard)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and hb.get_srcComponent() == 1:
            conn.target_system, conn.target_component = hb.get_srcSystem(), 1
            return hb
    pytest.fail("no HEARTBEAT from the vehicle")


def wait_for(conn, type_, condition=lambda m: True, timeout: float = 10.0, heartbeat: bool = True):
    """The first message of `type_` meeting `condition`; keeps the GCS heartbeat going meanwhile."""
    deadline = time.monotonic() + timeout
    last_hb = 0.0
    while time.monotonic() < deadline:
        if heartbeat and time.monotonic() - last_hb > 0.02:     # 1 s simulated at 50x, inside FS_GCS_TIMEOUT
            conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last_hb = time.monotonic()
        m = conn.recv_match(type=type_, blocking=True, timeout=0.02)
        if m is not None and condition(m):
            return m
    return None


def command(conn, cmd: int, *params, timeout: float = 5.0):
    """COMMAND_LONG and its COMMAND_ACK (None if none came)."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, conn.target_component, cmd, 0, *p)
    return wait_for(conn, "COMMAND_ACK", lambda m: m.command == cmd, timeout=timeout)


def fetch_params(conn, timeout: float = 10.0) -> dict:
    """The whole parameter list by PARAM_REQUEST_LIST: {index: PARAM_VALUE}."""
    conn.mav.param_request_list_send(conn.target_system, conn.target_component)
    got: dict = {}
    count = None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and (count is None or len(got) < count):
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None:
            got[m.param_index] = m
            count = m.param_count
    return got
