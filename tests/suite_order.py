"""The order the test files go to `make test`'s workers: the longest first (tests/conftest.py sorts by it).

pytest-xdist hands whole files (--dist loadfile) to its three workers in the order it is given; by default it
reorders them by their number of tests, which sends the files of a few long tests (a browser waiting for its first
frame, a lab sweep, a 30 %-loss link) last, and the suite then ends with one worker busy on one of them while two
sit idle. Longest first (LPT scheduling) puts them at the start, where the short ones fill in around them; the
Makefile passes --no-loadscope-reorder so that xdist keeps this order.

FILE_SECONDS holds each file's wall time in a whole `make test` run on the 2-core machine (setup, call and teardown
of its tests summed); files not listed count as 1 s. To measure them again and print a new table:

    .venv/bin/python -m pytest -q -n 3 --dist loadfile --durations=0 | .venv/bin/python -m tests.suite_order
"""
from __future__ import annotations

import re
import sys
from collections import defaultdict

# make test with --durations=0 at 1eddce1, 2026-12-17, xdist's own order (1221 passed in 10 min 32 s on a slow day);
# tests/test_view.py was measured before its vehicle went to 3x and its browser window to 1120x630 (alone: 66 s of
# wall and 74 s of CPU before, 31 s and 22 s after). The order only needs the ranks.
FILE_SECONDS = {
    "tests/test_view.py": 282,
    "tests/test_mavlink_lossy.py": 136,
    "tests/test_gcs_cli.py": 131,
    "tests/test_mavlink_fuzz.py": 111,
    "tests/test_mavlink_impaired.py": 108,
    "tests/test_lab_recordings.py": 106,
    "tests/test_campaign.py": 100,
    "tests/test_demo.py": 71,
    "tests/test_lab_tune.py": 69,
    "tests/test_gcs_links.py": 62,
    "tests/test_lab_docs.py": 43,
    "tests/test_mcap.py": 35,
    "tests/test_gcs_session.py": 35,
    "tests/test_lab_all.py": 34,
    "tests/test_view_data.py": 32,
    "tests/test_gcs_record.py": 30,
    "tests/test_lab_reports.py": 28,
    "tests/test_mavlink_slow_radio.py": 24,
    "tests/test_mavlink_receive_budget.py": 22,
    "tests/test_lab_connected.py": 20,
    "tests/test_mavlink_heartbeat.py": 18,
    "tests/test_plot_failsafe.py": 18,
    "tests/test_examples.py": 16,
    "tests/test_sensors.py": 16,
    "tests/test_cli_conventions.py": 14,
    "tests/test_bench_startup_kernels.py": 13,
    "tests/test_zenoh_telemetry.py": 13,
    "tests/test_mavlink_outage.py": 13,
    "tests/test_mavlink_clients.py": 10,
    "tests/test_gcs_keys.py": 10,
    "tests/test_ekf.py": 9,
    "tests/test_gcs_param_read_lost.py": 9,
    "tests/test_vehicle_console.py": 9,
    "tests/test_sitl_control.py": 9,
    "tests/test_references.py": 7,
    "tests/test_gcs_lost_ack.py": 7,
    "tests/test_mavlink_endpoint.py": 7,
    "tests/test_vehicle_limits.py": 6,
    "tests/test_depth_limits_mavlink.py": 5,
    "tests/test_ardupilot_json.py": 5,
    "tests/test_make_kernels.py": 5,
    "tests/test_compiled.py": 4,
    "tests/test_plant_physics.py": 4,
    "tests/test_failsafes.py": 3,
    "tests/test_sitl_modes.py": 3,
    "tests/test_sitl_missions.py": 3,
    "tests/test_gcs_heartbeat_rate.py": 3,
    "tests/test_mavlink_framing.py": 3,
    "tests/test_vehicle_process.py": 3,
    "tests/test_param_store.py": 2,
}


def file_seconds(path: str) -> float:
    """The measured wall time of a test file (its path from the repository root, e.g. tests/test_view.py)."""
    return FILE_SECONDS.get(path, 1.0)


def main() -> None:
    """Read pytest's --durations=0 report on stdin and print FILE_SECONDS for it, the longest first."""
    line = re.compile(r"^\s*([\d.]+)s\s+(setup|call|teardown)\s+(tests/[^:]+\.py)::")
    total: dict[str, float] = defaultdict(float)
    for text in sys.stdin:
        m = line.match(text)
        if m:
            total[m.group(3)] += float(m.group(1))
    print("FILE_SECONDS = {")
    for path, seconds in sorted(total.items(), key=lambda kv: -kv[1]):
        if seconds >= 2.0:
            print(f'    "{path}": {seconds:.0f},')
    print("}")


if __name__ == "__main__":
    main()
