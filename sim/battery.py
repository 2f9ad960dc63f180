"""The battery: a Li-ion pack fed by the thrusters' current plus the electronics' idle draw.

Defaults are Blue Robotics' Lithium-ion Battery (14.8 V, 18 Ah), part BR-100842: 4 cells in series,
16.8 V full (4.2 V/cell), 14.8 V nominal, 12.0 V minimum (3.0 V/cell), 60 A continuous
(bluerobotics.com/learn/battery-info). Model: coulomb counting plus a resistive drop,
    consumed_ah += (I_thrusters + I_idle) dt / 3600,   soc = 1 - consumed_ah / capacity_ah,
    V = cells * OCV(soc) - I R.
OCV(soc) is a generic NMC Li-ion cell curve (3.0 V empty, 3.7 V near half, 4.2 V full), not a
measurement of this pack. The 0.02 ohm pack resistance (5 mohm a cell, four in series) is an assumption of
the order of large Li-ion cells' internal resistance, not a measured or published figure for this pack.
Idle current 1.0 A: estimate for a BlueROV2's electronics at rest (Raspberry Pi 4, Navigator, camera,
tether interface, idle ESCs: about 15 W at 14.8 V), lights off.
"""
from __future__ import annotations

import bisect
import math

import numpy as np

# Open-circuit voltage per cell against state of charge: generic NMC Li-ion (approximate).
SOC_POINTS = (0.00, 0.05, 0.10, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00)
OCV_CELL_V = (3.00, 3.30, 3.45, 3.55, 3.62, 3.68, 3.74, 3.80, 3.88, 3.96, 4.06, 4.20)


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) \
        and math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"Battery: {name} = {value!r} must be a finite number {'>=' if allow_zero else '>'} 0")
    return float(value)


class Battery:
    """A pack of `cells` in series. step(dt, current_a) with the thrusters' total current [A];
    voltage_v [V], current_a (total, idle included) [A], consumed_ah [A h], remaining_pct [%]."""

    def __init__(self, capacity_ah: float = 18.0, cells: int = 4, internal_resistance: float = 0.02,
                 idle_current_a: float = 1.0, soc: float = 1.0):
        self.capacity_ah = _positive("capacity_ah", capacity_ah)
        if not isinstance(cells, int) or isinstance(cells, bool) or cells < 1:
            raise ValueError(f"Battery: cells = {cells!r} must be a positive integer")
        self.cells = cells
        self.internal_resistance = _positive("internal_resistance", internal_resistance, allow_zero=True)
        self.idle_current_a = _positive("idle_current_a", idle_current_a, allow_zero=True)
        soc = _positive("soc", soc, allow_zero=True)
        if soc > 1.0:
            raise ValueError(f"Battery: soc = {soc!r} must be within [0, 1]")
        self.consumed_ah = (1.0 - soc) * self.capacity_ah
        self.current_a = self.idle_current_a

    @property
    def soc(self) -> float:
        """State of charge in [0, 1] (0 once the rated capacity is used up)."""
        return max(0.0, 1.0 - self.consumed_ah / self.capacity_ah)

    @property
    def remaining_pct(self) -> float:
        return 100.0 * self.soc

    @property
    def open_circuit_voltage_v(self) -> float:
        # linear between the table's points, as np.interp (which costs ~10x this on a scalar and two tuples)
        soc = min(self.soc, 1.0)    # np.interp holds the end values outside the table
        i = min(max(bisect.bisect_right(SOC_POINTS, soc) - 1, 0), len(SOC_POINTS) - 2)
        x0, x1, v0, v1 = SOC_POINTS[i], SOC_POINTS[i + 1], OCV_CELL_V[i], OCV_CELL_V[i + 1]
        return self.cells * float(v0 + (v1 - v0) * (soc - x0) / (x1 - x0))

    @property
    def voltage_v(self) -> float:
        """Terminal voltage under the present load: OCV(soc) minus the drop across R."""
        return self.open_circuit_voltage_v - self.current_a * self.internal_resistance

    def step(self, dt: float, current_a) -> None:
        """Draw the thrusters' current_a [A] (a number, or one per thruster: summed) plus the idle
        current for dt [s]. Bad input raises ValueError and changes nothing."""
        if isinstance(current_a, (int, float)) and not isinstance(current_a, bool):
            load = float(current_a)
        else:
            load = float(np.sum(np.asarray(current_a, dtype=float)))
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"Battery.step: dt = {dt!r} must be finite and >= 0")
        if not (math.isfinite(load) and load >= 0.0):
            raise ValueError(f"Battery.step: current_a = {current_a!r} must be finite and >= 0 (no charging model)")
        self.current_a = load + self.idle_current_a
        self.consumed_ah += self.current_a * dt / 3600.0

    def __repr__(self) -> str:
        return (f"<Battery {self.cells}S {self.capacity_ah:g} Ah: {self.voltage_v:.2f} V, {self.current_a:.1f} A, "
                f"{self.consumed_ah:.3f} Ah used, {self.remaining_pct:.1f} %>")
