"""The battery pack: charge integrates current, voltage falls with load and with charge used."""
from __future__ import annotations

import math

import numpy as np
import pytest

from sim.battery import Battery


def test_a_full_blue_robotics_pack_at_rest():
    b = Battery(idle_current_a=0.0)
    assert b.open_circuit_voltage_v == pytest.approx(16.8)      # 4 x 4.2 V
    assert b.voltage_v == pytest.approx(16.8)
    assert b.remaining_pct == 100.0 and b.consumed_ah == 0.0


def test_voltage_falls_with_load_by_i_r():
    b = Battery(idle_current_a=0.0)
    b.step(0.0, 0.0)
    v_rest = b.voltage_v
    b.step(0.0, 40.0)
    assert b.current_a == 40.0
    assert v_rest - b.voltage_v == pytest.approx(40.0 * 0.02)
    assert b.consumed_ah == 0.0                                  # dt = 0 draws nothing


def test_consumed_charge_integrates_current_and_idle_draw():
    b = Battery(idle_current_a=1.5)
    for _ in range(3600):                                        # an hour of 1 s steps at 8.5 A of thrust
        b.step(1.0, 8.5)
    assert b.current_a == pytest.approx(10.0)
    assert b.consumed_ah == pytest.approx(10.0)
    assert b.remaining_pct == pytest.approx(100.0 * (1 - 10.0 / 18.0))


def test_thruster_currents_are_summed():
    a, b = Battery(), Battery()
    a.step(10.0, np.array([1.0, 2.0, 3.0, 4.0]))
    b.step(10.0, 10.0)
    assert a.consumed_ah == b.consumed_ah and a.voltage_v == b.voltage_v


def test_voltage_falls_monotonically_as_the_pack_drains_to_its_minimum():
    b = Battery(idle_current_a=0.0)
    volts = []
    while b.remaining_pct > 0.0:
        b.step(60.0, 18.0)                                       # 1C: 0.3 A h per minute
        volts.append(b.open_circuit_voltage_v)
    assert len(volts) == 60
    assert np.all(np.diff(volts) < 0)
    assert volts[-1] == pytest.approx(12.0)                      # 4 x 3.0 V: the pack's minimum
    assert 14.0 < volts[29] < 15.5                               # near nominal 14.8 V at half charge
    b.step(60.0, 18.0)                                           # over-discharged: soc stays at 0
    assert b.soc == 0.0 and b.consumed_ah == pytest.approx(18.3)


@pytest.mark.parametrize("dt,current", [(-1.0, 1.0), (math.nan, 1.0), (1.0, -5.0), (1.0, math.inf),
                                        (1.0, [1.0, math.nan])])
def test_bad_steps_are_refused_and_change_nothing(dt, current):
    b = Battery()
    b.step(1.0, 5.0)
    before = (b.consumed_ah, b.current_a, b.voltage_v)
    with pytest.raises(ValueError, match="Battery.step"):
        b.step(dt, current)
    assert (b.consumed_ah, b.current_a, b.voltage_v) == before


@pytest.mark.parametrize("kw", [dict(capacity_ah=0.0), dict(cells=0), dict(cells=4.0), dict(soc=1.2),
                                dict(internal_resistance=-0.1), dict(idle_current_a=math.nan)])
def test_bad_construction_is_refused(kw):
    with pytest.raises(ValueError, match="Battery"):
        Battery(**kw)


def test_open_circuit_voltage_interpolates_the_cell_table_linearly():
    from sim.battery import OCV_CELL_V, SOC_POINTS
    b = Battery()
    for soc in (*np.linspace(0.0, 1.0, 401), 1.1):     # above full (consumed_ah < 0): held, as np.interp
        b.consumed_ah = (1.0 - soc) * b.capacity_ah
        assert b.open_circuit_voltage_v == pytest.approx(4 * np.interp(soc, SOC_POINTS, OCV_CELL_V), abs=1e-12)
