"""STABILIZE (ArduSub 0): attitude held level, heading held when the yaw stick is centred, translation manual."""
from __future__ import annotations

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import HeadingHold, Mode, ModeContext, pilot_manual


class Stabilize(Mode):
    number = 0
    name = "STABILIZE"
    requires_attitude = True

    def __init__(self) -> None:
        self.heading = HeadingHold()

    def enter(self, ctx: ModeContext) -> None:
        self.heading.reset(ctx.estimate.euler[2])

    def attitude(self, ctx: ModeContext) -> tuple[np.ndarray, np.ndarray]:
        """Level roll and pitch, held heading: (attitude [rad], rate feed-forward [rad/s])."""
        yaw, yaw_rate = self.heading.update(ctx, ctx.pilot.r)
        return np.array([0.0, 0.0, yaw]), np.array([0.0, 0.0, yaw_rate])

    def update(self, ctx: ModeContext) -> Setpoint:
        attitude, rates = self.attitude(ctx)
        return Setpoint(attitude=attitude, rates=rates, manual=pilot_manual(ctx, "xyz"))
