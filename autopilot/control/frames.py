"""Nominal frames by FRAME_CONFIG: thruster geometry, thruster curve and the vehicle figures control uses.

The autopilot may not import the simulator, so, like ArduPilot's AP_Motors frame tables, it carries its own
nominal copy of each frame. It may differ from the true plant (sim/vehicles/*.toml), which is realistic.

Sources (keep consistent with the simulator's vehicle files):
- BlueROV2 Heavy geometry and model figures: von Benzon et al. (2022), "An Open-Source Benchmark Simulator:
  Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10(12):1898 (identified in a test tank; the
  same figures as sim/vehicles/bluerov2_heavy.toml).
- BlueROV2 (6 thrusters): the Heavy's horizontal quartet and two verticals on the lateral axis at y = +-0.218 m
  (as sim/vehicles/bluerov2.toml). As in ArduSub's AP_Motors6DOF vectored table the nominal horizontals act in
  the plane of the centre (z = 0), so the frame has no pitch authority at all (pitch is reported
  uncontrollable). The real horizontals sit 0.085 m low, which the true plant feels as a pitch moment 0.085 X
  while surging; holding that lever arm here would instead tie pitch to surge, and attitude priority would
  then throttle surge to about a tenth.
- The paper's frame (paper eq. 15) with alpha = 0.15 m, beta = 30 deg, delta = 0.15 m, placed physically as in
  sim/vehicles/paper_5thruster.toml (eq. 15 as printed is not r x e of any placement; the physical columns
  keep what the paper relies on: rank 5, X, Z, M, N independent, K = (delta / sin beta) Y).
- All three frames carry the von Benzon hull figures (M, D), as the simulator's three vehicle files do.
- T200 at 16 V: 51.4 N forward, 39.9 N reverse, dead band 1472..1528 us (28/400 of the command).

Frames: body FRD, positions from the centre of origin (= CG) [m], forces [N], moments [N m].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

T200_FORWARD_N = 51.4
T200_REVERSE_N = 39.9
T200_DEADBAND = 28.0 / 400.0

# von Benzon et al. (2022) figures (mass, added mass and damping of their identified model); M = M_RB + M_A on
# the diagonal.
_MASS = 13.5
_G = 9.82
_M_DIAG = (13.5 + 6.36, 13.5 + 7.12, 13.5 + 18.68, 0.26 + 0.189, 0.23 + 0.135, 0.37 + 0.222)
_D_LIN = (13.7, 0.0, 33.0, 0.0, 0.8, 0.0)
_D_QUAD = (141.0, 217.0, 190.0, 1.19, 0.47, 1.5)

# Paper eq. 15 geometry: alpha longitudinal arm of the vertical group [m], beta tilt of T3, T4 from the
# vertical [rad], delta yaw arm of the surge pair and roll arm of T3, T4 [m] (sim/vehicles/paper_5thruster.toml).
PAPER_ALPHA = 0.15
PAPER_BETA = np.deg2rad(30.0)
PAPER_DELTA = 0.15

_S = 0.7071067811865476
_HEAVY_THRUSTERS = (
    # name, position r_i [m], direction e_i (body FRD)
    ("T1 front starboard", (0.156, 0.111, 0.085), (_S, -_S, 0.0)),
    ("T2 front port", (0.156, -0.111, 0.085), (_S, _S, 0.0)),
    ("T3 rear starboard", (-0.156, 0.111, 0.085), (-_S, -_S, 0.0)),
    ("T4 rear port", (-0.156, -0.111, 0.085), (-_S, _S, 0.0)),
    ("T5 vertical", (0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ("T6 vertical", (0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
    ("T7 vertical", (-0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ("T8 vertical", (-0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
)
_BLUEROV2_THRUSTERS = tuple((name, (r[0], r[1], 0.0), e) for name, r, e in _HEAVY_THRUSTERS[:4]) + (
    ("T5 vertical starboard", (0.0, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ("T6 vertical port", (0.0, -0.218, 0.0), (0.0, 0.0, -1.0)),
)
_SB, _CB = float(np.sin(PAPER_BETA)), float(np.cos(PAPER_BETA))
_SEED_THRUSTERS = (
    ("T1 port surge", (0.0, -PAPER_DELTA, 0.0), (1.0, 0.0, 0.0)),
    ("T2 starboard surge", (0.0, PAPER_DELTA, 0.0), (1.0, 0.0, 0.0)),
    ("T3 aft starboard tilted", (-PAPER_ALPHA, PAPER_DELTA / _CB, 0.0), (0.0, _SB, _CB)),
    ("T4 aft port tilted", (-PAPER_ALPHA, -PAPER_DELTA / _CB, 0.0), (0.0, -_SB, _CB)),
    ("T5 forward vertical", (PAPER_ALPHA, 0.0, 0.0), (0.0, 0.0, 1.0)),
)


@dataclass(frozen=True)
class Frame:
    """A nominal frame.

    B: configuration matrix (6, n) mapping thrusts [N] to the body wrench tau = [X, Y, Z, K, M, N].
    max_forward_n, max_reverse_n: (n,) thrust magnitudes at command +1 and -1 [N].
    deadband: half-width of the command dead band (fraction of full command).
    M_diag, D_lin, D_quad: (6,) nominal diagonal inertia incl. added mass [kg, kg m^2], linear damping
      [N s/m, N m s], quadratic damping [N s^2/m^2, N m s^2] (Fossen 2021 eq. 6.77, diagonal terms).
    mass, g: nominal mass [kg] and gravity [m/s^2] for W = m g.
    """
    config: int
    name: str
    thruster_names: tuple[str, ...]
    B: np.ndarray
    max_forward_n: np.ndarray
    max_reverse_n: np.ndarray
    deadband: float
    M_diag: np.ndarray
    D_lin: np.ndarray
    D_quad: np.ndarray
    mass: float = _MASS
    g: float = _G

    @property
    def n(self) -> int:
        return self.B.shape[1]

    @property
    def W(self) -> float:
        return self.mass * self.g


def configuration_matrix(thrusters) -> np.ndarray:
    """Column i = [e_i; r_i x e_i] (Fossen 2021 eq. 11.9) for (name, r_i, e_i) triples."""
    cols = []
    for _, r, e in thrusters:
        r, e = np.asarray(r, float), np.asarray(e, float)
        cols.append(np.concatenate((e, np.cross(r, e))))
    return np.array(cols).T


def _frame(config: int, name: str, names: tuple[str, ...], B: np.ndarray) -> Frame:
    n = B.shape[1]
    return Frame(config=config, name=name, thruster_names=names, B=B,
                 max_forward_n=np.full(n, T200_FORWARD_N), max_reverse_n=np.full(n, T200_REVERSE_N),
                 deadband=T200_DEADBAND, M_diag=np.array(_M_DIAG), D_lin=np.array(_D_LIN),
                 D_quad=np.array(_D_QUAD))


FRAME_NAMES = {1: "BlueROV2 vectored (6 thrusters)", 2: "BlueROV2 Heavy vectored 6DOF (8 thrusters)",
               7: "paper eq. 15 (5 thrusters)"}


def frame(config: int) -> Frame:
    """The nominal frame for a FRAME_CONFIG value (1, 2 or 7); anything else raises ValueError."""
    if config == 2:
        return _frame(2, FRAME_NAMES[2], tuple(t[0] for t in _HEAVY_THRUSTERS),
                      configuration_matrix(_HEAVY_THRUSTERS))
    if config == 1:
        return _frame(1, FRAME_NAMES[1], tuple(t[0] for t in _BLUEROV2_THRUSTERS),
                      configuration_matrix(_BLUEROV2_THRUSTERS))
    if config == 7:
        return _frame(7, FRAME_NAMES[7], tuple(t[0] for t in _SEED_THRUSTERS),
                      configuration_matrix(_SEED_THRUSTERS))
    raise ValueError(f"FRAME_CONFIG {config!r} is not a known frame; choose one of {sorted(FRAME_NAMES)}")
