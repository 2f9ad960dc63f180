"""Rows collected per Rerun entity and sent as columns (rr.send_columns) on a `sim_time` timeline.

Why: one rr.log call costs tens of microseconds and a vehicle at --speedup 10 sends ~9,000 frames per wall
second; a column of a few hundred rows costs about as much as one row. Rows wait at most `flush_s` wall
seconds (the viewer is at most that late). Thread-safe: each vehicle's subscription adds from its own thread.
"""
from __future__ import annotations

import threading
from collections import defaultdict

import numpy as np
import rerun as rr

TIMELINE = "sim_time"


class Columns:
    """Rows per (entity, archetype) buffered until flush(); `rows_sent` counts them."""

    def __init__(self, recording: rr.RecordingStream):
        self.recording = recording
        self._rows: dict[tuple[str, str], list] = defaultdict(list)
        self._lock = threading.Lock()
        self.rows_sent = 0

    def scalars(self, entity: str, t: float, values) -> None:
        """One row of k scalars (k series under one entity; nan leaves a gap)."""
        with self._lock:
            self._rows[(entity, "scalars")].append((t, np.asarray(values, dtype=float)))

    def transform(self, entity: str, t: float, translation, quaternion_xyzw) -> None:
        """One pose: translation [m] and rotation (quaternion x, y, z, w) of entity in its parent."""
        with self._lock:
            self._rows[(entity, "transform")].append((t, np.concatenate([translation, quaternion_xyzw])))

    def flush(self) -> None:
        with self._lock:
            rows, self._rows = self._rows, defaultdict(list)
        for (entity, kind), items in rows.items():
            t = np.array([r[0] for r in items])
            data = np.stack([r[1] for r in items])
            index = [rr.TimeColumn(TIMELINE, duration=t)]
            if kind == "scalars":
                columns = rr.Scalars.columns(scalars=data)
            else:
                columns = rr.Transform3D.columns(translation=data[:, :3], quaternion=data[:, 3:])
            rr.send_columns(entity, indexes=index, columns=columns, recording=self.recording)
            self.rows_sent += len(items)
