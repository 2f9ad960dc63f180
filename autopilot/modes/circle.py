"""CIRCLE (ArduSub 7): circle a centre CIRCLE_RADIUS ahead of the vehicle at CIRCLE_RATE, nose to the centre.

As ArduPilot's AC_Circle: the centre is placed one radius ahead when the mode starts, positive rates
turn clockwise seen from above, and the depth at entry is held.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import Mode, ModeContext, wrap_pi


class Circle(Mode):
    number = 7
    name = "CIRCLE"
    requires_depth = True
    requires_position = True

    def enter(self, ctx: ModeContext) -> None:
        est = ctx.estimate
        radius = ctx.params["CIRCLE_RADIUS"] / 100.0
        psi = est.euler[2]
        self.centre = est.position_ned[:2] + radius * np.array([math.cos(psi), math.sin(psi)])
        self.angle = wrap_pi(psi + math.pi)     # the vehicle's bearing seen from the centre
        self.z = est.position_ned[2]

    def update(self, ctx: ModeContext) -> Setpoint:
        radius = ctx.params["CIRCLE_RADIUS"] / 100.0
        rate = math.radians(ctx.params["CIRCLE_RATE"])
        self.angle = wrap_pi(self.angle + rate * ctx.dt)
        c, s = math.cos(self.angle), math.sin(self.angle)
        position = np.array([self.centre[0] + radius * c, self.centre[1] + radius * s, self.z])
        velocity = np.array([-radius * rate * s, radius * rate * c, 0.0])
        accel = np.array([-radius * rate * rate * c, -radius * rate * rate * s, 0.0])
        yaw = wrap_pi(self.angle + math.pi)     # nose toward the centre
        return Setpoint(position_ned=position, velocity_ned=velocity, accel_ned=accel,
                        attitude=np.array([0.0, 0.0, yaw]), rates=np.array([0.0, 0.0, rate]))
