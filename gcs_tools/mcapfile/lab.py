"""Lab runs (simulated time, true pose and the reference the loops were given, NED) as MCAP and, on request, as a
Rerun recording: what `rov-lab helix|step|sweep --mcap FILE --rrd FILE` write, every run of the command in one file.

A run is a `LabRun`: its name (`helix`, `table3_z`, `fig8a_on`, `sweep_yaw_-45`, ...), the times of its control
ticks [s], its true eta (n, 3) position or (n, 6) pose (NED [m], zyx Euler angles [rad]) and its reference of the
same width (per tick, or one row held for the whole run: a step's set-point).

MCAP channels per run R: /tf (world -> ned static, ned -> R true pose), /lab/R/truth/pose and /lab/R/reference/pose
(foxglove.PoseInFrame in `ned`), /lab/R/run (rov.lab.Run: time_s, position, reference, and for poses attitude,
reference_attitude [rad]). The Rerun recording holds per run `world/R/truth` and `world/R/reference` transforms,
`world/R/truth_path` and `world/R/reference_path`, and `R/dof/<dof>` (reference, truth) series, on `sim_time`, NED
shown upright. Both files are written under a .part name and renamed when complete.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_tools.mcapfile.schemas import message_type

RUN = message_type("rov.lab", "Run", [("time_s", "double"), ("position", "repeated"), ("reference", "repeated"),
                                      ("attitude", "repeated"), ("reference_attitude", "repeated")])
DOFS = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class LabRun:
    """One run: name, t (n,) [s], eta (n, 3|6) true, reference (n, 3|6) or (3|6,) held (NED m, rad)."""
    name: str
    t: np.ndarray
    eta: np.ndarray
    reference: np.ndarray

    @classmethod
    def of(cls, name: str, t, eta, reference) -> "LabRun":
        t, eta = np.asarray(t, float), np.asarray(eta, float)
        ref = np.broadcast_to(np.asarray(reference, float), eta.shape)
        if eta.ndim != 2 or eta.shape[1] not in (3, 6) or len(t) != len(eta):
            raise ValueError(f"lab run {name}: eta must be (n, 3) or (n, 6) with n = len(t), got {eta.shape}")
        return cls(name, t, eta, ref)


def write_mcap(path: str | Path, runs: list[LabRun]) -> Path:
    import foxglove
    from foxglove.channels import FrameTransformChannel, PoseInFrameChannel
    from foxglove.messages import FrameTransform, Pose, PoseInFrame, Quaternion, Vector3

    from gcs_tools.mcapfile.writer import NED, NED_IN_WORLD, WORLD, ns, position, quaternion, stamp
    path = Path(path)
    partial = path.with_name(path.name + ".part")
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(partial), allow_overwrite=True, context=context)
    tf = FrameTransformChannel("/tf", context=context)
    level = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

    def attitude(row):
        return quaternion(*row[3:6]) if len(row) == 6 else level
    try:
        first = min((float(r.t[0]) for r in runs if len(r.t)), default=0.0)
        tf.log(FrameTransform(timestamp=stamp(first), parent_frame_id=WORLD, child_frame_id=NED,
                              translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=NED_IN_WORLD), log_time=ns(first))
        for r in runs:
            truth, reference = (PoseInFrameChannel(f"/lab/{r.name}/{n}/pose", context=context)
                                for n in ("truth", "reference"))
            run = foxglove.Channel(f"/lab/{r.name}/run", message_encoding="protobuf", context=context,
                                   schema=foxglove.Schema(name=RUN.full_name, encoding="protobuf", data=RUN.schema))
            for tk, p, q in zip(r.t, r.eta, r.reference):
                when = ns(tk)
                tf.log(FrameTransform(timestamp=stamp(tk), parent_frame_id=NED, child_frame_id=r.name,
                                      translation=position(p), rotation=attitude(p)), log_time=when)
                truth.log(PoseInFrame(timestamp=stamp(tk), frame_id=NED,
                                      pose=Pose(position=position(p), orientation=attitude(p))), log_time=when)
                reference.log(PoseInFrame(timestamp=stamp(tk), frame_id=NED,
                                          pose=Pose(position=position(q), orientation=attitude(q))), log_time=when)
                run.log(RUN.encode(time_s=float(tk), position=list(p[:3]), reference=list(q[:3]),
                                   attitude=list(p[3:]), reference_attitude=list(q[3:])), log_time=when)
    finally:
        writer.close()
    partial.replace(path)
    return path


def write_rrd(path: str | Path, runs: list[LabRun]) -> Path:
    import rerun as rr

    from gcs_tools.view.columns import TIMELINE
    from gcs_tools.view.scene import REFERENCE_RGB, TRAIL_RGB, quaternion_xyzw
    path = Path(path)
    partial = path.with_name(path.name + ".part")
    rec = rr.RecordingStream("rov_lab")
    rec.set_sinks(rr.FileSink(str(partial)))
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True, recording=rec)
    for r in runs:
        rr.log(f"world/{r.name}/truth_path", rr.LineStrips3D([r.eta[:, :3]], colors=[TRAIL_RGB]), static=True,
               recording=rec)
        rr.log(f"world/{r.name}/reference_path", rr.LineStrips3D([r.reference[:, :3]], colors=[REFERENCE_RGB]),
               static=True, recording=rec)
        index = [rr.TimeColumn(TIMELINE, duration=r.t)]
        for name, eta in (("truth", r.eta), ("reference", r.reference)):
            rotation = ({"quaternion": np.array([quaternion_xyzw(*row[3:6]) for row in eta])}
                        if eta.shape[1] == 6 else {})
            rr.send_columns(f"world/{r.name}/{name}", indexes=index,
                            columns=rr.Transform3D.columns(translation=eta[:, :3], **rotation), recording=rec)
        for k in range(r.eta.shape[1]):
            rr.log(f"{r.name}/dof/{DOFS[k]}", rr.SeriesLines(names=["reference", "truth"]), static=True,
                   recording=rec)
            rr.send_columns(f"{r.name}/dof/{DOFS[k]}", indexes=index, recording=rec,
                            columns=rr.Scalars.columns(scalars=np.column_stack([r.reference[:, k], r.eta[:, k]])))
    rec.flush()
    rec.disconnect()
    partial.replace(path)
    return path


def write_requested(args, runs: list[LabRun]) -> None:
    """The files a lab command's --mcap and --rrd options ask for (neither: nothing)."""
    if getattr(args, "mcap", None):
        write_mcap(args.mcap, runs)
    if getattr(args, "rrd", None):
        write_rrd(args.rrd, runs)


def requested(args) -> bool:
    return bool(getattr(args, "mcap", None) or getattr(args, "rrd", None))
