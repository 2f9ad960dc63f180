"""AUTO (ArduSub 3): fly the uploaded mission (autopilot/mission/runner.py supplies the reference)."""
from __future__ import annotations

import math

import numpy as np

from autopilot.control.setpoint import Setpoint
from autopilot.modes.base import Mode, ModeContext


class Auto(Mode):
    number = 3
    name = "AUTO"
    requires_depth = True
    requires_position = True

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

    def update(self, ctx: ModeContext) -> Setpoint:
        ref = ctx.mission.update(ctx.t, ctx.estimate)
        if not math.isnan(ref.yaw):
            self.yaw = ref.yaw
        yaw_rate = 0.0 if math.isnan(ref.yaw_rate) else ref.yaw_rate
        return Setpoint(position_ned=np.asarray(ref.position_ned, float).copy(),
                        velocity_ned=np.asarray(ref.velocity_ned, float).copy(),
                        accel_ned=np.asarray(ref.accel_ned, float).copy(),
                        attitude=np.array([0.0, 0.0, self.yaw]), rates=np.array([0.0, 0.0, yaw_rate]))
