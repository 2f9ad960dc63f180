"""Regression tests for bugs found in the cross-package review (each fails without its fix)."""
from __future__ import annotations

import pytest

from autopilot.autopilot import Autopilot
from autopilot.mavlink import telemetry
from autopilot.params import Params, registry


def _autopilot(home=(47.0, 8.0, 0.0)) -> Autopilot:
    return Autopilot(Params(definitions=registry.collect()), home=home)


def test_home_position_reports_the_home_set_by_the_mission():
    ap = _autopilot()
    north_east = ap.origin.geo_from_ned([10.0, -5.0, 0.0])
    ap.home = north_east                  # what DO_SET_HOME in a mission does (Autopilot._mission_events)
    msg = telemetry.home_position(ap, 1.0)
    assert msg.latitude == round(north_east[0] * 1e7) and msg.longitude == round(north_east[1] * 1e7)
    assert (msg.x, msg.y, msg.z) == pytest.approx((10.0, -5.0, 0.0), abs=0.02)
