"""Parameters (`vehicle.param`): the MAVLink parameter protocol (PARAM_REQUEST_READ/LIST, PARAM_SET and its
PARAM_VALUE echo) and parameter files (.parm/.param/.params, gcs_tools.paramfile).
"""
from __future__ import annotations

import fnmatch
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

from gcs_tools import paramfile
from gcs_tools.client.connection import M
from gcs_tools.client.errors import BadInput, GcsError, Refused, TimedOut

if TYPE_CHECKING:
    from gcs_tools.client.vehicle import Vehicle

MISMATCHES = 3      # PARAM_VALUE echoes of another value, without a reason, before a set counts as refused


class Params:
    """The vehicle's parameters: get, set, fetch, show, save, load, diff. Names are upper-cased."""

    def __init__(self, vehicle: "Vehicle"):
        self.vehicle = vehicle
        self.types: dict[str, int] = {}       # MAV_PARAM_TYPE of each name heard, for PARAM_SET

    @staticmethod
    def _pname(msg) -> str:
        pid = msg.param_id
        return (pid.decode("ascii", "replace") if isinstance(pid, bytes) else str(pid)).split("\x00")[0]

    def get(self, name: str, timeout: float | None = None) -> float:
        """A parameter's value (PARAM_REQUEST_READ by name, asked again every second until the timeout, as set()
        sends PARAM_SET); BadInput if unknown. ArduPilot answers an unknown name with silence, so only the whole
        timeout tells one from a lossy link: three tries of a second each were all lost about one time in eight
        on a link losing 30 % each way, and a known parameter was reported unknown (test_mavlink_lossy)."""
        name = name.upper()
        timeout = self.vehicle._timeout(timeout)
        deadline = time.monotonic() + timeout
        with self.vehicle._watch("PARAM_VALUE") as w:
            while time.monotonic() < deadline:
                self.vehicle._send(lambda mav: mav.param_request_read_send(
                    self.vehicle.target_system, self.vehicle.target_component, name.encode("ascii"), -1))
                msg = w.get(lambda m: self._pname(m) == name, max(0.0, min(1.0, deadline - time.monotonic())))
                if msg is not None:
                    self.types[name] = msg.param_type
                    return float(msg.param_value)
        raise BadInput(f"unknown parameter {name} (the vehicle did not answer in {timeout:g} s)")

    def set(self, name: str, value: float, timeout: float | None = None) -> dict:
        """PARAM_SET, waiting for the PARAM_VALUE echo; Refused if the echo holds another value with the vehicle's
        reason (or MISMATCHES times without one), BadInput for a name the vehicle does not answer (ArduPilot's way
        of saying unknown). Returns the value set and how many PARAM_SETs it took."""
        name = name.upper()
        value = float(value)
        if not math.isfinite(value):
            raise BadInput(f"{name}: value must be finite, got {value!r}")
        timeout = self.vehicle._timeout(timeout)
        if name not in self.types:
            self.get(name, timeout)
        ptype = self.types[name]
        deadline = time.monotonic() + timeout
        with self.vehicle._watch("PARAM_VALUE", "STATUSTEXT") as w:
            # PARAM_SET is idempotent: sent again every second until the echo comes or the timeout ends (three
            # tries only, as before, lost all three 0.7 % of the time on a link losing 10 % each way)
            tries = mismatches = 0
            while time.monotonic() < deadline:
                self.vehicle._send(lambda mav: mav.param_set_send(
                    self.vehicle.target_system, self.vehicle.target_component, name.encode("ascii"), value, ptype))
                tries += 1
                window_end = min(deadline, time.monotonic() + 1.0)
                other = None
                # Another value is a refusal, or a late copy of an earlier PARAM_VALUE (a link that duplicates or
                # reorders delivers replies to our own PARAM_REQUEST_READ after this PARAM_SET went out, several
                # at once). So every echo of this try's window is looked at; the vehicle says why it refuses, and
                # without a reason a refusal is MISMATCHES tries answered only by another value (QGroundControl
                # also asks again before it reports a write failed).
                while (msg := w.get(lambda m: m.get_type() == "PARAM_VALUE" and self._pname(m) == name,
                                    max(0.0, window_end - time.monotonic()))) is not None:
                    if paramfile.same_value(msg.param_value, value):
                        return {"command": "param set", "name": name, "value": float(msg.param_value),
                                "tries": tries}
                    other = msg
                    if any(name in t for t in w.seen_texts):
                        break
                if other is None:
                    continue
                mismatches += 1
                reasons = w.texts()
                if any(name in r for r in reasons) or mismatches >= MISMATCHES:
                    raise Refused(f"param set {name} {value:g} refused (still {other.param_value:g})"
                                  + (f": {'; '.join(reasons)}" if reasons else ""))
        raise TimedOut(f"param set {name}: no PARAM_VALUE echo within {timeout:g} s (sent {tries} times)")

    def fetch(self, timeout: float | None = None) -> dict[str, tuple[float, int]]:
        """Every parameter {name: (value, MAV_PARAM_TYPE)}: PARAM_REQUEST_LIST, then gaps asked by index.
        timeout [s]: TimedOut when no new parameter has come for that long (a slow link takes longer in all)."""
        timeout = self.vehicle._timeout(timeout)
        deadline = time.monotonic() + timeout
        by_index: dict[int, tuple[str, float, int]] = {}
        count = None
        def request_list(mav):
            mav.param_request_list_send(self.vehicle.target_system, self.vehicle.target_component)

        with self.vehicle._watch("PARAM_VALUE") as w:
            self.vehicle._send(request_list)
            while count is None or len(by_index) < count:
                msg = w.get(lambda m: True, min(0.5, max(0.0, deadline - time.monotonic())))
                if msg is not None:
                    if msg.param_index < 0xFFFF and msg.param_count > 0:
                        count = msg.param_count
                        if msg.param_index not in by_index:
                            deadline = time.monotonic() + timeout
                        by_index[msg.param_index] = (self._pname(msg), float(msg.param_value), msg.param_type)
                    continue
                if time.monotonic() >= deadline:
                    have = len(by_index)
                    raise TimedOut(f"param list: {have} of {count or '?'} parameters, then nothing new for "
                                   f"{timeout:g} s")
                if count is None:          # the request or every answer so far was lost: ask again (as MAVProxy)
                    self.vehicle._send(request_list)
                for i in sorted(set(range(count or 0)) - set(by_index))[:32]:    # ask for what went missing
                    self.vehicle._send(lambda mav, i=i: mav.param_request_read_send(
                        self.vehicle.target_system, self.vehicle.target_component, b"", i))
        values = {n: (v, t) for n, v, t in by_index.values()}
        self.types.update({n: t for n, (_, t) in values.items()})
        return values

    def show(self, pattern: str = "*", timeout: float | None = None) -> dict[str, float]:
        """{name: value} of the parameters matching a shell pattern (case-insensitive)."""
        values = self.fetch(timeout)
        return {n: v for n, (v, _) in sorted(values.items()) if fnmatch.fnmatch(n, pattern.upper())}

    def save(self, path: str | Path, timeout: float | None = None) -> dict:
        """Write every parameter to a .parm/.param/.params file (format by extension)."""
        paramfile.file_format(path)
        values = self.fetch(timeout)
        paramfile.write(path, values, sysid=self.vehicle.target_system or 1)
        return {"command": "param save", "file": str(path), "count": len(values)}

    def load(self, path: str | Path, timeout: float | None = None) -> dict:
        """Load a parameter file by the one load rule (paramfile.plan_load, as `rov-vehicle --params`): the whole
        file checked against the vehicle's list first (unknown names, integer values, types), read-only entries
        skipped with a note, then the values that differ set all or nothing: if the vehicle refuses one (its
        range, which no MAVLink message carries), the ones already set are put back and Refused names it.
        Returns changes [[name, old, new]], changed (names), skipped [[name, why]], unchanged (count)."""
        entries = paramfile.read(path)
        vehicle = self.fetch(timeout)
        plan = paramfile.plan_load(entries, vehicle, str(path))
        changes = [(n, vehicle[n][0], v) for n, (v, _) in plan.changes.items()]
        done: list[tuple[str, float, float]] = []
        try:
            for change in changes:
                self.set(change[0], change[2], timeout)
                done.append(change)
            after = {n: v for n, (v, _) in self.fetch(timeout).items()}
            wrong = [n for n, _, new in changes if not paramfile.same_value(after[n], new)]
            if wrong:
                raise Refused("; ".join(f"{n} reads back {after[n]:g}" for n in wrong))
        except GcsError as err:
            undone = self._put_back(done, timeout)
            raise Refused(f"param load {path}: {err}; nothing changed"
                          + (f" ({len(done)} already set put back)" if done and undone else "")
                          + ("" if undone else " (putting back failed: check with param diff)")) from None
        skipped = [[n, f"read-only (the file's {e.value:g} is the saving vehicle's; kept {vehicle[n][0]:g})"]
                   for e in entries for n in plan.skipped_read_only if e.name == n]
        return {"command": "param load", "file": str(path), "entries": len(entries),
                "changes": [list(c) for c in changes], "changed": [c[0] for c in changes], "skipped": skipped,
                "unchanged": len(entries) - len(changes) - len(skipped), "failed": []}

    def _put_back(self, done: list[tuple[str, float, float]], timeout: float | None) -> bool:
        """Set the old values of the changes done, newest first; False if any could not be put back."""
        ok = True
        for name, old, _ in reversed(done):
            try:
                self.set(name, old, timeout)
            except GcsError:
                ok = False
        return ok

    def reset(self, reboot: bool = False, timeout: float | None = None) -> dict:
        """Every writable parameter back to its default: MAV_CMD_PREFLIGHT_STORAGE param1 = 2, as ArduSub
        (which keeps its statistics and says "reboot board"); then, if asked, PREFLIGHT_REBOOT_SHUTDOWN 1 and
        a wait for the vehicle to come back. Some values (frame, loop rate, sysid) act only after a reboot."""
        r = self.vehicle.command(M.MAV_CMD_PREFLIGHT_STORAGE, 2, name="param reset", timeout=timeout)
        out = {"command": "param reset", "result": r["result"], "rebooted": False}
        if reboot:
            out.update(rebooted=True, **{k: v for k, v in self.vehicle.reboot(timeout).items() if k != "command"})
        return out

    def diff(self, path: str | Path, timeout: float | None = None) -> dict:
        """Differences between a parameter file and the vehicle (see paramfile.diff)."""
        entries = paramfile.read(path)
        vehicle = {n: v for n, (v, _) in self.fetch(timeout).items()}
        return paramfile.diff({e.name: e.value for e in entries}, vehicle)

