"""The test suite's shared settings (pytest loads this before any test module).

Helpers live beside the tests and are imported by their package path (the pytest settings in pyproject.toml put
the repository root on sys.path): `from tests.sitl_helpers import aligned_vehicle`.
    tests/sitl_helpers.py       a SimulatedVehicle aligned at depth, arming into a mode, recording a run
    tests/mavlink_fixtures.py   a vehicle with its MAVLink endpoint stepping in a thread; pymavlink ground stations
    tests/gcs_helpers.py        free loopback ports, a real rov-vehicle subprocess, running rov-gcs
    tests/ekf_truth.py          analytic manoeuvres and their sensor samples for the estimator tests
    tests/zenoh_listener.py     the separate process that subscribes to the Zenoh telemetry

Markers: `slow` (registered in pyproject.toml) marks the tests that start processes or external clients.
`pytest -m "not slow"` is the fast inner loop; `make test` runs everything.
"""
from __future__ import annotations


def pytest_report_header(config) -> str:
    marks = config.getoption("markexpr") or "all tests"
    return f"rov-sitl tests: {marks} (fast inner loop: pytest -m 'not slow')"
