"""The vehicle's depth limits: NAV_DEPTH_MAX (the enclosure's rating) and NAV_FLOOR_MARGIN above the sea floor
the DVL sees, for every way a target depth is set.

- A target depth (GUIDED position, ALT_HOLD depth) beyond a limit is refused with the reason, as ArduSub refuses
  a destination outside its fence (mode_guided.cpp guided_set_destination, FENCE_ALT_MIN the deepest).
- A descent commanded as a rate (the pilot's climb stick in ALT_HOLD and POSHOLD, a GUIDED velocity target, a
  GUIDED attitude target's thrust) is stopped at the limit: the held depth goes no deeper and the downward
  feed-forward is dropped; the climb stays free. It is announced once, as a fence announces its breach
  (AC_Fence: one "fence breached" message until the vehicle is back inside), and announced again only after the
  target has come back LIMIT_REARM_M above the limit or the mode changed.
- A mission item whose depth is beyond a limit is refused at upload (mission.py, MAV_MISSION_INVALID_PARAM7).

Depths are metres down (NED z); the sea floor is the estimated depth plus the DVL's altitude, from a reading
under FLOOR_READING_MAX_AGE_S old (inf without one: then only NAV_DEPTH_MAX applies).
"""
from __future__ import annotations

import math

FLOOR_READING_MAX_AGE_S = 2.0   # a DVL altitude older than this no longer tells where the floor is
LIMIT_REARM_M = 0.5             # the target must come this far back above the limit before a new announcement
_EPS = 1e-6


class DepthLimits:
    """NAV_DEPTH_MAX and NAV_FLOOR_MARGIN. params: the autopilot's Params; floor: callable () -> the sea floor's
    depth [m] below the vehicle now (inf when unknown)."""

    def __init__(self, params, floor) -> None:
        self.params = params
        self.floor = floor
        self.stopped = False        # a descent was stopped at the limit this tick (set by the modes)
        self._announced = False

    def deepest(self) -> float:
        """The deepest depth a target may have now [m down]; inf for none. Once per control tick."""
        rated = self.params["NAV_DEPTH_MAX"]
        floor = self.floor() - self.params["NAV_FLOOR_MARGIN"]
        return min(rated if rated > 0 else math.inf, floor)

    def words(self) -> str:
        """Which limit deepest() is, in words: 'NAV_DEPTH_MAX 100 m' or 'the sea floor at 50.0 m less ...'."""
        rated = self.params["NAV_DEPTH_MAX"]
        floor, margin = self.floor(), self.params["NAV_FLOOR_MARGIN"]
        if rated > 0 and rated <= floor - margin:
            return f"NAV_DEPTH_MAX {rated:g} m"
        return f"the sea floor at {floor:.1f} m less NAV_FLOOR_MARGIN {margin:g} m (DVL)"

    def deep_reason(self, z: float, what: str = "target depth") -> str:
        """Why a depth z [m down] is beyond a limit ("" when it is not), e.g. 'target depth 60.0 m is below the
        sea floor at 50.0 m less NAV_FLOOR_MARGIN 1 m (DVL)'."""
        rated = self.params["NAV_DEPTH_MAX"]
        if rated > 0 and z > rated + _EPS:
            return f"{what} {z:.1f} m is below NAV_DEPTH_MAX {rated:g} m"
        floor = self.floor()
        margin = self.params["NAV_FLOOR_MARGIN"]
        if z > floor - margin + _EPS:
            return f"{what} {z:.1f} m is below the sea floor at {floor:.1f} m less NAV_FLOOR_MARGIN {margin:g} m (DVL)"
        return ""

    def target_reason(self, z: float) -> str:
        """Why a target depth z [m down] is refused ("" when it is not): above the surface (SURFACE_DEPTH) or
        beyond a limit."""
        if z < -self.params["SURFACE_DEPTH"] / 100.0 - _EPS:
            return "target depth is above the surface"
        return self.deep_reason(z)

    def rearm(self) -> None:
        """A mode change: the next stopped descent is announced again."""
        self._announced = False

    def after_tick(self, target_z: float, limit: float) -> str:
        """The announcement of a descent stopped this tick ("" when there is none to make): once per breach.
        target_z: the depth the mode held this tick [m] (nan when it held none); limit: this tick's deepest()."""
        if target_z < limit - LIMIT_REARM_M:         # false for nan
            self._announced = False
        if not self.stopped:
            return ""
        self.stopped = False
        if self._announced:
            return ""
        self._announced = True
        return f"Depth limit: descent stopped at {target_z:.1f} m ({self.words()})"


def stop_descent(ctx, z_from: float, z_to: float, w: float) -> tuple[float, float]:
    """A held depth moving from z_from to z_to at w [m/s, down +] this tick, stopped at ctx.depth_limit [m]: a
    descent goes no deeper than the limit (nor deeper than z_from when the vehicle already holds below it, e.g.
    over a rising floor), and its feed-forward is dropped; a climb is never touched. Returns (z, w) and marks
    the stop on ctx.limits."""
    limit = ctx.depth_limit
    if w > 0.0 and z_to > limit:
        if ctx.limits is not None:
            ctx.limits.stopped = True
        return max(min(z_from, z_to), limit), 0.0
    return z_to, w
