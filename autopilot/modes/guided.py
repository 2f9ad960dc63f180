"""GUIDED (ArduSub 4): follow the ground station's position, velocity or attitude targets.

Timeouts as ArduSub (ArduSub/mode_guided.cpp): a velocity-only target stops (holds where it is) after
3 s without a new one; an attitude target reverts to level after 1 s, keeping its heading, with the depth held
and no horizontal position hold (guided_angle_control_run zeroes roll, pitch and the climb rate, not the yaw, and
runs only the vertical position controller). Without any
target the vehicle holds the position and heading it had when GUIDED started. A descent at a velocity (or an
attitude target's thrust) stops at the depth limit (depth_limits.py), as ALT_HOLD's stick does.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.depth_limits import stop_descent
from autopilot.modes.base import HeadingHold, Mode, ModeContext, pilot_speed_dn, wrap_pi

VELOCITY_TIMEOUT_S = 3.0
ATTITUDE_TIMEOUT_S = 1.0


class Guided(Mode):
    number = 4
    name = "GUIDED"
    requires_depth = True
    requires_position = True

    def __init__(self) -> None:
        self.heading = HeadingHold()
        self.hold = np.zeros(3)

    def enter(self, ctx: ModeContext) -> None:
        self.hold = ctx.estimate.position_ned.copy()
        self.heading.reset(ctx.estimate.euler[2])

    def update(self, ctx: ModeContext) -> Setpoint:
        g = ctx.guided
        age = ctx.t - g.t
        if g.kind == "position":
            return self._position(ctx, g.position_ned, g.velocity_ned, g.yaw, g.yaw_rate)
        if g.kind == "velocity" and age <= VELOCITY_TIMEOUT_S:
            v = np.nan_to_num(g.velocity_ned)
            hold = self.hold + v * ctx.dt
            hold[2], v[2] = stop_descent(ctx, self.hold[2], hold[2], v[2])
            self.hold = hold
            return self._position(ctx, self.hold, v, g.yaw, g.yaw_rate)
        if g.kind == "attitude":
            return self._attitude(ctx, timed_out=age > ATTITUDE_TIMEOUT_S)
        if g.kind == "velocity":
            # Timed out: stop where we are and keep the heading asked for last (ArduSub zeroes the velocity, its
            # yaw target stays)
            g.kind = "hold"
            self.hold = ctx.estimate.position_ned.copy()
        return self._position(ctx, self.hold, np.zeros(3), math.nan, math.nan)

    def _position(self, ctx, position, velocity, yaw, yaw_rate) -> Setpoint:
        if not math.isnan(yaw):
            self.heading.reset(yaw)
            psi, r = yaw, 0.0
        elif not math.isnan(yaw_rate):
            psi, r = wrap_pi(self.heading.yaw + yaw_rate * ctx.dt), yaw_rate
            self.heading.reset(psi)
        else:
            psi, r = self.heading.update(ctx, 0.0)
        # nan velocity components mean "no feed-forward": 0. Plain floats: np.where costs ~10x more for 3 numbers.
        v = [0.0 if math.isnan(x) else x for x in np.asarray(velocity, float).tolist()]
        return Setpoint(position_ned=np.asarray(position, float).copy(), velocity_ned=np.array(v),
                        attitude=np.array([0.0, 0.0, psi]), rates=np.array([0.0, 0.0, r]))

    def _attitude(self, ctx, timed_out: bool) -> Setpoint:
        """The attitude target; timed out: level at its heading, its climb stopped (ArduSub/mode_guided.cpp)."""
        g = ctx.guided
        # thrust 0.5 holds depth; above climbs, below descends, at up to PILOT_SPEED_UP/DN (ArduSub convention).
        climb = 0.0 if timed_out else (g.thrust - 0.5) * 2.0
        speed = ctx.params["PILOT_SPEED_UP"] if climb > 0 else pilot_speed_dn(ctx.params)
        w = -climb * speed / 100.0
        surface_z = -ctx.params["SURFACE_DEPTH"] / 100.0
        self.hold[2], w = stop_descent(ctx, self.hold[2], max(surface_z, self.hold[2] + w * ctx.dt), w)
        self.hold[:2] = ctx.estimate.position_ned[:2]
        self.heading.reset(g.attitude[2])
        if timed_out:
            attitude, rates = np.array([0.0, 0.0, g.attitude[2]]), np.zeros(3)
        else:
            attitude, rates = g.attitude.copy(), np.nan_to_num(g.body_rates)
        return Setpoint(position_ned=np.array([np.nan, np.nan, self.hold[2]]),
                        velocity_ned=np.array([np.nan, np.nan, w]), attitude=attitude, rates=rates)
