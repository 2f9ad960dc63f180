"""A lab run's trajectory (simulated time, true position and the autopilot's reference, NED [m]) as MCAP and,
on request, as a Rerun recording: what `rov-lab helix --mcap FILE --rrd FILE` writes.

MCAP channels: /tf (world -> ned static, ned -> rov1 true position), /lab/truth/pose and /lab/reference/pose
(foxglove.PoseInFrame in `ned`), /lab/run (rov.lab.Run: time_s, position, reference). The Rerun recording
holds `world/rov1/truth` and `world/rov1/reference` transforms and both paths, on `sim_time`, NED shown upright.
Both files are written under a .part name and renamed when complete.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs_tools.mcapfile.schemas import message_type

RUN = message_type("rov.lab", "Run", [("time_s", "double"), ("position", "repeated"), ("reference", "repeated")])


def write_mcap(path: str | Path, t, pos, ref) -> Path:
    import foxglove
    from foxglove.channels import FrameTransformChannel, PoseInFrameChannel
    from foxglove.messages import FrameTransform, Pose, PoseInFrame, Quaternion, Vector3

    from gcs_tools.mcapfile.writer import NED, NED_IN_WORLD, WORLD, ns, position, stamp
    path = Path(path)
    partial = path.with_name(path.name + ".part")
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(partial), allow_overwrite=True, context=context)
    tf = FrameTransformChannel("/tf", context=context)
    truth, reference = (PoseInFrameChannel(f"/lab/{n}/pose", context=context) for n in ("truth", "reference"))
    run = foxglove.Channel("/lab/run", message_encoding="protobuf", context=context,
                           schema=foxglove.Schema(name=RUN.full_name, encoding="protobuf", data=RUN.schema))
    level = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
    try:
        for k, (tk, p, r) in enumerate(zip(np.asarray(t, float), np.asarray(pos, float), np.asarray(ref, float))):
            when = ns(tk)
            if k == 0:
                tf.log(FrameTransform(timestamp=stamp(tk), parent_frame_id=WORLD, child_frame_id=NED,
                                      translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=NED_IN_WORLD), log_time=when)
            tf.log(FrameTransform(timestamp=stamp(tk), parent_frame_id=NED, child_frame_id="rov1",
                                  translation=position(p), rotation=level), log_time=when)
            truth.log(PoseInFrame(timestamp=stamp(tk), frame_id=NED, pose=Pose(position=position(p), orientation=level)),
                      log_time=when)
            reference.log(PoseInFrame(timestamp=stamp(tk), frame_id=NED,
                                      pose=Pose(position=position(r), orientation=level)), log_time=when)
            run.log(RUN.encode(time_s=float(tk), position=list(p), reference=list(r)), log_time=when)
    finally:
        writer.close()
    partial.replace(path)
    return path


def write_rrd(path: str | Path, t, pos, ref) -> Path:
    import rerun as rr

    from gcs_tools.view.columns import TIMELINE
    from gcs_tools.view.scene import REFERENCE_RGB, TRAIL_RGB
    path = Path(path)
    partial = path.with_name(path.name + ".part")
    rec = rr.RecordingStream("rov_lab")
    rec.set_sinks(rr.FileSink(str(partial)))
    t, pos, ref = np.asarray(t, float), np.asarray(pos, float), np.asarray(ref, float)
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True, recording=rec)
    rr.log("world/truth_path", rr.LineStrips3D([pos], colors=[TRAIL_RGB]), static=True, recording=rec)
    rr.log("world/reference_path", rr.LineStrips3D([ref], colors=[REFERENCE_RGB]), static=True, recording=rec)
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    for name, xyz in (("truth", pos), ("reference", ref)):
        rr.send_columns(f"world/rov1/{name}", indexes=index, columns=rr.Transform3D.columns(translation=xyz),
                        recording=rec)
    rec.flush()
    rec.disconnect()
    partial.replace(path)
    return path


def write_requested(args, t, pos, ref) -> None:
    """The files a lab command's --mcap and --rrd options ask for (neither: nothing)."""
    if getattr(args, "mcap", None):
        write_mcap(args.mcap, t, pos, ref)
    if getattr(args, "rrd", None):
        write_rrd(args.rrd, t, pos, ref)
