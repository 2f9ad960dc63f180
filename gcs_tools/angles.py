"""Angles on the ground side [rad]: the wrapped difference, and continuous (unwrapped) series for plots.

A heading is reported in -pi..pi (ATTITUDE, the control topics), so a vehicle turning through south jumps from
+179 deg to -179 deg. Plots draw the unwrapped series (numpy.unwrap: each step taken as the short way round), and
an error between two headings is the wrapped difference: 179 deg against -179 deg is 2 deg, not 358 deg.
A live view unwraps sample by sample as they arrive (Unwrapper, held equal to unwrap by tests/test_angles.py).
nan marks a missing sample (an axis not controlled) and is kept as nan, the series around it unwrapped.
"""
from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_pi(a):
    """a [rad] wrapped into [-pi, pi) (arrays elementwise; nan stays nan)."""
    return (np.asarray(a, dtype=float) + math.pi) % TWO_PI - math.pi


def angle_error(actual, reference):
    """actual - reference [rad], the short way round (the project's error sign, gcs_tools/lab/metrics.py)."""
    return wrap_pi(np.asarray(actual, dtype=float) - np.asarray(reference, dtype=float))


def unwrap(a) -> np.ndarray:
    """The series a [rad] made continuous: each step between finite samples taken the short way (numpy.unwrap),
    nan samples left nan (numpy.unwrap alone would turn everything after the first nan into nan)."""
    a = np.asarray(a, dtype=float)
    out = a.copy()
    finite = np.isfinite(a)
    if np.any(finite):
        out[finite] = np.unwrap(a[finite])
    return out


def unwrap_beside(reference, actual_unwrapped) -> np.ndarray:
    """A reference series [rad] drawn beside an unwrapped actual one: at each sample the reference's turn
    (a multiple of 2 pi) nearest the actual, so the gap on the plot is the wrapped error."""
    actual_unwrapped = np.asarray(actual_unwrapped, dtype=float)
    return actual_unwrapped - angle_error(actual_unwrapped, reference)


class Unwrapper:
    """unwrap() for a series that arrives one sample at a time (a live view): each finite sample [rad] is moved by
    a multiple of 2 pi to within pi of the last finite one; nan passes through and leaves the state as it was."""

    __slots__ = ("last",)

    def __init__(self) -> None:
        self.last = math.nan

    def __call__(self, a: float) -> float:
        a = float(a)
        if math.isfinite(a):
            if math.isfinite(self.last):
                a = self.last + ((a - self.last + math.pi) % TWO_PI - math.pi)     # wrap_pi, on floats
            self.last = a
        return a
