"""Record a vehicle's Zenoh telemetry (and optionally its MAVLink stream as a .tlog) to files.

The default format is MCAP (any name not ending in .npz): written as it arrives with Foxglove's schemas and
one protobuf channel per topic, on simulated time (gcs_tools/mcapfile/writer.py, docs/view.md).

The `.npz` format (numpy's zip of arrays, version 1, kept for numpy users; held in memory until the end). For every topic that sent at least one frame
(topic = key suffix of docs/telemetry.md, e.g. `estimate`, `sensors/imu`, `control/z`):

    "<topic>.t"        (n,)    float64   the frame's time [s, vehicle clock; after a reboot continued from where
                                          the last boot ended, gcs_tools/boot_clock.py]
    "<topic>.seq"      (n,)    int64     the frame's sequence number (gaps = lost frames)
    "<topic>.<field>"  (n,) or (n, k)    the field's values as float64 (ints and bools too), in the
                                          units, frames and order of docs/telemetry.md
    "events.text"      (n,)    str       the events topic's text
    "meta"             ()      str       JSON: format, version, sysid, endpoint, wall start/stop,
                                          frames per topic, lost frames per topic, decode errors, reboots

Frames of each topic are stored in the order they arrived. `load(path)` reads a recording back as a
`Recording` (`rec["control/z"]["setpoint"]`, `rec.topics`, `rec.meta`), from either format. The .tlog is pymavlink's: each
received MAVLink frame prefixed by its 8-byte big-endian arrival time in microseconds (mavlogdump reads it).
"""
from __future__ import annotations

import json
import threading
import time
import zipfile
from collections import defaultdict
from pathlib import Path

import numpy as np

from gcs_tools import telemetry
from gcs_tools.boot_clock import BootClock
from gcs_tools.client import Vehicle

FORMAT, VERSION = "rov-gcs recording", 1


class RecordingError(ValueError):
    """A file that is not a recording this module can read."""


class Recorder:
    """Collects decoded telemetry of one vehicle (sysid) from a zenoh endpoint until stop(): in memory, or
    straight into an MCAP writer (gcs_tools.mcapfile.writer.McapWriter) when one is given."""

    def __init__(self, sysid: int = 1, endpoint: str = telemetry.DEFAULT_ENDPOINT, mcap=None):
        self.sysid, self.endpoint, self.mcap = sysid, endpoint, mcap
        self._rows: dict[str, list] = defaultdict(list)
        self._lock = threading.Lock()
        self._sub = None
        self.errors = 0
        self.started = self.stopped = None
        self.clock = BootClock()        # frames are stamped on one timeline across the vehicle's reboots

    def _on_message(self, m: telemetry.Message) -> None:
        m = m._replace(time_s=self.clock.time(m.topic, m.time_s))
        if self.mcap is not None:
            self.mcap.add(self.sysid, m)
            return
        with self._lock:
            self._rows[m.topic].append((m.time_s, m.seq, m.fields))

    def _on_error(self, key: str, error: Exception) -> None:
        self.errors += 1

    def start(self) -> "Recorder":
        self.started = time.time()
        self._sub = telemetry.subscribe(self.sysid, self.endpoint, self._on_message, on_error=self._on_error,
                                        bundle=True)      # every topic in one zenoh sample per bundle (docs/telemetry.md)
        return self

    def stop(self) -> None:
        if self._sub is not None:
            self._sub.close()
            self._sub = None
        self.stopped = time.time()

    @property
    def reboots(self) -> list[dict]:
        """The vehicle's reboots heard: where on the recording's timeline each new boot starts [s], and the clock
        the vehicle had reached before it [s]."""
        return [{"at_s": at, "clock_before_s": before} for at, before in self.clock.reboots]

    @property
    def frames(self) -> int:
        if self.mcap is not None:
            return sum(self.mcap.frames.values())
        with self._lock:
            return sum(len(r) for r in self._rows.values())

    def arrays(self) -> dict[str, np.ndarray]:
        """The recording as the arrays of the format above (meta included)."""
        with self._lock:
            rows = {topic: list(r) for topic, r in self._rows.items()}
        out: dict[str, np.ndarray] = {}
        counts, lost = {}, {}
        for topic, r in sorted(rows.items()):
            out[f"{topic}.t"] = np.array([t for t, _, _ in r], dtype=float)
            seq = np.array([s for _, s, _ in r], dtype=np.int64)
            out[f"{topic}.seq"] = seq
            for name in r[0][2]:
                values = [f[name] for _, _, f in r]
                out[f"{topic}.{name}"] = np.array(values, dtype=str if name == "text" else float)
            counts[topic] = len(r)
            ordered = np.sort(seq)
            lost[topic] = int(np.sum(np.clip(np.diff(ordered) - 1, 0, None))) if len(seq) > 1 else 0
        meta = {"format": FORMAT, "version": VERSION, "sysid": self.sysid, "endpoint": self.endpoint,
                "wall_start": self.started, "wall_stop": self.stopped, "frames": counts, "lost": lost,
                "decode_errors": self.errors, "reboots": self.reboots}
        out["meta"] = np.array(json.dumps(meta))
        return out

    def save(self, path: str | Path) -> dict:
        """Write the .npz (whole, then renamed); returns the meta dict."""
        path = Path(path)
        arrays = self.arrays()
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
        return json.loads(str(arrays["meta"]))


def record(out: str | Path, duration: float | None = None, sysid: int | None = None,
           endpoint: str = telemetry.DEFAULT_ENDPOINT, tlog: str | Path | None = None, mavlink_url: str | None = None,
           stop: threading.Event | None = None, on_tick=None, beat: bool = True, timeout: float = 10.0,
           **link_options) -> dict:
    """Record until `duration` wall seconds have passed or `stop` is set; write `out` (MCAP, or .npz by its
    suffix) and the tlog.

    With a tlog the recorder holds a MAVLink link on mavlink_url (a port no other program listens on:
    client.PortInUse otherwise) and, unless beat=False, is a ground station that beats: the vehicle's GCS
    failsafe sees a GCS for as long as the recording runs. sysid: the vehicle's (None: the one heard on the
    link, else 1). link_options go to client.Vehicle (signing_key, target_component, heartbeat_hz).
    on_tick(frames_so_far, elapsed_s) is called about twice a second (for a progress line)."""
    if duration is not None and not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    out = Path(out)
    if not out.parent.is_dir():
        raise OSError(f"{out}: no folder {out.parent}")
    stop = stop or threading.Event()
    link = None
    if tlog is not None:
        link = Vehicle(mavlink_url, timeout=timeout, sysid=sysid, tlog=tlog, beat=beat, **link_options).connect()
        sysid = link.target_system
    sysid = 1 if sysid is None else sysid
    writer_mcap = None
    try:
        if out.suffix != ".npz":
            from gcs_tools.mcapfile.writer import McapWriter
            writer_mcap = McapWriter(out, {"sysid": sysid, "endpoint": endpoint})
        rec = Recorder(sysid, endpoint, mcap=writer_mcap)
    except BaseException:
        if link is not None:
            link.close()
        raise
    try:
        try:
            rec.start()
        except BaseException:
            if writer_mcap is not None:
                writer_mcap.discard()
            raise
        t0 = time.monotonic()
        while not stop.is_set():
            elapsed = time.monotonic() - t0
            if duration is not None and elapsed >= duration:
                break
            stop.wait(0.5 if duration is None else min(0.5, max(0.0, duration - elapsed)))
            if on_tick is not None:
                on_tick(rec.frames, time.monotonic() - t0)
    finally:
        rec.stop()
        if link is not None:
            link.close()
    if writer_mcap is not None:
        meta = writer_mcap.close()
        prefix = f"/rov/{sysid}/"      # the channels' counts by topic, as the .npz meta gives them
        for key in ("frames", "lost"):
            meta[key] = {name[len(prefix):]: n for name, n in meta[key].items() if name.startswith(prefix)}
        meta.update(decode_errors=rec.errors, wall_start=rec.started, wall_stop=rec.stopped, reboots=rec.reboots)
    else:
        meta = rec.save(out)
    meta["file"] = str(out)
    if link is not None:
        meta["tlog"], meta["tlog_messages"], meta["heartbeat"] = str(tlog), link.tlog_messages, beat
    return meta


class Recording:
    """A recording read back: rec[topic][field] arrays (field 't' and 'seq' included), rec.meta."""

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict):
        self.meta = meta
        self._topics: dict[str, dict[str, np.ndarray]] = defaultdict(dict)
        for key, value in arrays.items():
            topic, _, field = key.rpartition(".")
            self._topics[topic][field] = value

    @property
    def topics(self) -> list[str]:
        return sorted(self._topics)

    def __contains__(self, topic: str) -> bool:
        return topic in self._topics

    def __getitem__(self, topic: str) -> dict[str, np.ndarray]:
        if topic not in self._topics:
            raise KeyError(f"the recording has no {topic!r} topic (it has {', '.join(self.topics) or 'none'})")
        return self._topics[topic]


def load(path: str | Path) -> Recording:
    """Read a recording written by record() (MCAP or .npz); RecordingError for anything else."""
    from gcs_tools.mcapfile import reader
    if reader.is_mcap(path):
        return Recording(*reader.read_arrays(path))
    try:
        with open(path, "rb") as f:
            head = f.read(4)
    except OSError as e:
        raise RecordingError(f"{path}: cannot read: {e.strerror or e}") from None
    if head != b"PK\x03\x04":          # every .npz is a zip archive
        kind = "text" if head.isascii() and head.strip() else "not one"
        raise RecordingError(f"{path}: not a recording: rov-gcs record writes MCAP or .npz files (zip archives) "
                             f"and this one is {kind}; rov-gcs plot reads those and .tlog files")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise RecordingError(f"{path}: not a readable recording: {e}") from None
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, json.JSONDecodeError):
        raise RecordingError(f"{path}: no recording metadata (not written by rov-gcs record)") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise RecordingError(f"{path}: format {meta.get('format')!r} version {meta.get('version')!r}, "
                             f"this reader reads {FORMAT!r} version {VERSION}")
    return Recording(arrays, meta)
