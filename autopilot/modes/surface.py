"""SURFACE (ArduSub 9): climb to the surface at PILOT_SPEED_UP with attitude held level; once there the autopilot
hands over to ALT_HOLD, which holds that depth (ArduSub's ModeSurface::run, ModeReason SURFACE_COMPLETE).

The surface is SURFACE_DEPTH (negative cm, ArduSub's default -10 cm). NAV_LAND in a mission and the
surface failsafes end here.
"""
from __future__ import annotations

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import ModeContext
from autopilot.modes.stabilize import Stabilize


class Surface(Stabilize):
    number = 9
    name = "SURFACE"
    requires_depth = True

    def enter(self, ctx: ModeContext) -> None:
        super().enter(ctx)
        self.z = ctx.estimate.position_ned[2]

    def update(self, ctx: ModeContext) -> Setpoint:
        attitude, rates = self.attitude(ctx)
        surface_z = -ctx.params["SURFACE_DEPTH"] / 100.0
        speed = ctx.params["PILOT_SPEED_UP"] / 100.0
        self.z = max(surface_z, self.z - speed * ctx.dt)
        w = -speed if self.z > surface_z else 0.0
        return Setpoint(position_ned=np.array([np.nan, np.nan, self.z]),
                        velocity_ned=np.array([np.nan, np.nan, w]),
                        attitude=attitude, rates=rates)

    @staticmethod
    def surfaced(ctx: ModeContext) -> bool:
        """True once the vehicle is within 5 cm of the surface depth."""
        return ctx.estimate.position_ned[2] <= -ctx.params["SURFACE_DEPTH"] / 100.0 + 0.05
