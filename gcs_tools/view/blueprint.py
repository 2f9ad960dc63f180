"""The layout `rov-gcs view` opens with (a Rerun blueprint, sent with the data and saved in --save files).

Left: the 3-D scene, as a chase view of the first vehicle and (second tab) the whole world in NED. Right, in tabs: per-DOF set-point against
estimate and truth, the PID terms, thrusters, EKF and battery; below them the events log. With several
vehicles each gets its own tab per group (entity trees `rov<N>/...` of series.py).
"""
from __future__ import annotations

from pathlib import Path

import rerun.blueprint as rrb

from gcs_tools.view.series import DOFS, INNOVATIONS

APP_ID = "rov_gcs_view"


def _dof_views(root: str) -> list:
    return [rrb.TimeSeriesView(origin=f"{root}/dof/{dof}", name=f"{root} {dof}") for dof in DOFS]


def _vehicle_tabs(sysid: int) -> list:
    r = f"rov{sysid}"
    return [
        rrb.Grid(*_dof_views(r), name=f"{r} pose"),
        rrb.Grid(*[rrb.TimeSeriesView(origin=f"{r}/pid/{dof}", name=f"{r} PID {dof}") for dof in DOFS],
                 name=f"{r} PID"),
        rrb.Vertical(rrb.TimeSeriesView(origin=f"{r}/thrusters/command", name=f"{r} thruster commands"),
                     rrb.TimeSeriesView(origin=f"{r}/thrusters/current", name=f"{r} thruster currents"),
                     rrb.TimeSeriesView(origin=f"{r}/tau", name=f"{r} wrench"), name=f"{r} thrusters"),
        rrb.Grid(*[rrb.TimeSeriesView(origin=f"{r}/ekf/innovations/{field}", name=f"{r} {field} innovation")
                   for field in INNOVATIONS],
                 rrb.TimeSeriesView(origin=f"{r}/ekf/test_ratios", name=f"{r} EKF test ratios"),
                 rrb.TimeSeriesView(origin=f"{r}/ekf/position_std", name=f"{r} EKF position std"),
                 rrb.TimeSeriesView(origin=f"{r}/ekf/velocity_std", name=f"{r} EKF velocity std"),
                 rrb.TimeSeriesView(origin=f"{r}/ekf/attitude_std", name=f"{r} EKF attitude std"),
                 name=f"{r} EKF"),
        rrb.TimeSeriesView(origin=f"{r}/battery", name=f"{r} battery"),
    ]


EYE_OFFSET_M = (-2.0, -2.0, -1.2)   # world view's camera start: behind (north-west of) and above the vehicle, NED [m]
CHASE_EYE_M = (-2.5, -1.5, -1.2)    # chase view's camera in the vehicle's body FRD: behind, to port, above [m]


def blueprint(sysids: list[int], start_ned=None) -> rrb.Blueprint:
    """The layout. Left, in tabs: a chase view of the first vehicle (the space's origin is its true pose, so the
    camera sits in its body frame and the vehicle stays framed however far it flies, the NED world drawn around
    it), then the whole world in NED (with start_ned, the first vehicle's first position, its camera starts
    near it and follows it)."""
    first = f"/world/rov{sysids[0]}/truth"
    chase = rrb.Spatial3DView(origin=first, contents=["/world/**"], name=f"rov{sysids[0]} (chase view)",
                              eye_controls=rrb.EyeControls3D(position=list(CHASE_EYE_M), look_target=[0.0, 0.0, 0.0],
                                                             eye_up=[0.0, 0.0, -1.0]))
    eye = rrb.EyeControls3D(tracking_entity=first, eye_up=[0.0, 0.0, -1.0])
    if start_ned is not None:
        look = [float(v) for v in start_ned]
        eye = rrb.EyeControls3D(tracking_entity=first, eye_up=[0.0, 0.0, -1.0], look_target=look,
                                position=[a + b for a, b in zip(look, EYE_OFFSET_M)])
    world = rrb.Spatial3DView(origin="world", name="world (NED, down is down)", eye_controls=eye)
    tabs = [tab for sysid in sysids for tab in _vehicle_tabs(sysid)]
    logs = rrb.TextLogView(origin="/", contents=[f"rov{s}/events" for s in sysids], name="events")
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(chase, world), rrb.Vertical(rrb.Tabs(*tabs), logs, row_shares=[3, 1]),
                       column_shares=[3, 2]),
        collapse_panels=True)


def save(path: str | Path, sysids: list[int]) -> Path:
    """Write the layout as a .rbl file (open it with `rerun FILE.rbl` beside a recording)."""
    blueprint(sysids).save(APP_ID, str(path))
    return Path(path)
