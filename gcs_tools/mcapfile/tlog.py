"""A MAVLink telemetry log (.tlog: pymavlink's, 8-byte arrival time then each frame) to MCAP, so the tools
that open our recordings show a real ArduSub dive too (`rov-gcs convert FILE.tlog --mcap OUT`).

Time: each message is stamped on the vehicle's clock, its own time_boot_ms where it has one,
else the last such time heard from that vehicle; messages before the first timed one are skipped. A reboot (the
clock starting again from 0) goes on from where the last boot ended (gcs_tools/boot_clock.py) and is written to the
vehicle's log channel. A file without one MAVLink message of the vehicle's (pymavlink reads any bytes as some
"messages" of unknown ids) is refused, and so is an output that would overwrite the input.
Channels, for each vehicle (MAVLink system id) N:
    /mavlink/N/<TYPE>      mavlink.<TYPE>            every field of ATTITUDE, LOCAL_POSITION_NED,
                                                      GLOBAL_POSITION_INT, VFR_HUD, SCALED_PRESSURE*,
                                                      ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED,
                                                      POSITION_TARGET_GLOBAL_INT, SERVO_OUTPUT_RAW,
                                                      HEARTBEAT, SYS_STATUS, NAV_CONTROLLER_OUTPUT
    /mavlink/N/depth       rov.mavlink.Depth          depth [m, positive down] = -VFR_HUD.alt (ArduSub's depth)
    /tf                    foxglove.FrameTransform    world -> ned (static, NED shown upright), ned -> rovN
                                                      (LOCAL_POSITION_NED with the last ATTITUDE)
    /mavlink/N/pose        foxglove.PoseInFrame       the same pose
    /mavlink/N/log         foxglove.Log               STATUSTEXT
"""
from __future__ import annotations

import os
from pathlib import Path

import foxglove
from foxglove.channels import FrameTransformChannel, LogChannel, PoseInFrameChannel
from foxglove.messages import FrameTransform, Log, PoseInFrame, Vector3

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from gcs_tools.boot_clock import BootClock  # noqa: E402
from gcs_tools.mcapfile.schemas import MessageType, message_type  # noqa: E402
from gcs_tools.mcapfile.writer import LEVELS, NED, NED_IN_WORLD, WORLD, ns, pose, position, quaternion, stamp  # noqa: E402

TYPES = ("ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "VFR_HUD", "SCALED_PRESSURE", "SCALED_PRESSURE2",
         "SCALED_PRESSURE3", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "POSITION_TARGET_GLOBAL_INT",
         "SERVO_OUTPUT_RAW", "HEARTBEAT", "SYS_STATUS", "NAV_CONTROLLER_OUTPUT")
DEPTH = message_type("rov.mavlink", "Depth", [("depth_m", "double")])


class TlogError(ValueError):
    """A file that holds no MAVLink telemetry."""


def _type_of(msg) -> MessageType:
    fields = []
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        kind = "string" if isinstance(value, (str, bytes)) else "repeated" if isinstance(value, (list, tuple)) else "double"
        fields.append((name, kind))
    return message_type("mavlink", msg.get_type(), fields)


def _values(msg, kind: MessageType) -> dict:
    out = {}
    for field in kind.cls.DESCRIPTOR.fields:
        v = getattr(msg, field.name)
        out[field.name] = (v.decode("utf-8", "replace") if isinstance(v, bytes) else list(map(float, v))
                           if isinstance(v, (list, tuple)) else v if isinstance(v, str) else float(v))
    return out


def _clock_s(msg) -> float | None:
    """The vehicle clock [s] a message carries: time_boot_ms only (time_usec is boot time in some messages
    and Unix time in others, e.g. GPS_RAW_INT, so it is not trusted)."""
    return msg.time_boot_ms / 1e3 if hasattr(msg, "time_boot_ms") else None


def convert(tlog: str | Path, out: str | Path) -> dict:
    """Write out (MCAP, via out.part renamed at the end) from tlog; returns counts per channel.

    TlogError when the file holds no MAVLink message; a truncated last frame is ignored (counted)."""
    tlog, out = Path(tlog), Path(out)
    if not tlog.is_file():
        raise OSError(f"{tlog}: no such file")
    if not out.parent.is_dir():
        raise OSError(f"{out}: no folder {out.parent}")
    if out.is_dir():
        raise OSError(f"{out}: is a folder")
    if out.exists() and out.samefile(tlog):
        raise OSError(f"{out}: is the tlog itself; converting would overwrite it")
    log = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega", notimestamps=False)
    partial = out.with_name(out.name + ".part")
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(partial), allow_overwrite=True, context=context)
    channels: dict[str, object] = {}
    types: dict[str, MessageType] = {}
    counts: dict[str, int] = {}
    clock: dict[int, BootClock] = {}
    attitude: dict[int, tuple] = {}
    tf = FrameTransformChannel("/tf", context=context)
    world_sent = False
    seen = bad = 0

    def channel(topic: str, make):
        if topic not in channels:
            channels[topic] = make()
        counts[topic] = counts.get(topic, 0) + 1
        return channels[topic]

    try:
        while True:
            msg = log.recv_match(blocking=False)
            if msg is None:
                break
            kind = msg.get_type()
            if kind == "BAD_DATA" or kind.startswith("UNKNOWN_"):
                bad += 1                # (a message of an id the dialect lacks: random bytes make them)
                continue
            seen += 1
            sysid = msg.get_srcSystem()
            t = _clock_s(msg)
            if t is not None:
                boots = clock.setdefault(sysid, BootClock())
                rebooted = len(boots.reboots)
                t = boots.time(kind, t)
                if len(boots.reboots) > rebooted:
                    at, before = boots.reboots[-1]
                    channel(f"/mavlink/{sysid}/log", lambda: LogChannel(f"/mavlink/{sysid}/log", context=context)).log(
                        Log(timestamp=stamp(at), level=LEVELS.get(5), name=f"sysid {sysid}",
                            message=f"rov-gcs convert: the vehicle's clock started again from 0 after {before:.3f} s "
                                    f"(a reboot); its times go on from {at:.3f} s"), log_time=ns(at))
            elif sysid in clock:
                t = clock[sysid].now
            else:
                continue
            when = ns(t)
            if not world_sent:
                world_sent = True
                tf.log(FrameTransform(timestamp=stamp(t), parent_frame_id=WORLD, child_frame_id=NED,
                                      translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=NED_IN_WORLD), log_time=when)
            root = f"/mavlink/{sysid}"
            if kind in TYPES:
                mtype = types.setdefault(kind, _type_of(msg))
                schema = foxglove.Schema(name=mtype.full_name, encoding="protobuf", data=mtype.schema)
                channel(f"{root}/{kind}", lambda: foxglove.Channel(f"{root}/{kind}", message_encoding="protobuf",
                                                                   schema=schema, context=context)
                        ).log(mtype.encode(**_values(msg, mtype)), log_time=when)
            if kind == "ATTITUDE":
                attitude[sysid] = (msg.roll, msg.pitch, msg.yaw)
            elif kind == "VFR_HUD":
                depth = foxglove.Schema(name=DEPTH.full_name, encoding="protobuf", data=DEPTH.schema)
                channel(f"{root}/depth", lambda: foxglove.Channel(f"{root}/depth", message_encoding="protobuf",
                                                                  schema=depth, context=context)
                        ).log(DEPTH.encode(depth_m=-float(msg.alt)), log_time=when)
            elif kind == "LOCAL_POSITION_NED" and sysid in attitude:
                eta = (msg.x, msg.y, msg.z, *attitude[sysid])
                tf.log(FrameTransform(timestamp=stamp(t), parent_frame_id=NED, child_frame_id=f"rov{sysid}",
                                      translation=position(eta), rotation=quaternion(*eta[3:6])), log_time=when)
                channel(f"{root}/pose", lambda: PoseInFrameChannel(f"{root}/pose", context=context)).log(
                    PoseInFrame(timestamp=stamp(t), frame_id=NED, pose=pose(eta)), log_time=when)
            elif kind == "STATUSTEXT":
                channel(f"{root}/log", lambda: LogChannel(f"{root}/log", context=context)).log(
                    Log(timestamp=stamp(t), level=LEVELS.get(msg.severity), message=msg.text, name=f"sysid {sysid}"),
                    log_time=when)
    except BaseException:
        writer.close()
        partial.unlink(missing_ok=True)     # nothing half-written is left behind
        raise
    finally:
        writer.close()
        log.close()
    if seen == 0 or not counts:
        partial.unlink(missing_ok=True)
        raise TlogError(f"{tlog}: no MAVLink messages in it (not a telemetry log?)" if seen == 0 else
                        f"{tlog}: no vehicle telemetry in it ({seen} MAVLink messages, none with the vehicle's clock)")
    try:
        partial.replace(out)
    except OSError:
        partial.unlink(missing_ok=True)
        raise
    return {"command": "convert", "tlog": str(tlog), "mcap": str(out), "messages": seen, "bad_data": bad,
            "channels": counts}
