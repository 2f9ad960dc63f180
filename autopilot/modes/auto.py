"""AUTO (ArduSub 3): fly the uploaded mission (autopilot/mission/runner.py supplies the reference)."""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import HeadingHold, Mode, ModeContext


class Auto(Mode):
    number = 3
    name = "AUTO"
    requires_depth = True
    requires_position = True

    def __init__(self) -> None:
        self.heading = HeadingHold()     # slews to a MAV_CMD_CONDITION_YAW sent as a command
        self._override = None

    def entry_check(self, ctx: ModeContext) -> str | None:
        reason = super().entry_check(ctx)
        if reason is None and len(ctx.mission.mission) <= 1:
            return "AUTO requires a mission"
        # Every reason the runner's start() would raise for, refused here: enter() must not fail half-way
        # (the mode is already switched then, and the control loop would meet a runner that never started).
        return reason or ctx.mission.mission.flyable_reason()

    def enter(self, ctx: ModeContext) -> None:
        ctx.mission.start(ctx.t, ctx.estimate)
        self.yaw = ctx.estimate.euler[2]
        self._override = None

    def update(self, ctx: ModeContext) -> Setpoint:
        ref = ctx.mission.update(ctx.t, ctx.estimate)
        if ctx.yaw_override is not None:
            # CONDITION_YAW sent as a command (ArduSub set_auto_yaw_look_at_heading): it owns the heading,
            # slewing from the one commanded last tick at its rate, until the mode changes (the autopilot
            # clears the override then).
            if ctx.yaw_override is not self._override:
                self._override = ctx.yaw_override
                self.heading.reset(self.yaw)
            self.yaw, yaw_rate = self.heading.update(ctx, 0.0)
        else:
            if not math.isnan(ref.yaw):
                self.yaw = ref.yaw
            yaw_rate = 0.0 if math.isnan(ref.yaw_rate) else ref.yaw_rate
        return Setpoint(position_ned=np.asarray(ref.position_ned, float).copy(),
                        velocity_ned=np.asarray(ref.velocity_ned, float).copy(),
                        accel_ned=np.asarray(ref.accel_ned, float).copy(),
                        attitude=np.array([0.0, 0.0, self.yaw]), rates=np.array([0.0, 0.0, yaw_rate]))
