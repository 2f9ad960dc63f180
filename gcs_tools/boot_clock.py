"""One timeline across a vehicle's reboots, for recordings and the logs converted or plotted from them.

A vehicle's clock restarts at zero when it reboots (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, `rov-gcs param reset
--reboot`): MAVLink's time_boot_ms does, as ArduPilot's does, and so does the Zenoh telemetry's time, which counts the
same clock (docs/telemetry.md). Stamped as it comes, a recording that spans a reboot would lay the second boot over
the first (MCAP readers and plots would show time jumping back to 0). BootClock maps each stream's clock onto one
timeline that goes on where the last boot ended: before any reboot it is the vehicle's clock unchanged.

A stream (a MAVLink message type, a telemetry topic) whose clock goes back by more than REBOOT_BACK_S from its own last
value starts a new boot. Within one boot the streams' clocks are not in one order (a message sampled earlier can be
sent later; an acoustic fix carries its time of validity, up to its latency before it arrives), so the test is per
stream and the margin is wide; a stream that has not been heard in the present boot is taken to be in it.
"""
from __future__ import annotations

import math

REBOOT_BACK_S = 1.0     # a stream's clock going back by more than this [s] is a new boot


class BootClock:
    """time(stream, t): t [s] on the vehicle's clock (since its boot) -> s on the recording's timeline.
    now: the last time returned (for messages that carry no clock); reboots: (timeline s where the new boot starts,
    the vehicle clock the stream had reached before it) for each reboot seen."""

    def __init__(self) -> None:
        self._boot = 0                               # boots seen before the present one
        self._offset = 0.0                           # timeline time of the present boot's zero
        self._end = -math.inf                        # the latest timeline time so far
        self._last: dict[str, tuple[int, float]] = {}    # stream -> (its boot, its last vehicle clock)
        self.now = math.nan
        self.reboots: list[tuple[float, float]] = []

    def time(self, stream: str, t: float) -> float:
        last = self._last.get(stream)
        if last is not None and last[0] == self._boot and t < last[1] - REBOOT_BACK_S:
            self._boot += 1
            self._offset = self._end                 # the new boot's zero where the last boot ended
            self.reboots.append((self._end, last[1]))
        self._last[stream] = (self._boot, t)
        self.now = self._offset + t
        if self.now > self._end:
            self._end = self.now
        return self.now
