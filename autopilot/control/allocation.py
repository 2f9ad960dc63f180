"""Thrust allocation: body wrench tau (6) -> normalised thruster commands u (n) for the nominal frame.

1. Thrusts f [N] from a weighted pseudo-inverse of the configuration matrix B (6 x n), precomputed:
       f = P tau,   P = Q^-1/2-weighted least squares in wrench space, minimum-norm in thrust space
   (Fossen 2021 sec. 11.2.2, eq. 11.34 with W = I since all thrusters are alike). For a full-rank B,
   B P = I: every feasible wrench is reproduced exactly. For a rank-deficient B the wrench error is
   weighted per DOF (normalised by the DOF's capability, attitude DOFs x ATTITUDE_PRIORITY) so the
   unachievable part is taken from translation before attitude.
2. Saturation, attitude first: f = s_r P_r tau_r + s_t P_t tau_t with the largest s_r, then s_t, in [0, 1]
   that keep every f_i within [-reverse_i, +forward_i]. Each group keeps its direction; translation is
   scaled down first, and only if attitude alone does not fit is attitude scaled (and translation dropped).
3. Commands from the nominal thruster curve inverted: thrust = T_max (u^2 - d^2) / (1 - d^2) sign(u)
   outside the dead band d (T200: quadratic in command, exact at the dead-band edge and at full command;
   Blue Robotics' public T200 performance data at 16 V: 51.4 N forward, 39.9 N reverse, no thrust between
   1472 and 1528 us; the same form as the simulator's sim/thrusters.py).

Frames: tau body FRD [N, N m]; u in [-1, 1] (ArduSub PWM 1100..1900 us).
"""
from __future__ import annotations

import math

from compiled import njit
import numpy as np

from autopilot.control.frames import Frame, frame as nominal_frame

DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
ATTITUDE_PRIORITY = 10.0  # relative wrench-error weight of K, M, N over X, Y, Z for rank-deficient frames
_RANK_TOL = 1e-9


def thrust_from_command(u: np.ndarray, forward_n: np.ndarray, reverse_n: np.ndarray, deadband: float) -> np.ndarray:
    """The nominal thruster curve: command u in [-1, 1] -> steady thrust [N] (quadratic beyond the dead band)."""
    u = np.clip(np.asarray(u, float), -1.0, 1.0)
    shape = np.maximum(u * u - deadband * deadband, 0.0) / (1.0 - deadband * deadband)
    return np.where(u >= 0.0, forward_n, -reverse_n) * shape


def _scale_limit(f0: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest s in [0, 1] with lo <= f0 + s d <= hi, given lo <= f0 <= hi (a ray in a box).

    Each thruster allows s <= room_hi / d (d > 0) or s <= room_lo / d (d < 0); both ratios d / room are
    positive only on the binding side, so s = 1 / max(1, max_i max(d / room_hi, d / room_lo)).
    The 1e-12 N keeps a thruster already at its limit from dividing by zero (it then binds at s ~ 0).
    """
    worst = max(float(np.max(d / (hi - f0 + 1e-12))), float(np.max(d / (lo - f0 - 1e-12))))
    return 1.0 / worst if worst > 1.0 else 1.0


# numba type signatures as strings (numba.types names), so importing this module does not import numba
_VEC = "Array(float64, 1, 'A', readonly=True)"   # any layout: views and read-only arrays pass
_MAT = "Array(float64, 2, 'A', readonly=True)"
_OUT = "Array(float64, 1, 'C')"


@njit(f"Tuple(({_OUT}, {_OUT}, {_OUT}, float64, float64))"
      f"({', '.join(['float64'] * 6)}, {_MAT}, {_MAT}, {_VEC}, {_VEC}, {_VEC}, {_VEC}, float64)", cache=True)
def _allocate(X, Y, Z, K, M, N, P, B, hi, lo, inv_fwd, inv_rev, d2):
    """Wrench -> (u, thrust f [N], delivered wrench B f, s_lin, s_rot): the module docstring's steps 2 and 3.

    P (n, 6) the weighted pseudo-inverse, B (6, n), hi / lo (n) the thrust limits [N], inv_fwd = 1 / forward,
    inv_rev = -1 / reverse [1/N], d2 the dead band squared. Fresh output arrays: callers may keep them.
    """
    n = P.shape[0]
    f_rot, f_lin, f, u = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        f_rot[i] = P[i, 3] * K + P[i, 4] * M + P[i, 5] * N
        f_lin[i] = P[i, 0] * X + P[i, 1] * Y + P[i, 2] * Z
    # Attitude alone: s_rot = 1 / max(1, max_i d_i / limit_i) (the ray-in-box of _scale_limit, f0 = 0).
    worst = 1.0
    for i in range(n):
        d = f_rot[i]
        r = d / hi[i] if d > 0.0 else d / lo[i]
        if r > worst:
            worst = r
    s_rot = 1.0 / worst
    if s_rot < 1.0:
        for i in range(n):
            f[i] = s_rot * f_rot[i]
        s_lin = 0.0
    else:
        # Translation in the room attitude leaves (the 1e-12 N as in _scale_limit).
        worst = 1.0
        for i in range(n):
            d, f0 = f_lin[i], f_rot[i]
            r = d / (hi[i] - f0 + 1e-12) if d > 0.0 else d / (lo[i] - f0 - 1e-12)
            if r > worst:
                worst = r
        s_lin = 1.0 / worst
        for i in range(n):
            f[i] = f_rot[i] + s_lin * f_lin[i]
    # Invert the curve: u = sign(f) sqrt(d^2 + (1 - d^2) |f| / T_max), 0 for no thrust.
    span = 1.0 - d2
    for i in range(n):
        x = f[i]
        if x > 0.0:
            u[i] = math.sqrt(d2 + span * min(1.0, x * inv_fwd[i]))
        elif x < 0.0:
            u[i] = -math.sqrt(d2 + span * min(1.0, x * inv_rev[i]))
        else:
            u[i] = 0.0
    delivered = np.zeros(6)
    for k in range(6):
        for i in range(n):
            delivered[k] += B[k, i] * f[i]
    return u, f, delivered, s_lin, s_rot


class Allocator:
    """Weighted pseudo-inverse allocation with attitude-first saturation for the frame FRAME_CONFIG names.

    After each allocate(): `delivered` (6) is the wrench the thrusters produce [N, N m] (for anti-windup),
    `thrust` (n) the demanded thrusts [N], `scale` (s_t, s_r) the translation and attitude scale factors.
    Frame facts: `frame` (the nominal Frame), `rank`, `axis_limits` (6, the largest |tau_k| allocate()
    delivers along DOF k alone), `constraints` (rows c with c . tau = 0 for every achievable tau),
    `uncontrollable` (DOF names with no authority) and `coupled` (groups of DOF names tied by a constraint).
    """

    def __init__(self, params):
        config = int(params["FRAME_CONFIG"])
        self.frame: Frame = nominal_frame(config)
        B = self.frame.B
        self.B = B
        self.n = B.shape[1]
        self._lo = -self.frame.max_reverse_n
        self._hi = self.frame.max_forward_n.copy()
        self._fwd, self._rev = self.frame.max_forward_n, self.frame.max_reverse_n
        self._inv_fwd, self._inv_rev = 1.0 / self._fwd, -1.0 / self._rev

        # Range and left null space of B: what wrenches are reachable at all.
        U, sv, _ = np.linalg.svd(B)                                    # U: (6, 6), the full left basis
        self.rank = int(np.sum(sv > _RANK_TOL * max(1.0, sv[0])))
        null = U[:, self.rank:]     # left null space (6, 6 - rank): scipy.linalg.null_space(B.T) from this SVD
        self.constraints = _tidy_rows(null.T)
        reach = np.sum(U[:, :self.rank] ** 2, axis=1)                  # |projection of e_k on range(B)|^2
        self.uncontrollable = tuple(DOF_NAMES[k] for k in range(6) if reach[k] < 1e-9)
        groups = (tuple(DOF_NAMES[k] for k in range(6) if abs(c[k]) > 1e-9) for c in self.constraints)
        self.coupled = tuple(g for g in groups if len(g) > 1)   # a lone DOF is simply uncontrollable

        # Two passes: unweighted capabilities first, then the wrench-error weights built from them.
        self._set_pinv(np.ones(6))
        limits = self.axis_limits
        scale = np.where(limits > 0.0, limits, np.nan)
        for group in (slice(0, 3), slice(3, 6)):
            known = np.sort(scale[group][np.isfinite(scale[group])])
            # their median, as np.median would give (it and np.nanmedian import numpy.ma: 10 ms of rov-vehicle's start)
            fill = 0.5 * (known[(known.size - 1) // 2] + known[known.size // 2]) if known.size else 1.0
            scale[group] = np.where(np.isfinite(scale[group]), scale[group], fill)
        priority = np.array([1.0, 1.0, 1.0, ATTITUDE_PRIORITY, ATTITUDE_PRIORITY, ATTITUDE_PRIORITY])
        self._set_pinv(priority / scale ** 2)

        self.delivered = np.zeros(6)
        self.thrust = np.zeros(self.n)
        self.scale = (1.0, 1.0)
        self.requested = (0.0,) * 6

    def _set_pinv(self, q: np.ndarray) -> None:
        """P = (Q^1/2 B)^+ Q^1/2: least wrench error in the Q norm, then least thrust norm."""
        sq = np.sqrt(q)
        self.P = np.linalg.pinv(sq[:, None] * self.B, rcond=_RANK_TOL) * sq[None, :]
        self.axis_limits = np.array([self._axis_limit(k) for k in range(6)])

    def _axis_limit(self, k: int) -> float:
        zero = np.zeros(self.n)
        d = self.P[:, k] * 1e6     # a demand far beyond any thruster, so the scale is the capability
        achieved = (self.B @ d)[k]
        if achieved <= 1e-6:
            return 0.0
        s = min(_scale_limit(zero, d, self._lo, self._hi), _scale_limit(zero, -d, self._lo, self._hi))
        return float(s * achieved)

    def allocate(self, tau) -> np.ndarray:
        """Body wrench [X, Y, Z, K, M, N] [N, N m] -> commands u (n) in [-1, 1]. Non-finite tau raises.

        The arithmetic is the numba kernel _allocate (steps 2 and 3 of the module docstring).
        """
        if type(tau) is np.ndarray and tau.shape == (6,):
            X, Y, Z, K, M, N = tau.tolist()          # the controller's output: one conversion, not six
        else:
            X, Y, Z, K, M, N = (float(v) for v in tau) if len(tau) == 6 else self._bad(tau)
        if not math.isfinite(X + Y + Z + K + M + N):
            self._bad(tau)
        self.requested = (X, Y, Z, K, M, N)
        u, self.thrust, self.delivered, s_lin, s_rot = _allocate(
            X, Y, Z, K, M, N, self.P, self.B, self._hi, self._lo, self._inv_fwd, self._inv_rev,
            self.frame.deadband ** 2)
        self.scale = (s_lin, s_rot)
        return u

    def _bad(self, tau):
        raise ValueError(f"tau must be 6 finite numbers [N, N m], got {tau!r}")

    @property
    def n_thrusters(self) -> int:
        return self.n

    def thrust_from_command(self, u: np.ndarray) -> np.ndarray:
        """This frame's nominal curve applied to commands u (n) -> thrusts [N]."""
        return thrust_from_command(u, self._fwd, self._rev, self.frame.deadband)

    def coupling_factor(self, a: str, b: str) -> float:
        """For a constraint tying exactly DOFs a and b: the ratio tau_b / tau_a every achievable wrench has."""
        ia, ib = DOF_NAMES.index(a), DOF_NAMES.index(b)
        for c in self.constraints:
            nz = set(np.flatnonzero(np.abs(c) > 1e-9).tolist())
            if nz == {ia, ib}:
                return float(-c[ia] / c[ib])
        raise ValueError(f"no constraint ties exactly {a} and {b} on frame {self.frame.name}")


def _tidy_rows(rows: np.ndarray) -> np.ndarray:
    """Row-reduce a basis of constraints so each reads plainly: pivot on the last DOF it involves,
    pivot entry -1, so [0, k, 0, -1, 0, 0] means K = k Y."""
    if rows.size == 0:
        return np.zeros((0, 6))
    a = rows[:, ::-1].copy()            # pivot from the last DOF: the 'dependent' one is the later DOF
    n_rows, n_cols = a.shape
    r = 0
    for c in range(n_cols):
        if r == n_rows:
            break
        p = r + int(np.argmax(np.abs(a[r:, c])))
        if abs(a[p, c]) < 1e-12:
            continue
        a[[r, p]] = a[[p, r]]
        a[r] /= a[r, c]
        for i in range(n_rows):
            if i != r:
                a[i] -= a[i, c] * a[r]
        r += 1
    a = -a[:, ::-1]
    a[np.abs(a) < 1e-12] = 0.0
    return a
