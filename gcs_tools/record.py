"""Record a vehicle's Zenoh telemetry (and optionally its MAVLink stream as a .tlog) to files.

The default format is MCAP (any name not ending in .npz): written as it arrives with Foxglove's schemas and
one protobuf channel per topic, on simulated time (gcs_tools/mcapfile/writer.py, docs/view.md).

The `.npz` format (numpy's zip of arrays, version 1, kept for numpy users; held in memory until the end). For every topic that sent at least one frame
(topic = key suffix of docs/telemetry.md, e.g. `estimate`, `sensors/imu`, `control/z`):

    "<topic>.t"        (n,)    float64   the frame's time [s, vehicle clock]
    "<topic>.seq"      (n,)    int64     the frame's sequence number (gaps = lost frames)
    "<topic>.<field>"  (n,) or (n, k)    the field's values as float64 (ints and bools too), in the
                                          units, frames and order of docs/telemetry.md
    "events.text"      (n,)    str       the events topic's text
    "meta"             ()      str       JSON: format, version, sysid, endpoint, wall start/stop,
                                          frames per topic, lost frames per topic, decode errors

Frames of each topic are stored in the order they arrived. `load(path)` reads a recording back as a
`Recording` (`rec["control/z"]["setpoint"]`, `rec.topics`, `rec.meta`), from either format. The .tlog is pymavlink's: each
received MAVLink frame prefixed by its 8-byte big-endian arrival time in microseconds (mavlogdump reads it).
"""
from __future__ import annotations

import json
import os
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

os.environ.setdefault("MAVLINK20", "1")      # before pymavlink loads its dialect (as gcs_tools.client)
from pymavlink import mavutil  # noqa: E402

from gcs_tools import telemetry  # noqa: E402
from gcs_tools.client import write_tlog_frame  # noqa: E402

FORMAT, VERSION = "rov-gcs recording", 1
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class RecordingError(ValueError):
    """A file that is not a recording this module can read."""


class Recorder:
    """Collects decoded telemetry of one vehicle (sysid) from a zenoh endpoint until stop(): in memory, or
    straight into an MCAP writer (gcs_tools.mcapfile.writer.McapWriter) when one is given."""

    def __init__(self, sysid: int = 1, endpoint: str = DEFAULT_ENDPOINT, mcap=None):
        self.sysid, self.endpoint, self.mcap = sysid, endpoint, mcap
        self._rows: dict[str, list] = defaultdict(list)
        self._lock = threading.Lock()
        self._sub = None
        self.errors = 0
        self.started = self.stopped = None

    def _on_message(self, m: telemetry.Message) -> None:
        if self.mcap is not None:
            self.mcap.add(self.sysid, m)
            return
        with self._lock:
            self._rows[m.topic].append((m.time_s, m.seq, m.fields))

    def _on_error(self, key: str, error: Exception) -> None:
        self.errors += 1

    def start(self) -> "Recorder":
        self.started = time.time()
        self._sub = telemetry.subscribe(self.sysid, self.endpoint, self._on_message, on_error=self._on_error)
        return self

    def stop(self) -> None:
        if self._sub is not None:
            self._sub.close()
            self._sub = None
        self.stopped = time.time()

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
                "decode_errors": self.errors}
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


class TlogWriter:
    """Listens passively on a MAVLink URL and logs every frame it hears to a .tlog.

    Passive: it sends nothing, so the vehicle must send to it (a `--mavlink udpout:` link of its own)."""

    def __init__(self, url: str, path: str | Path):
        self.path = Path(path)
        self._file = open(self.path, "wb")
        try:
            self._conn = mavutil.mavlink_connection(url, source_system=255, source_component=191)
        except Exception as e:   # pymavlink raises many kinds for a bad URL or a busy port
            self._file.close()
            raise OSError(f"cannot open {url} for the tlog: {e}") from None
        self.messages = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="tlog", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.2)
                if msg is not None and msg.get_type() != "BAD_DATA":
                    write_tlog_frame(self._file, msg)
                    self.messages += 1
            except OSError:
                time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._file.close()
        self._conn.close()


def record(out: str | Path, duration: float | None = None, sysid: int = 1, endpoint: str = DEFAULT_ENDPOINT,
           tlog: str | Path | None = None, mavlink_url: str | None = None, stop: threading.Event | None = None,
           on_tick=None) -> dict:
    """Record until `duration` wall seconds have passed or `stop` is set; write `out` (MCAP, or .npz by its
    suffix) and the tlog.

    on_tick(frames_so_far, elapsed_s) is called about twice a second (for a progress line)."""
    if duration is not None and not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    out = Path(out)
    if not out.parent.is_dir():
        raise OSError(f"{out}: no folder {out.parent}")
    stop = stop or threading.Event()
    writer_mcap = None
    if out.suffix != ".npz":
        from gcs_tools.mcapfile.writer import McapWriter
        writer_mcap = McapWriter(out, {"sysid": sysid, "endpoint": endpoint})
    rec = Recorder(sysid, endpoint, mcap=writer_mcap)
    writer = TlogWriter(mavlink_url, tlog) if tlog is not None else None
    try:
        rec.start()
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
        if writer is not None:
            writer.close()
    if writer_mcap is not None:
        meta = writer_mcap.close()
        prefix = f"/rov/{sysid}/"      # the channels' counts by topic, as the .npz meta gives them
        for key in ("frames", "lost"):
            meta[key] = {name[len(prefix):]: n for name, n in meta[key].items() if name.startswith(prefix)}
        meta.update(decode_errors=rec.errors, wall_start=rec.started, wall_stop=rec.stopped)
    else:
        meta = rec.save(out)
    meta["file"] = str(out)
    if writer is not None:
        meta["tlog"], meta["tlog_messages"] = str(writer.path), writer.messages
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
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError) as e:
        raise RecordingError(f"{path}: not a readable recording: {e}") from None
    try:
        meta = json.loads(str(arrays.pop("meta")))
    except (KeyError, json.JSONDecodeError):
        raise RecordingError(f"{path}: no recording metadata (not written by rov-gcs record)") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise RecordingError(f"{path}: format {meta.get('format')!r} version {meta.get('version')!r}, "
                             f"this reader reads {FORMAT!r} version {VERSION}")
    return Recording(arrays, meta)
