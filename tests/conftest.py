"""The test suite's shared settings (pytest loads this before any test module).

Helpers live beside the tests and are imported by their package path (the pytest settings in pyproject.toml put
the repository root on sys.path): `from tests.sitl_helpers import aligned_vehicle`.
    tests/sitl_helpers.py       a SimulatedVehicle aligned at depth, arming into a mode, recording a run
    tests/mavlink_fixtures.py   a vehicle with its MAVLink endpoint stepping in a thread; pymavlink ground stations
    tests/gcs_helpers.py        free loopback ports, a real rov-vehicle subprocess, running rov-gcs
    tests/ekf_truth.py          analytic manoeuvres and their sensor samples for the estimator tests
    tests/zenoh_listener.py     the separate process that subscribes to the Zenoh telemetry
    tests/impairment.py         a seeded loopback UDP relay: loss, delay and jitter, duplication, a bandwidth cap
    tests/impaired_vehicle.py   a real rov-vehicle behind such relays; the bad-link tests' mission and frames
    tests/mavproxy_process.py   mavproxy.py as a subprocess driven through stdin/stdout

Order: the longest files first (tests/suite_order.py), for make test's workers.

Markers: `slow` (registered in pyproject.toml) marks the tests that start processes or external clients.
`pytest -m "not slow"` is the fast inner loop; `make test` runs everything.

Fixtures: `terminal_stderr`, a real pseudo-terminal to put on sys.stderr (what tools show a person at a terminal).
"""
from __future__ import annotations

import fcntl
import os
import select
import struct
import sys
import termios

import pytest

from tests.suite_order import file_seconds


def pytest_collection_modifyitems(config, items) -> None:
    """The longest test files first (tests/suite_order.py): make test's workers take whole files in this order. The
    sort is stable, so each file's tests stay together and in their order."""
    items.sort(key=lambda item: -file_seconds(item.nodeid.split("::", 1)[0]))


def pytest_report_header(config) -> str:
    marks = config.getoption("markexpr") or "all tests"
    return f"rov-sitl tests: {marks} (fast inner loop: pytest -m 'not slow')"


class Terminal:
    """A 100-column pseudo-terminal (os.openpty). attach() makes it sys.stderr, from then until the test ends
    (call it in the test itself: pytest re-points sys.stderr at its capture between setup and the test);
    written() returns what has been written to it since the last call. Writers must stay small (the pty
    buffer holds a few kB)."""

    def __init__(self, monkeypatch):
        self._monkeypatch = monkeypatch
        self._master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))     # rows, columns
        self.file = os.fdopen(slave, "w")

    def attach(self) -> "Terminal":
        self._monkeypatch.setattr(sys, "stderr", self.file)
        return self

    def written(self) -> str:
        self.file.flush()
        chunks = []
        while select.select([self._master], [], [], 0.2)[0]:
            data = os.read(self._master, 65536)
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks).decode(errors="replace")

    def close(self) -> None:
        self._monkeypatch.undo()
        self.file.close()
        os.close(self._master)


@pytest.fixture
def terminal_stderr(monkeypatch):
    """A Terminal to put on sys.stderr (see Terminal): what tools show a person at a terminal."""
    terminal = Terminal(monkeypatch)
    yield terminal
    terminal.close()
