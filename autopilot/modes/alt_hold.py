"""ALT_HOLD (ArduSub 2, "depth hold"): STABILIZE plus depth control; the z stick moves the held depth."""
from __future__ import annotations

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import DepthHold, ModeContext, pilot_manual
from autopilot.modes.stabilize import Stabilize


class AltHold(Stabilize):
    number = 2
    name = "ALT_HOLD"
    requires_depth = True

    def __init__(self) -> None:
        super().__init__()
        self.depth = DepthHold()

    def enter(self, ctx: ModeContext) -> None:
        super().enter(ctx)
        self.depth.reset(ctx.estimate.position_ned[2])

    def update(self, ctx: ModeContext) -> Setpoint:
        attitude, rates = self.attitude(ctx)
        z, w = self.depth.update(ctx, ctx.pilot.z)
        return Setpoint(position_ned=np.array([np.nan, np.nan, z]),
                        velocity_ned=np.array([np.nan, np.nan, w]),
                        attitude=attitude, rates=rates, manual=pilot_manual(ctx, "xy"))
