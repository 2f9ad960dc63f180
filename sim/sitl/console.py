"""rov-vehicle's console: how to connect at start-up, then one line per event, as ArduPilot SITL's console and
MAVProxy's message window show them.

Events come from the autopilot (`events_since`: arming, refused arming with its reason, failsafes, mission steps,
parameter-store notes); what the autopilot does not announce as an event is watched here once per control tick:
mode changes (and a mission starting, which is the switch to AUTO), parameter changes (one line each, so a
`param load` from a ground station reads as the values it changed), and the GCS heard or lost (judged as the GCS
failsafe judges it: `Autopilot.gcs_silence` against FS_GCS_TIMEOUT).
"""
from __future__ import annotations

import logging
import math
from collections.abc import Sequence

log = logging.getLogger("rov-vehicle")


def client_hints(url: str) -> tuple[str, str, str]:
    """How a ground station reaches a vehicle link URL: (rov-gcs --connect URL, MAVProxy --master, QGC link)."""
    scheme, host, port = url.split(":", 2)
    if scheme == "udpout":       # the vehicle sends there: the ground station listens
        qgc = ("QGroundControl listens on UDP 14550 by default" if port == "14550"
               else f"QGroundControl: add a UDP comm link on port {port}")
        return f"udpin:{host}:{port}", f"udpin:{host}:{port}", qgc
    if scheme == "udpin":        # the vehicle listens: the ground station sends to it
        return (f"udpout:{host}:{port}", f"udpout:{host}:{port}",
                f"QGroundControl: add a UDP comm link with server {host}:{port}")
    return f"tcp:{host}:{port}", f"tcp:{host}:{port}", f"QGroundControl: add a TCP comm link to {host}:{port}"


def connect_lines(urls: Sequence[str], sysid: int, zenoh_listen: Sequence[str] | None) -> list[str]:
    """The start-up lines saying how to connect: each MAVLink URL with a rov-gcs, MAVProxy and QGC hint,
    and the Zenoh endpoint (None: Zenoh off)."""
    lines = []
    for url in urls:
        gcs, master, qgc = client_hints(url)
        lines.append(f"MAVLink {url} (sysid {sysid}): rov-gcs --connect {gcs} status | "
                     f"mavproxy.py --master {master} | {qgc}")
    if zenoh_listen is None:
        lines.append("Zenoh telemetry off (--no-zenoh)")
    else:
        lines.append(f"Zenoh telemetry rov/{sysid}/** on {', '.join(zenoh_listen)}: "
                     f"rov-gcs record run.mcap --zenoh {zenoh_listen[0]}")
    return lines


class Console:
    """Prints the vehicle's events, one log line each. attach() hooks it into a SimulatedVehicle."""

    def __init__(self, vehicle) -> None:
        self.vehicle = vehicle
        self._adopt(vehicle)

    def attach(self) -> None:
        self.vehicle.control_hooks.append(self.on_tick)
        self.vehicle.reboot_hooks.append(self._adopt)

    def _adopt(self, vehicle) -> None:
        """A (re)booted autopilot: its events from the first, its mode, its parameters."""
        ap = vehicle.autopilot
        self._ap, self._cursor = ap, 0
        self._mode = ap.mode.name
        self._gcs_state = "unseen"            # unseen -> connected -> lost -> connected ...
        ap.params.subscribe(self._param_changed)
        result = vehicle.param_load
        if result is not None and vehicle.param_file is not None:
            self.say(f"loaded {vehicle.param_file}: {len(result.changed)} changed"
                     + (f" ({', '.join(result.changed)})" if result.changed else "")
                     + (f"; read-only skipped: {', '.join(result.skipped_read_only)}"
                        if result.skipped_read_only else ""))

    def say(self, text: str) -> None:
        log.info("t=%.1f s  %s", self._ap.t, text)

    def _param_changed(self, name: str, value) -> None:
        self.say(f"param {name} = {value:g}")

    def on_tick(self, vehicle) -> None:
        ap = vehicle.autopilot
        if ap is not self._ap:          # rebooted by a hook this tick; the reboot hook adopts it
            return
        self._watch_gcs(ap)            # first: a GCS lost explains the failsafe events that follow it
        if ap.mode.name != self._mode:
            self._mode = ap.mode.name
            extra = ""
            if self._mode == "AUTO":
                extra = f": mission started, {len(ap.mission) - 1} items"
            self.say(f"mode {self._mode}{extra}")
        events, self._cursor = ap.events_since(self._cursor)
        for ev in events:
            self.say(ev.text)

    def _watch_gcs(self, ap) -> None:
        if ap.last_gcs_t == -math.inf:
            return
        silent = ap.gcs_silence()
        timeout = ap.params["FS_GCS_TIMEOUT"]
        if self._gcs_state != "connected" and silent <= timeout:
            self._gcs_state = "connected"
            self.say(f"GCS connected (sysid {ap.params['MAV_GCS_SYSID']})")
        elif self._gcs_state == "connected" and silent > timeout:
            self._gcs_state = "lost"
            self.say(f"GCS lost: no heartbeat for {timeout:g} s (FS_GCS_TIMEOUT"
                     + ("" if ap.gcs_clock is None else ", wall time") + f"), last heard at t={ap.last_gcs_t:.2f} s")
