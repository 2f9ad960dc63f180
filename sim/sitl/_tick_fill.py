"""Compiled fill of a control tick's 50 Hz telemetry frames: the fast twin of VehicleTelemetry._publish_state.

With a recorder subscribed, the vehicle sends every topic of every tick. Gathering the values in Python (a tuple per
topic, or a numpy copy per field) cost ~50-100 us a tick; this kernel writes them all, from the arrays they live in,
into a FrameBlock's `values` in one call. The values are the readable path's, operation for operation (the loops'
nan-for-idle scaling is outputs' m / m and m * term; the body velocity is Estimate.velocity_body's R(q)^T v_ned, R
from the same rotation_into, the product summed in matmul's order), so
tests/test_telemetry_block.py can hold the bundles of the two paths equal byte for byte on a flying vehicle.

Layout: OFFSETS, the first index in the block's `values` of each topic of _BLOCK_TOPICS (sim/sitl/telemetry.py, which
checks them against the block): truth, estimate, innovations, control/x .. control/yaw, control/tau, thrusters;
fields as docs/telemetry.md. Every argument but one is a float64 array (compiled/: the kernel is built ahead of time from
the vehicle's warm-up, sim/sitl/main.py, with the types it passes).
"""
from __future__ import annotations

import numpy as np

from autopilot.control.pid import S_D, S_INTEG, S_P
from autopilot.rotations import rotation_into_fast
from compiled import njit
from sim.truth import CURRENT, ETA, NU, QUAT, SEAFLOOR, THRUST

TRUTH_AT, ESTIMATE_AT, INNOVATIONS_AT, CONTROL_AT, TAU_AT, THRUSTERS_AT = 0, 21, 53, 60, 108, 120
OFFSETS = (TRUTH_AT, ESTIMATE_AT, INNOVATIONS_AT, *(CONTROL_AT + 8 * k for k in range(6)), TAU_AT, THRUSTERS_AT)


@njit(cache=True)
def fill_tick(values, tv, pos, euler, quat, vel_ned, omega, biases, std, scalars,
              target, error, ff, pid_states, active, M, tau, delivered, u) -> None:
    """values (the block's, laid out as OFFSETS) <- every topic's values; all arguments float64 arrays but active.

    tv: the plant's truth vector (sim/truth.py); pos, euler, quat, vel_ned, omega, biases, std: the Estimate's
    (position_ned, euler, quaternion, velocity_ned, omega_body, biases, std); scalars: its four test ratios
    (velocity, position, height, mag), its four flags in ESTIMATE_FLAGS' order (1.0 or 0.0), then the EKF's
    innovations: dvl (3), position (2), depth, mag; target, error, ff, pid_states, active (bool), M:
    Controller.output_arrays; tau: the wrench asked for, delivered: the allocator's; u: the thruster commands.
    """
    a = TRUTH_AT
    for k in range(6):
        values[a + k] = tv[ETA + k]
    for k in range(CURRENT + 3 - NU):                    # nu, nu_dot, current_ned follow each other in tv
        values[a + 6 + k] = tv[NU + k]
    a = ESTIMATE_AT
    R = np.empty((3, 3))
    rotation_into_fast(quat[0], quat[1], quat[2], quat[3], R)
    for k in range(3):
        values[a + k] = pos[k]
        values[a + 3 + k] = euler[k]
        values[a + 6 + k] = R[0, k] * vel_ned[0] + R[1, k] * vel_ned[1] + R[2, k] * vel_ned[2]   # velocity_body
        values[a + 9 + k] = omega[k]
    for k in range(6):
        values[a + 12 + k] = biases[k]
    for k in range(9):
        values[a + 18 + k] = std[k]
    flags = 0
    for k in range(4):
        values[a + 27 + k] = scalars[k]
        if scalars[4 + k] != 0.0:
            flags += 1 << k                              # _estimate_flags
    values[a + 31] = flags
    for k in range(7):
        values[INNOVATIONS_AT + k] = scalars[8 + k]
    m = np.empty(6)
    for k in range(6):                                   # control/<dof>: Controller.outputs' arithmetic
        m[k] = M[k] if active[k] else np.nan             # (its np.where)
        a = CONTROL_AT + 8 * k
        values[a] = target[k]
        values[a + 1] = pos[k] if k < 3 else euler[k - 3]
        values[a + 2] = m[k] / m[k] * error[k]
        values[a + 3] = m[k] * pid_states[k, S_P]
        values[a + 4] = m[k] * pid_states[k, S_INTEG]
        values[a + 5] = m[k] * pid_states[k, S_D]
        values[a + 6] = m[k] / m[k] * ff[k]
        values[a + 7] = tau[k]
    for k in range(6):
        values[TAU_AT + k] = tau[k]
        values[TAU_AT + 6 + k] = delivered[k]
    n = u.size
    for k in range(n):
        values[THRUSTERS_AT + k] = u[k]
    for k in range(2 * n):                               # thrust_n then current_a, as in tv
        values[THRUSTERS_AT + n + k] = tv[THRUST + k]


assert QUAT == ETA + 6 and SEAFLOOR == CURRENT + 3       # the layout fill_tick reads
