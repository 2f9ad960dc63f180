"""What the bad-link tests share: a real rov-vehicle whose MAVLink links each go through their own seeded
impairment relay (tests/impairment.py; the vehicle sends to each relay, which forwards to a ground-station port),
the 50-item test mission and its comparison as the wire carries it, and MAVLink frames of a relay datagram.

    with ImpairedVehicle(tmp, links=2, loss=0.1, delay_s=0.1, jitter_s=0.05, dup=0.02) as iv:
        iv.relays[0], iv.gcs_ports[0]         # link 0: relay and the port its ground station listens on
        iv.url(1)                             # "udpin:127.0.0.1:PORT" for link 1
        iv.log()                              # the vehicle's console so far
        iv.restart()                          # a power cycle: the same store, not wiped

The vehicle runs at --speedup 1 (its GCS-loss failsafe counts wall time, and protocol timeouts are wall time,
so 1x keeps simulated and wall seconds one) with a wiped store and no Zenoh; the relays are seeded one after
the other from `seed`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.waypoints import Waypoint
from tests.gcs_helpers import free_port, start_vehicle, stop_vehicle
from tests.impairment import ImpairmentRelay


class ImpairedVehicle:
    def __init__(self, workdir: Path, links: int = 1, seed: int = 16, speedup: float = 1, extra=(), **impairments):
        self.workdir = Path(workdir)
        self.store = self.workdir / "store"
        self.speedup, self.extra = speedup, tuple(extra)
        self.gcs_ports = [free_port() for _ in range(links)]
        self.relays = [ImpairmentRelay(port, seed=seed + i, **impairments) for i, port in enumerate(self.gcs_ports)]
        self.proc = None

    def url(self, link: int = 0) -> str:
        return f"udpin:127.0.0.1:{self.gcs_ports[link]}"

    def start(self, wipe: bool = True) -> "ImpairedVehicle":
        links = [a for r in self.relays[1:] for a in ("--mavlink", f"udpout:127.0.0.1:{r.vehicle_port}")]
        self.proc = start_vehicle(self.store, self.relays[0].vehicle_port, "--no-zenoh", *(["-w"] if wipe else []),
                                  *links, *self.extra, speedup=self.speedup)
        return self

    def restart(self) -> None:
        """Stop the process (SIGTERM) and start it again on the same store, not wiped: a power cycle."""
        stop_vehicle(self.proc)
        self.start(wipe=False)

    def log(self) -> str:
        """The vehicle's console (stdout and stderr) since its last start."""
        return (self.workdir / "vehicle.log").read_text(errors="replace")

    def close(self) -> None:
        if self.proc is not None:
            stop_vehicle(self.proc)
        for r in self.relays:
            r.close()

    def __enter__(self) -> "ImpairedVehicle":
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc) -> None:
        self.close()


def mission(home: Waypoint, offset: float = 0.0, n: int = 50) -> list[Waypoint]:
    """home, then n - 1 LOCAL_NED waypoints (a zig-zag going north from `offset` metres, 1 to 2 m deep)."""
    return [home] + [Waypoint(seq=i, frame=mavlink.MAV_FRAME_LOCAL_NED, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                              param2=0.5, x=offset + 0.5 * i, y=2.0 * (-1) ** i, z=1.0 + 0.02 * i)
            for i in range(1, n)]


def wire(items: list[Waypoint]) -> list[tuple]:
    """Items as MISSION_ITEM_INT carries them (x, y scaled integers, float32 parameters and z), `current` aside."""
    out = []
    for w in items:
        f = w.to_message_fields()
        f32 = tuple(float(np.float32(f[k])) for k in ("param1", "param2", "param3", "param4", "z"))
        out.append((f["seq"], f["frame"], f["command"], f["autocontinue"], f["x"], f["y"]) + f32)
    return out


def same_items(a: list[Waypoint], b: list[Waypoint]) -> bool:
    return wire(a) == wire(b)


class Frames:
    """The MAVLink frames of one datagram at a time (a relay `drop` filter parses with it)."""

    def __init__(self):
        self._parser = mavlink.MAVLink(None)

    def __call__(self, data: bytes) -> list:
        try:
            return self._parser.parse_buffer(data) or []
        except mavlink.MAVError:
            return []
