"""The Zenoh telemetry of one or more vehicles to an MCAP file, every message stamped with simulated time.

Channels (topic: schema), for vehicle N:
    /rov/N/<topic>          rov.telemetry.<Topic>   every telemetry topic of docs/telemetry.md, all fields by
                                                     name (time_s, seq, then the table's fields; vectors as
                                                     repeated double); what `rov-gcs plot` reads back
    /tf                     foxglove.FrameTransform  world -> ned (static, 180 deg about x: NED shown upright
                                                     in z-up viewers), ned -> rovN (truth), ned -> rovN/estimate,
                                                     ned -> rovN/setpoint
    /rov/N/truth/pose       foxglove.PoseInFrame     true pose in `ned`
    /rov/N/estimate/pose    foxglove.PoseInFrame     EKF pose in `ned`
    /rov/N/log              foxglove.Log             the vehicle's events (STATUSTEXT-like)
Log and publish times are the frame's simulated time [ns] (the vehicle clock, as MAVLink's time_boot_ms).
The file is written as FILE.part and renamed when closed, so a file under the final name is complete.
Metadata record `rov-gcs recording`: format, version, endpoint, frames and lost frames per channel.
"""
from __future__ import annotations

import json
import math
import threading
from pathlib import Path

import foxglove
from foxglove.channels import FrameTransformChannel, LogChannel, PoseInFrameChannel
from foxglove.messages import FrameTransform, Log, LogLevel, Pose, PoseInFrame, Quaternion, Timestamp, Vector3

from gcs_tools import telemetry
from gcs_tools.mcapfile.schemas import MessageType, camel, message_type

FORMAT, VERSION = "rov-gcs recording", 1
PACKAGE = "rov.telemetry"
WORLD, NED = "world", "ned"
NED_IN_WORLD = Quaternion(x=1.0, y=0.0, z=0.0, w=0.0)     # 180 deg about x: north stays, down becomes up
LEVELS = {0: LogLevel.Fatal, 1: LogLevel.Fatal, 2: LogLevel.Fatal, 3: LogLevel.Error, 4: LogLevel.Warning,
          5: LogLevel.Info, 6: LogLevel.Info, 7: LogLevel.Debug}
DOFS = ("x", "y", "z", "roll", "pitch", "yaw")


def telemetry_type(topic: str) -> MessageType:
    """rov.telemetry.<Topic> of a telemetry topic: time_s, seq, then its fields (vectors repeated)."""
    _, layout = telemetry.SCHEMAS[topic]
    fields = [("time_s", "double"), ("seq", "int64")]
    fields += [(name, "repeated" if how.isdigit() or how == "N" else "double") for name, how in layout]
    if topic in telemetry.TEXT_TOPICS:
        fields.append(("text", "string"))
    return message_type(PACKAGE, camel(topic), fields)


TYPES = {topic: telemetry_type(topic) for topic in telemetry.SCHEMAS}


def ns(t: float) -> int:
    return int(round(t * 1e9))


def stamp(t: float) -> Timestamp:
    n = ns(t)
    return Timestamp(sec=n // 1_000_000_000, nsec=n % 1_000_000_000)


def quaternion(phi: float, theta: float, psi: float) -> Quaternion:
    """zyx Euler angles [rad] (body FRD to NED) as a Foxglove quaternion."""
    cr, sr, cp, sp = math.cos(phi / 2), math.sin(phi / 2), math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return Quaternion(x=sr * cp * cy - cr * sp * sy, y=cr * sp * cy + sr * cp * sy,
                      z=cr * cp * sy - sr * sp * cy, w=cr * cp * cy + sr * sp * sy)


def position(eta) -> Vector3:
    return Vector3(x=float(eta[0]), y=float(eta[1]), z=float(eta[2]))


def pose(eta) -> Pose:
    return Pose(position=position(eta), orientation=quaternion(*eta[3:6]))


class McapWriter:
    """Writes decoded telemetry messages (add(sysid, message)) to path until close(); thread-safe."""

    def __init__(self, path: str | Path, meta: dict | None = None):
        self.path = Path(path)
        if self.path.is_dir():
            raise OSError(f"{self.path}: is a folder")
        self.meta = dict(meta or {})
        self._partial = self.path.with_name(self.path.name + ".part")
        self._context = foxglove.Context()
        self._writer = foxglove.open_mcap(str(self._partial), allow_overwrite=True, context=self._context)
        self._lock = threading.Lock()
        self._raw: dict[tuple[int, str], foxglove.Channel] = {}
        self._poses: dict[str, PoseInFrameChannel] = {}
        self._logs: dict[int, LogChannel] = {}
        self._tf = FrameTransformChannel("/tf", context=self._context)
        self._setpoint: dict[int, list] = {}
        self.frames: dict[str, int] = {}
        self.lost: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._world_sent = False

    def _channel(self, sysid: int, topic: str) -> foxglove.Channel:
        key = (sysid, topic)
        if key not in self._raw:
            kind = TYPES[topic]
            self._raw[key] = foxglove.Channel(f"/rov/{sysid}/{topic}", message_encoding="protobuf",
                                              schema=foxglove.Schema(name=kind.full_name, encoding="protobuf",
                                                                     data=kind.schema), context=self._context)
        return self._raw[key]

    def _pose(self, name: str) -> PoseInFrameChannel:
        if name not in self._poses:
            self._poses[name] = PoseInFrameChannel(name, context=self._context)
        return self._poses[name]

    def add(self, sysid: int, m: telemetry.Message) -> None:
        t, f, when = m.time_s, m.fields, ns(m.time_s)
        values = {k: (list(v) if hasattr(v, "__len__") and not isinstance(v, str) else v) for k, v in f.items()}
        payload = TYPES[m.topic].encode(time_s=t, seq=m.seq, **values)
        name = f"/rov/{sysid}/{m.topic}"
        with self._lock:
            self._count(name, m.seq)
            if not self._world_sent:
                self._world_sent = True
                self._tf.log(FrameTransform(timestamp=stamp(t), parent_frame_id=WORLD, child_frame_id=NED,
                                            translation=Vector3(x=0.0, y=0.0, z=0.0), rotation=NED_IN_WORLD),
                             log_time=when)
            self._channel(sysid, m.topic).log(payload, log_time=when)
            if m.topic in ("truth", "estimate"):
                child = f"rov{sysid}" if m.topic == "truth" else f"rov{sysid}/estimate"
                self._frame(t, child, f["eta"])
                self._pose(f"/rov/{sysid}/{m.topic}/pose").log(
                    PoseInFrame(timestamp=stamp(t), frame_id=NED, pose=pose(f["eta"])), log_time=when)
            elif m.topic == "events":
                if sysid not in self._logs:
                    self._logs[sysid] = LogChannel(f"/rov/{sysid}/log", context=self._context)
                self._logs[sysid].log(Log(timestamp=stamp(t), level=LEVELS.get(f["severity"], LogLevel.Info),
                                          message=f["text"], name=f"rov{sysid}"), log_time=when)
            elif m.topic.startswith("control/") and m.topic[8:] in DOFS:
                sp = self._setpoint.setdefault(sysid, [math.nan] * 6)
                sp[DOFS.index(m.topic[8:])] = f["setpoint"]
                if m.topic == "control/yaw" and all(math.isfinite(v) for v in sp[:3]):
                    self._frame(t, f"rov{sysid}/setpoint", [v if math.isfinite(v) else 0.0 for v in sp])

    def _frame(self, t: float, child: str, eta) -> None:
        self._tf.log(FrameTransform(timestamp=stamp(t), parent_frame_id=NED, child_frame_id=child,
                                    translation=position(eta), rotation=quaternion(*eta[3:6])), log_time=ns(t))

    def _count(self, name: str, seq: int) -> None:
        self.frames[name] = self.frames.get(name, 0) + 1
        prev = self._seq.get(name)
        if prev is not None and seq > prev + 1:
            self.lost[name] = self.lost.get(name, 0) + seq - prev - 1
        self._seq[name] = seq

    def discard(self) -> None:
        """Close the file and remove it (nothing was recorded worth keeping: the recording could not start)."""
        with self._lock:
            self._writer.close()
            self._partial.unlink(missing_ok=True)

    def close(self) -> dict:
        """Write the metadata, close the file and give it its final name; returns the metadata."""
        with self._lock:
            meta = dict(self.meta, format=FORMAT, version=VERSION, frames=self.frames, lost=self.lost)
            self._writer.write_metadata("rov-gcs recording", {"json": json.dumps(meta)})
            self._writer.close()
            self._partial.replace(self.path)
        return meta
