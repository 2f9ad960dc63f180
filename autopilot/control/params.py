"""Control parameters: structure, feed-forward, restoring compensation, and the gains of both structures.

Every loop's output is an acceleration [m/s^2 or rad/s^2]; the controller multiplies it by the nominal
inertia M_kk of the frame (frames.py, von Benzon 2022 incl. added mass), as ArduPilot's loops output
accelerations. So the gains are per unit mass and one set suits similar DOFs.

Derivation of the defaults (pole placement on each DOF linearised at rest, Fossen 2021 eq. 7.15 reduced to
one DOF):  M_kk x_ddot + d_k x_dot + k_k x = tau_k,  a1 = d_k / M_kk, a0 = k_k / M_kk, where d_k is the linear
damping and k_k = BG B the restoring stiffness in roll and pitch (0 when CTL_RESTORE cancels it, the default,
and always in translation and yaw).

Single loop (CTL_STRUCTURE 0, paper Fig. 5): a = P e + I int(e) - D x_dot gives
    s^3 + (a1 + D) s^2 + (a0 + P) s + I = (s + c w)(s^2 + 2 zeta w s + w^2)
    =>  D = (c + 2 zeta) w - a1,   P = (1 + 2 zeta c) w^2 - a0,   I = c w^3.
The slow real pole c w sits near the PI zero I / P, so it adds little overshoot and removes steady error.
Cascade (CTL_STRUCTURE 1, ArduSub): v_t = Kp_pos e, a = P (v_t - v) + I int(v_t - v). The PI zero I / P placed
on the plant's damping pole a1 cancels it, leaving r -> x as s^2 + P s + P Kp_pos: a critically damped pair
for P = 2 zeta w, Kp_pos = w / (2 zeta). Where a1 is small the zero is put at w / 6 instead (integral action
for currents at the price of a small slow tail).
Bandwidths: translation w = 3.5 rad/s (2nd-order rise 10-90 % = 3.36 / w ~ 1 s unsaturated); a 1 m step
saturates the thrusters and the speed limit (the Heavy tops out near 0.85 m/s), so the real rise is ~1.5 s;
attitude w = 4 rad/s (ample authority: 40..80 rad/s^2 available). Single loop: c = 0.6 in translation, 0.3 in
attitude. Measured figures: bench/control.py.
Units: "1/s/s" etc. stand for (m/s^2)/m, (rad/s^2)/rad.
"""
from __future__ import annotations

from autopilot.params.definition import ParamDef, ParamType

INT8, REAL32 = ParamType.INT8, ParamType.REAL32

# Nominal figures used by the derivation (frames.py, BlueROV2 Heavy; von Benzon 2022).
_M = {"X": 19.86, "Y": 20.62, "Z": 32.18, "RLL": 0.449, "PIT": 0.365, "YAW": 0.592}
_D = {"X": 13.7, "Y": 0.0, "Z": 33.0, "RLL": 0.0, "PIT": 0.8, "YAW": 0.0}
# Bandwidths [rad/s] and shapes, chosen by closed-loop steps on the nonlinear plant (bench/control.py).
_SINGLE_TRANS = dict(w=3.5, zeta=1.0, c=0.6)    # thrust-limited: saturation tames the PI zero's overshoot
_SINGLE_ATT = dict(w=4.0, zeta=1.0, c=0.3)      # unsaturated: the PI zero gives the linear ~19 % overshoot
_W_TRANS, _W_ATT = 3.5, 4.0                     # cascade


def _sig(x: float) -> float:
    return float(f"{x:.3g}")


def single_loop_gains(a1: float, a0: float, w: float, zeta: float = 1.0, c: float = 0.3) -> tuple[float, float, float]:
    """(P, I, D) placing the poles at -c w and the pair (w, zeta) (module docstring)."""
    d = (c + 2.0 * zeta) * w - a1
    p = (1.0 + 2.0 * zeta * c) * w * w - a0
    i = c * w ** 3
    return _sig(max(p, 0.0)), _sig(i), _sig(max(d, 0.0))


def cascade_gains(a1: float, w: float, zeta: float = 1.0) -> tuple[float, float, float]:
    """(Kp outer, P inner, I inner) for the cascade (module docstring)."""
    p = 2.0 * zeta * w
    zero = max(a1, w / 6.0)
    return _sig(w / (2.0 * zeta)), _sig(p), _sig(zero * p)


def _single(axis: str, label: str, shape: dict, units: str) -> tuple[ParamDef, ...]:
    p, i, d = single_loop_gains(_D[axis] / _M[axis], 0.0, **shape)
    return (
        ParamDef(name=f"CTL_{axis}_P", type=REAL32, default=p, min=0.0, max=1000.0, units=f"1/s/s",
                 description=f"Single-loop {label} PID: proportional gain, acceleration per unit error."),
        ParamDef(name=f"CTL_{axis}_I", type=REAL32, default=i, min=0.0, max=1000.0, units=f"1/s/s/s",
                 description=f"Single-loop {label} PID: integral gain, acceleration per unit error-second."),
        ParamDef(name=f"CTL_{axis}_D", type=REAL32, default=d, min=0.0, max=1000.0, units="1/s",
                 description=f"Single-loop {label} PID: derivative gain on the measured rate (no set-point kick)."),
        ParamDef(name=f"CTL_{axis}_IMAX", type=REAL32, default=2.0 if axis in ("X", "Y", "Z") else 10.0, min=0.0,
                 max=1000.0, units=units, description=f"Single-loop {label} PID: integrator limit (acceleration)."),
        ParamDef(name=f"CTL_{axis}_FLTD", type=REAL32, default=10.0, min=0.0, max=100.0, units="Hz",
                 description=f"Single-loop {label} PID: derivative low-pass cut-off (0 = unfiltered)."),
    )


def _rate_loop(prefix: str, axis: str, label: str, w: float, units: str, imax: float) -> tuple[ParamDef, ...]:
    _, p, i = cascade_gains(_D[axis] / _M[axis], w)
    return (
        ParamDef(name=f"{prefix}_P", type=REAL32, default=p, min=0.0, max=1000.0, units="1/s",
                 description=f"{label} loop: proportional gain, acceleration per unit rate error."),
        ParamDef(name=f"{prefix}_I", type=REAL32, default=i, min=0.0, max=1000.0, units="1/s/s",
                 description=f"{label} loop: integral gain, acceleration per unit rate-error second."),
        ParamDef(name=f"{prefix}_D", type=REAL32, default=0.0, min=0.0, max=100.0, units="",
                 description=f"{label} loop: derivative gain on the measured rate's derivative (0 by design)."),
        ParamDef(name=f"{prefix}_IMAX", type=REAL32, default=imax, min=0.0, max=1000.0, units=units,
                 description=f"{label} loop: integrator limit (acceleration)."),
        ParamDef(name=f"{prefix}_FLTD", type=REAL32, default=10.0, min=0.0, max=100.0, units="Hz",
                 description=f"{label} loop: derivative low-pass cut-off (0 = unfiltered)."),
    )


PARAMS: tuple[ParamDef, ...] = (
    ParamDef(name="CTL_STRUCTURE", type=INT8, default=1, min=0, max=1, units="",
             description="Control structure: 0 the paper's single-loop PID per DOF (paper Fig. 5), 1 cascade as "
                         "ArduSub (position P -> velocity PID, angle P -> rate PID). Default chosen by measurement "
                         "(bench/control.py).", values={0: "Single loop (paper)", 1: "Cascade (ArduSub)"}),
    ParamDef(name="CTL_RESTORE", type=INT8, default=1, min=0, max=1, units="",
             description="Cancel the nominal restoring forces g(eta) (CTL_NET_WEIGHT, CTL_BG) on the held DOFs "
                         "(Fossen 2021 eq. 4.6).", values={0: "Off", 1: "On"}),
    ParamDef(name="CTL_FF_DAMP", type=INT8, default=1, min=0, max=1, units="",
             description="Add the nominal damping D(v_ref) v_ref of the reference velocity as feed-forward.",
             values={0: "Off", 1: "On"}),
    ParamDef(name="CTL_NET_WEIGHT", type=REAL32, default=0.98, min=-100.0, max=100.0, units="N",
             description="Nominal weight minus buoyancy W - B (positive sinks); von Benzon 2022: 0.98 N."),
    ParamDef(name="CTL_BG", type=REAL32, default=0.01, min=0.0, max=0.5, units="m",
             description="Nominal height of the centre of buoyancy above the centre of gravity (von Benzon 2022: 1 "
                         "cm)."),
    *_single("X", "surge", _SINGLE_TRANS, "m/s/s"),
    *_single("Y", "sway", _SINGLE_TRANS, "m/s/s"),
    *_single("Z", "heave", _SINGLE_TRANS, "m/s/s"),
    *_single("RLL", "roll", _SINGLE_ATT, "rad/s/s"),
    *_single("PIT", "pitch", _SINGLE_ATT, "rad/s/s"),
    *_single("YAW", "yaw", _SINGLE_ATT, "rad/s/s"),
    # Cascade: outer P loops (ArduPilot AC_AttitudeControl / AC_PosControl names).
    ParamDef(name="ATC_ANG_RLL_P", type=REAL32, default=cascade_gains(0.0, _W_ATT)[0], min=0.0, max=100.0, units="1/s",
             description="Roll angle P: desired roll rate per radian of roll error."),
    ParamDef(name="ATC_ANG_PIT_P", type=REAL32, default=cascade_gains(0.0, _W_ATT)[0], min=0.0, max=100.0, units="1/s",
             description="Pitch angle P: desired pitch rate per radian of pitch error."),
    ParamDef(name="ATC_ANG_YAW_P", type=REAL32, default=cascade_gains(0.0, _W_ATT)[0], min=0.0, max=100.0, units="1/s",
             description="Yaw angle P: desired yaw rate per radian of heading error."),
    *_rate_loop("ATC_RAT_RLL", "RLL", "Roll rate", _W_ATT, "rad/s/s", 10.0),
    *_rate_loop("ATC_RAT_PIT", "PIT", "Pitch rate", _W_ATT, "rad/s/s", 10.0),
    *_rate_loop("ATC_RAT_YAW", "YAW", "Yaw rate", _W_ATT, "rad/s/s", 10.0),
    ParamDef(name="ATC_RATE_R_MAX", type=REAL32, default=90.0, min=0.0, max=1080.0, units="deg/s",
             description="Roll rate limit of the angle loop (0 = none)."),
    ParamDef(name="ATC_RATE_P_MAX", type=REAL32, default=90.0, min=0.0, max=1080.0, units="deg/s",
             description="Pitch rate limit of the angle loop (0 = none)."),
    ParamDef(name="ATC_RATE_Y_MAX", type=REAL32, default=90.0, min=0.0, max=1080.0, units="deg/s",
             description="Yaw rate limit of the angle loop (0 = none)."),
    ParamDef(name="PSC_POSXY_P", type=REAL32, default=cascade_gains(0.0, _W_TRANS)[0], min=0.0, max=100.0, units="1/s",
             description="Horizontal position P: desired velocity per metre of position error."),
    ParamDef(name="PSC_POSZ_P", type=REAL32, default=cascade_gains(0.0, _W_TRANS)[0], min=0.0, max=100.0, units="1/s",
             description="Vertical position P: desired vertical velocity per metre of depth error."),
    *_rate_loop("PSC_VELXY", "X", "Horizontal velocity", _W_TRANS, "m/s/s", 2.0),
    *_rate_loop("PSC_VELZ", "Z", "Vertical velocity", _W_TRANS, "m/s/s", 2.0),
    ParamDef(name="CTL_VELXY_MAX", type=REAL32, default=0.8, min=0.0, max=5.0, units="m/s",
             description="Horizontal speed limit of the position loop (0 = none); the Heavy tops out near 0.85 m/s."),
    ParamDef(name="CTL_VELZ_MAX", type=REAL32, default=0.8, min=0.0, max=5.0, units="m/s",
             description="Vertical speed limit of the position loop (0 = none)."),
)
