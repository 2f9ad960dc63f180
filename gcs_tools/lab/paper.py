"""The paper's figures (sections 2.3 and 3), for the side-by-side tables.

The paper: "Design of a control architecture for an underwater remotely operated vehicle (ROV) used for search
and rescue operations" (Batangas State University; received January 27, 2022): a 6-DOF Fossen model, six PIDs
tuned on the linearised plant, and a helix flown against a water current.

Units as printed by the paper; "N/A" where the paper gives none. Table 3's settling times are labelled
"(ms)" in the paper but are clearly seconds (settling after a 32-243 s rise), and are kept as printed.
"""
from __future__ import annotations

DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
ANGLES = ("roll", "pitch", "yaw")

# Section 2.3: targets for every controller.
TARGETS = {"rise_time_s": 2.0, "settling_time_s": 5.0, "steady_error_pct": 5.0, "overshoot_pct": 30.0}

# Table 2: the paper's PID gains (tuned on its own model, for its own units; shown for reference only).
TABLE2 = {"roll": (0.0, 7.61e4, 0.0), "pitch": (0.0, 3.16e5, 0.0), "yaw": (4.39, 1.03e-2, 4.15e2),
          "x": (9.88e5, 9.36e3, 6.29e6), "y": (1.18e6, 1.12e4, 7.51e6), "z": (1.12e5, 1.06e4, 7.15e6)}

# Table 3: step responses with the other controllers off.
TABLE3 = {
    "rise_time_s": {"roll": 243, "pitch": 63.2, "yaw": 3.66, "x": 36.5, "y": 34.8, "z": 32.2},
    "peak": {"roll": None, "pitch": None, "yaw": 1.23, "x": 1.02, "y": 1.16, "z": 1.12},
    "peak_time_s": {"roll": None, "pitch": None, "yaw": 7.4, "x": 125, "y": 110, "z": 106},
    "overshoot_pct": {"roll": None, "pitch": None, "yaw": 22.5, "x": 2, "y": 16, "z": 11.7},
    "settling_time_s": {"roll": 431, "pitch": 120, "yaw": 24, "x": 243, "y": 257, "z": 269},
}

# Fig. 8a: overshoot of the combined attitude step (10, -10, 10) deg in roll, yaw, pitch; settles within 0.1 %.
FIG8A_OVERSHOOT_PCT = {"roll": 20.0, "yaw": 22.0, "pitch": 13.0}
FIG8A_STEP_DEG = {"roll": 10.0, "pitch": 10.0, "yaw": -10.0}
# Fig. 8b: "less than 0.1 % difference" between 3 and 6 noisy channels.
FIG8B_DIFF_PCT = 0.1

# Table 4: average settling error per axis [%].
TABLE4 = {"roll": 1.60, "pitch": 1.01, "yaw": 1.98, "x": 0.80, "y": 1.11, "z": 2.00}

# Section 3, Fig. 9-10: helix eq. 16 (radius 100 m, 2 m per radian), current "equivalent to a 10 m
# displacement in all the directions"; error deviation [m] and path correction [%] per axis.
HELIX_RADIUS_M = 100.0
HELIX_DEPTH_PER_RAD_M = 2.0
HELIX_DISPLACEMENT_M = 10.0
HELIX_STD_M = {"x": 2.35, "y": 2.45, "z": 0.41}
HELIX_PATH_CORRECTION_PCT = {"x": 76.5, "y": 75.5, "z": 99.59}


def fmt(value, digits: int = 3) -> str:
    """A table cell: None -> N/A, inf -> inf, numbers to `digits` significant figures."""
    if value is None:
        return "N/A"
    if isinstance(value, str):
        return value
    return f"{value:.{digits}g}"
