"""MANUAL (ArduSub 19): the sticks go straight to the thrusters; nothing is held."""
from __future__ import annotations

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import Mode, ModeContext, pilot_manual


class Manual(Mode):
    number = 19
    name = "MANUAL"

    def update(self, ctx: ModeContext) -> Setpoint:
        manual = pilot_manual(ctx, "xyzr")
        manual[3:5] = 0.0          # MANUAL_CONTROL carries no roll/pitch axes: no moment
        return Setpoint(manual=manual)
