"""ACRO (ArduSub 1): the pilot sets body rates (yaw stick -> yaw rate, roll and pitch rates zero); translation manual."""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import Mode, ModeContext, deadzone, pilot_manual


class Acro(Mode):
    number = 1
    name = "ACRO"
    requires_attitude = True

    def update(self, ctx: ModeContext) -> Setpoint:
        yaw_rate = deadzone(ctx.pilot.r) * math.radians(ctx.params["PILOT_YAW_RATE"])
        return Setpoint(rates=np.array([0.0, 0.0, yaw_rate]), manual=pilot_manual(ctx, "xyz"))
