"""The helix of paper eq. 16 as a reference generator: position, velocity and acceleration feed-forward.

The paper (section 3) tracks x(t) = 100 cos t, y(t) = 100 sin t, z(t) = -2 t: a 100 m radius helix
with 2 m of height per radian (4 pi = 12.6 m a turn; the paper's text says "-50 m pitch", which the
equation does not give: we follow the equation). In the paper's scaling t is the angle itself, so
the vehicle would run at sqrt(100^2 + 2^2) = 100 m/s. Here the same curve is travelled at a
constant speed along the path that an ROV can hold (0.5 m/s say): tangential plus vertical
components make up `speed`.

Geometry (earth NED, metres, radians). The angle theta is the bearing from the centre to the
point, measured from north towards east, so that theta increasing is clockwise seen from above
(ArduPilot's convention: NAV_LOITER_TURNS param3 > 0 loiters clockwise, AP_Mission
`loiter_ccw = param3 < 0`). With phi in [0, 2 pi turns] the angle turned and k = depth_change /
(2 pi turns) the depth per radian:

    theta = start_angle + dir * phi               dir = +1 clockwise, -1 counter-clockwise
    p(phi) = centre + (R cos theta, R sin theta, k phi)
    |dp/dphi| = rho = sqrt(R^2 + k^2),  arc length s = rho phi,  curvature kappa = R / rho^2

so for a point moving with path speed s_dot and path acceleration s_ddot

    v = dp/ds s_dot,   a = d2p/ds2 s_dot^2 + dp/ds s_ddot,   d2p/ds2 = -(R cos theta, R sin theta, 0) / rho^2

The centripetal term is kappa s_dot^2 = R s_dot^2 / rho^2 (0.0025 m/s^2 at 0.5 m/s on the 100 m
circle). Nothing here assumes R small: the 100 m paper helix and a 2 m test helix use the same code,
and the angle is formed from s, not accumulated, so there is no drift over long runs.
the paper's x, y map to north, east (t increasing is then clockwise from above), and its z = -2 t is
read as altitude: the paper's helix descends (depth_change > 0), as a helix begun at the surface must.
"""
from __future__ import annotations

import math

import numpy as np

PAPER_RADIUS_M = 100.0          # paper eq. 16
PAPER_DEPTH_PER_RAD_M = 2.0     # paper eq. 16: |dz/dt| = 2 with t the angle


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"Helix {name} must be a finite number > 0, got {value!r}")
    return value


class Helix:
    """A helix from `start_ned` around a vertical axis, `turns` turns, changing depth by depth_change.

    centre_ned: (north, east, down) [m] of the axis at the starting depth.
    radius [m] > 0; depth_change [m], positive descends (0: a circle); turns > 0 (may be fractional);
    speed [m/s] > 0 along the path (for the time-based methods); clockwise seen from above;
    start_angle [rad]: bearing from the centre to the start point (0: north of the centre).
    Bad input raises ValueError.
    """

    __slots__ = ("centre_ned", "radius", "depth_change", "turns", "speed", "direction", "start_angle",
                 "k", "rho", "length", "duration")

    def __init__(self, centre_ned, radius: float, depth_change: float, turns: float, speed: float,
                 clockwise: bool = True, start_angle: float = 0.0) -> None:
        c = np.array(centre_ned, dtype=float).reshape(-1)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"Helix centre_ned must be 3 finite numbers, got {centre_ned!r}")
        self.radius = _positive("radius", radius)
        self.turns = _positive("turns", turns)
        self.speed = _positive("speed", speed)
        depth_change = float(depth_change)
        start_angle = float(start_angle)
        if not (math.isfinite(depth_change) and math.isfinite(start_angle)):
            raise ValueError("Helix depth_change and start_angle must be finite")
        c.flags.writeable = False
        self.centre_ned = c
        self.depth_change = depth_change
        self.direction = 1.0 if clockwise else -1.0
        self.start_angle = start_angle
        self.k = depth_change / (2.0 * math.pi * self.turns)       # depth per radian [m/rad]
        self.rho = math.hypot(self.radius, self.k)                  # |dp/dphi| [m/rad]
        self.length = self.rho * 2.0 * math.pi * self.turns         # arc length [m]
        self.duration = self.length / self.speed                    # [s] at constant speed

    @classmethod
    def paper_eq16(cls, speed: float = 0.5, turns: float = 1.0, centre_ned=(0.0, 0.0, 0.0)) -> Helix:
        """Paper eq. 16: radius 100 m, 2 m of depth per radian (descending), clockwise from north's
        x-axis start (x = 100, y = 0 at t = 0), travelled at `speed` m/s along the path."""
        return cls(centre_ned, PAPER_RADIUS_M, PAPER_DEPTH_PER_RAD_M * 2.0 * math.pi * turns, turns, speed,
                   clockwise=True, start_angle=0.0)

    # --- geometry along the arc length s [m] ---
    @property
    def horizontal_fraction(self) -> float:
        """Horizontal share of the path speed, R / rho (constant along a helix)."""
        return self.radius / self.rho

    @property
    def vertical_fraction(self) -> float:
        """Signed vertical share of the path speed, k / rho (positive descends)."""
        return self.k / self.rho

    @property
    def curvature(self) -> float:
        """kappa = R / rho^2 [1/m]: centripetal acceleration is kappa * speed^2."""
        return self.radius / (self.rho * self.rho)

    def theta(self, s: float) -> float:
        """Bearing [rad] from the axis to the point at arc length s (clamped to the path)."""
        s = min(max(s, 0.0), self.length)
        return self.start_angle + self.direction * s / self.rho

    def heading(self, s: float) -> float:
        """Direction of travel [rad, NED heading] at arc length s, wrapped to [-pi, pi)."""
        h = self.theta(s) + self.direction * 0.5 * math.pi
        return (h + math.pi) % (2.0 * math.pi) - math.pi

    def state_at(self, s: float, s_dot: float, s_ddot: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position [m], velocity [m/s], acceleration [m/s^2]) in NED at arc length s (clamped to
        [0, length]) for path speed s_dot and path acceleration s_ddot."""
        s = min(max(s, 0.0), self.length)
        phi = s / self.rho
        th = self.start_angle + self.direction * phi
        ct, st = math.cos(th), math.sin(th)
        r, k, rho, d = self.radius, self.k, self.rho, self.direction
        c = self.centre_ned
        position = np.array([c[0] + r * ct, c[1] + r * st, c[2] + k * phi])
        t_hat = np.array([-d * r * st / rho, d * r * ct / rho, k / rho])          # dp/ds, unit
        n_vec = np.array([-r * ct, -r * st, 0.0]) / (rho * rho)                  # d2p/ds2
        return position, t_hat * s_dot, n_vec * (s_dot * s_dot) + t_hat * s_ddot

    @property
    def start_ned(self) -> np.ndarray:
        return self.state_at(0.0, 0.0)[0]

    @property
    def end_ned(self) -> np.ndarray:
        return self.state_at(self.length, 0.0)[0]

    # --- the constant-speed time law: s = speed * t on [0, duration] ---
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) at time t [s] since the start at constant `speed`.
        Before 0 and after `duration` the point rests at the start / end (zero velocity)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"Helix time must be finite, got {t!r}")
        if t < 0.0 or t > self.duration:
            return self.state_at(0.0 if t < 0.0 else self.length, 0.0)
        return self.state_at(self.speed * t, self.speed)

    def position(self, t: float) -> np.ndarray:
        return self.sample(t)[0]

    def velocity(self, t: float) -> np.ndarray:
        return self.sample(t)[1]

    def acceleration(self, t: float) -> np.ndarray:
        return self.sample(t)[2]
