"""POSHOLD (ArduSub 16): hold position, depth and heading; the sticks move the held point.

x/y sticks command a body-frame velocity up to PILOT_SPEED [cm/s], the z stick a climb rate as ALT_HOLD,
the yaw stick a yaw rate. The held point is integrated from those rates (a "carrot" with velocity
feed-forward), and never leads the vehicle by more than MAX_LEAD_M so releasing the sticks stops promptly.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import DepthHold, HeadingHold, Mode, ModeContext, deadzone

MAX_LEAD_M = 1.0   # how far the held point may run ahead of the vehicle [m]


class PosHold(Mode):
    number = 16
    name = "POSHOLD"
    requires_depth = True
    requires_position = True

    def __init__(self) -> None:
        self.heading = HeadingHold()
        self.depth = DepthHold()
        self.xy = np.zeros(2)

    def enter(self, ctx: ModeContext) -> None:
        est = ctx.estimate
        self.heading.reset(est.euler[2])
        self.depth.reset(est.position_ned[2])
        self.xy = est.position_ned[:2].copy()

    def update(self, ctx: ModeContext) -> Setpoint:
        est = ctx.estimate
        yaw, yaw_rate = self.heading.update(ctx, ctx.pilot.r)
        z, w = self.depth.update(ctx, ctx.pilot.z)
        speed = ctx.params["PILOT_SPEED"] / 100.0
        vx_body, vy_body = deadzone(ctx.pilot.x) * speed, deadzone(ctx.pilot.y) * speed
        c, s = math.cos(est.euler[2]), math.sin(est.euler[2])
        v_ne = np.array([c * vx_body - s * vy_body, s * vx_body + c * vy_body])
        self.xy = self.xy + v_ne * ctx.dt
        lead = self.xy - est.position_ned[:2]
        dist = float(np.hypot(*lead))
        if dist > MAX_LEAD_M:
            self.xy = est.position_ned[:2] + lead * (MAX_LEAD_M / dist)
        return Setpoint(position_ned=np.array([self.xy[0], self.xy[1], z]),
                        velocity_ned=np.array([v_ne[0], v_ne[1], w]),
                        attitude=np.array([0.0, 0.0, yaw]), rates=np.array([0.0, 0.0, yaw_rate]))
