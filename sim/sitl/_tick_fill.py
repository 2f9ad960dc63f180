"""Compiled fill of a control tick's 50 Hz telemetry frames: the fast twin of VehicleTelemetry._publish_state.

With a recorder subscribed, the vehicle sends every topic of every tick. Gathering the values in Python (a tuple per
topic, or a numpy copy per field) cost ~50-100 us a tick; this kernel writes them all, from the arrays they live in,
into a FrameBlock's `values` in one call. The values are the readable path's, operation for operation (the loops'
nan-for-idle scaling is outputs' m / m and m * term; the body velocity is passed in, computed by the Estimate), so
tests/test_telemetry_block.py can hold the bundles of the two paths equal byte for byte on a flying vehicle.

Layout: `at` holds the first index in `values` of each topic of _BLOCK_TOPICS (sim/sitl/telemetry.py), in that
order: truth, estimate, innovations, control/x .. control/yaw, control/tau, thrusters; fields as docs/telemetry.md.
"""
from __future__ import annotations

import math

from numba import njit

from autopilot.control.pid import S_D, S_INTEG, S_P
from sim.truth import CURRENT, ETA, NU, QUAT, SEAFLOOR, THRUST

TRUTH, ESTIMATE, INNOVATIONS, CONTROL, TAU, THRUSTERS = 0, 1, 2, 3, 9, 10    # indices into `at`


@njit(cache=True)
def fill_tick(values, at, tv, pos, euler, vel_body, omega, biases, std, scalars, innovations,
              target, error, ff, pid_states, active, M, tau, delivered, u) -> None:
    """values[at[k]:] <- topic k's values.

    tv: the plant's truth vector (sim/truth.py); pos, euler, vel_body, omega, biases, std: the Estimate's
    (position_ned, euler, velocity_body, omega_body, biases, std); scalars: its four test ratios (velocity, position,
    height, mag) and the flags bit mask; innovations: dvl (3), position (2), depth, mag; target, error, ff,
    pid_states, active, M: Controller.output_arrays; tau: the wrench asked for, delivered: the allocator's;
    u: the thruster commands.
    """
    a = at[TRUTH]
    for k in range(6):
        values[a + k] = tv[ETA + k]
    for k in range(CURRENT + 3 - NU):                    # nu, nu_dot, current_ned follow each other in tv
        values[a + 6 + k] = tv[NU + k]
    a = at[ESTIMATE]
    for k in range(3):
        values[a + k] = pos[k]
        values[a + 3 + k] = euler[k]
        values[a + 6 + k] = vel_body[k]
        values[a + 9 + k] = omega[k]
    for k in range(6):
        values[a + 12 + k] = biases[k]
    for k in range(9):
        values[a + 18 + k] = std[k]
    for k in range(5):
        values[a + 27 + k] = scalars[k]
    a = at[INNOVATIONS]
    for k in range(7):
        values[a + k] = innovations[k]
    for k in range(6):                                   # control/<dof>, Controller.outputs' arithmetic
        a = at[CONTROL + k]
        m = M[k] if active[k] else math.nan
        values[a] = target[k]
        values[a + 1] = pos[k] if k < 3 else euler[k - 3]
        values[a + 2] = m / m * error[k]
        values[a + 3] = m * pid_states[k, S_P]
        values[a + 4] = m * pid_states[k, S_INTEG]
        values[a + 5] = m * pid_states[k, S_D]
        values[a + 6] = m / m * ff[k]
        values[a + 7] = tau[k]
    a = at[TAU]
    for k in range(6):
        values[a + k] = tau[k]
        values[a + 6 + k] = delivered[k]
    a = at[THRUSTERS]
    n = len(u)
    for k in range(n):
        values[a + k] = u[k]
    for k in range(2 * n):                               # thrust_n then current_a, as in tv
        values[a + n + k] = tv[THRUST + k]


assert QUAT == ETA + 6 and SEAFLOOR == CURRENT + 3       # the layout fill_tick reads
