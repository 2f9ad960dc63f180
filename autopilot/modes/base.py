"""What every flight mode shares: its identity, its entry checks and the context it runs in.

A mode turns the pilot's sticks, the guided targets or the mission into a `Setpoint` for the six-DOF
controller, once per control tick. Modes never touch thrusters, sensors or MAVLink; the autopilot
(autopilot/autopilot.py) composes them, like ArduSub's Mode classes in ArduSub/mode.h.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.depth_limits import stop_descent
from autopilot.rotations import wrap_pi  # noqa: F401 - the modes' angle wrap, imported from here
from autopilot.hal import PilotInput

NAN3 = np.full(3, np.nan)


@dataclass
class GuidedTargets:
    """The latest GUIDED request (SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET), NED metres and radians.

    kind: "position", "velocity", "attitude" or "" (none yet); t: when it was received [s].
    """
    kind: str = ""
    t: float = -math.inf
    position_ned: np.ndarray = field(default_factory=lambda: NAN3.copy())
    velocity_ned: np.ndarray = field(default_factory=lambda: NAN3.copy())
    yaw: float = math.nan
    yaw_rate: float = math.nan
    attitude: np.ndarray = field(default_factory=lambda: NAN3.copy())  # roll, pitch, yaw
    thrust: float = 0.5                                                  # 0.5 holds depth
    body_rates: np.ndarray = field(default_factory=lambda: NAN3.copy())


@dataclass
class ModeContext:
    """Everything a mode may read this tick. `estimate` is the EKF's (never the true state)."""
    t: float
    dt: float
    estimate: object
    pilot: PilotInput
    params: object
    guided: GuidedTargets
    mission: object        # the MissionRunner
    yaw_override: tuple | None = None   # CONDITION_YAW: (yaw rad, rate rad/s) or None
    depth_limit: float = math.inf       # the deepest a held depth may move to this tick [m down] (depth_limits.py)
    limits: object = None               # the autopilot's DepthLimits, told when a descent is stopped


class Mode:
    """Base class: number and name as ArduSub's custom_mode; what the mode needs before it may start."""
    number: int = -1
    name: str = ""
    requires_depth: bool = False
    requires_position: bool = False
    requires_attitude: bool = False
    allows_arming: bool = True

    def entry_check(self, ctx: ModeContext) -> str | None:
        """None when the mode may start, else the reason it may not (for COMMAND_ACK and STATUSTEXT)."""
        est = ctx.estimate
        if self.requires_attitude and not est.attitude_ok:
            return f"{self.name} requires an attitude estimate"
        if self.requires_depth and not est.depth_ok:
            return f"{self.name} requires a healthy depth sensor"
        if self.requires_position and not est.horiz_pos_ok:
            return f"{self.name} requires a position estimate"
        return None

    def enter(self, ctx: ModeContext) -> None:
        """Capture whatever the mode holds (depth, heading, position) at the moment it starts."""

    def update(self, ctx: ModeContext) -> Setpoint:
        raise NotImplementedError


def deadzone(x: float, width: float = 0.05) -> float:
    """Stick dead zone: centred sticks (|x| < width) are exactly zero, the rest rescaled to stay continuous."""
    if abs(x) < width:
        return 0.0
    return math.copysign((abs(x) - width) / (1.0 - width), x)


class HeadingHold:
    """ArduSub's yaw behaviour: the yaw stick commands a rate; when it is centred the heading is held.

    The held heading is integrated from the commanded rate, so the controller gets a smooth target with
    a rate feed-forward rather than a step.
    """

    def __init__(self) -> None:
        self.yaw = math.nan

    def reset(self, yaw: float) -> None:
        self.yaw = yaw

    def update(self, ctx: ModeContext, stick_r: float) -> tuple[float, float]:
        """Return (yaw target [rad], yaw rate feed-forward [rad/s])."""
        if ctx.yaw_override is not None:
            target, rate = ctx.yaw_override
            error = wrap_pi(target - self.yaw)
            step = min(abs(error), max(rate, 1e-3) * ctx.dt)
            self.yaw = wrap_pi(self.yaw + math.copysign(step, error))
            return self.yaw, math.copysign(rate, error) if step < abs(error) else 0.0
        rate = deadzone(stick_r) * math.radians(ctx.params["PILOT_YAW_RATE"])
        if math.isnan(self.yaw):
            self.yaw = ctx.estimate.euler[2]
        self.yaw = wrap_pi(self.yaw + rate * ctx.dt)
        return self.yaw, rate


class DepthHold:
    """ALT_HOLD's vertical behaviour: the z stick commands a climb/descent rate; centred, the depth is held.

    Rates come from PILOT_SPEED_UP / PILOT_SPEED_DN [cm/s]; the target never rises above SURFACE_DEPTH [cm] and
    never descends past the depth limit (ctx.depth_limit: NAV_DEPTH_MAX, NAV_FLOOR_MARGIN; depth_limits.py).
    """

    def __init__(self) -> None:
        self.z = math.nan

    def reset(self, z: float) -> None:
        self.z = z

    def update(self, ctx: ModeContext, stick_z: float) -> tuple[float, float]:
        """Return (depth target z [m, NED down], vertical velocity feed-forward [m/s])."""
        if math.isnan(self.z):
            self.z = ctx.estimate.position_ned[2]
        s = deadzone(stick_z)
        speed = pilot_speed_dn(ctx.params) if s > 0 else ctx.params["PILOT_SPEED_UP"]
        w = s * speed / 100.0
        surface_z = -ctx.params["SURFACE_DEPTH"] / 100.0   # SURFACE_DEPTH is negative cm
        z = max(self.z + w * ctx.dt, surface_z)
        if z <= surface_z and w < 0.0:
            w = 0.0
        self.z, w = stop_descent(ctx, self.z, z, w)
        return self.z, w


def pilot_speed_dn(params) -> float:
    """The pilot's largest descent rate [cm/s]: PILOT_SPEED_DN, or PILOT_SPEED_UP when it is 0 (ArduSub's
    Sub::get_pilot_speed_dn)."""
    return params["PILOT_SPEED_DN"] or params["PILOT_SPEED_UP"]


def pilot_manual(ctx: ModeContext, axes: str) -> np.ndarray:
    """The pilot's normalised body wrench for the named axes ('x', 'y', 'z', 'r'), scaled by JS_GAIN_DEFAULT.

    Returns manual (6,): [X, Y, Z, K, M, N] in [-1, 1]; axes not named are nan (controlled, not manual).
    """
    gain = ctx.params["JS_GAIN_DEFAULT"]
    p = ctx.pilot
    manual = np.full(6, np.nan)
    if "x" in axes:
        manual[0] = gain * p.x
    if "y" in axes:
        manual[1] = gain * p.y
    if "z" in axes:
        manual[2] = gain * p.z
    if "r" in axes:
        manual[5] = gain * p.r
    return manual
