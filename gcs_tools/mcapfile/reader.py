"""Our MCAP recordings read back as a gcs_tools.record.Recording (rec[topic][field], rec.meta), with the
`mcap` library and the protobuf schemas stored in the file: what `rov-gcs plot` needs from either format.

Only the /rov/<sysid>/<topic> channels of one vehicle are read (the first sysid unless told); the Foxglove
channels (/tf, poses, logs) repeat what they hold for viewers.
"""
from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from gcs_tools import telemetry
from gcs_tools.mcapfile.writer import FORMAT, PACKAGE, VERSION

MAGIC = b"\x89MCAP0\r\n"


def is_mcap(path: str | Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(MAGIC)) == MAGIC
    except OSError:
        return False


def _meta(reader) -> dict:
    for record in reader.iter_metadata():
        if record.name == "rov-gcs recording":
            return json.loads(record.metadata["json"])
    return {}


def read_arrays(path: str | Path, sysid: int | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """The recording's arrays in record.py's layout ('<topic>.t', '<topic>.seq', '<topic>.<field>') and meta."""
    from gcs_tools.record import RecordingError          # record imports this module lazily: no cycle
    rows: dict[str, list] = defaultdict(list)
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            meta = _meta(reader)
            for schema, channel, _, decoded in reader.iter_decoded_messages():
                if schema is None or not schema.name.startswith(PACKAGE + "."):
                    continue
                _, _, sid, topic = channel.topic.split("/", 3)          # /rov/<sysid>/<topic>
                if sysid is None:
                    sysid = int(sid)
                if int(sid) == sysid and topic in telemetry.SCHEMAS:
                    rows[topic].append(decoded)
    except (McapError, OSError, ValueError, KeyError) as e:
        raise RecordingError(f"{path}: not a readable MCAP recording: {e}") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise RecordingError(f"{path}: format {meta.get('format')!r} version {meta.get('version')!r}, "
                             f"this reader reads {FORMAT!r} version {VERSION}")
    arrays: dict[str, np.ndarray] = {}
    for topic, messages in rows.items():
        arrays[f"{topic}.t"] = np.array([m.time_s for m in messages], dtype=float)
        arrays[f"{topic}.seq"] = np.array([m.seq for m in messages], dtype=np.int64)
        _, layout = telemetry.SCHEMAS[topic]
        for name, how in layout:
            arrays[f"{topic}.{name}"] = np.array([list(getattr(m, name)) if how.isdigit() or how == "N"
                                                  else getattr(m, name) for m in messages], dtype=float)
        if topic in telemetry.TEXT_TOPICS:
            arrays[f"{topic}.text"] = np.array([m.text for m in messages], dtype=str)
    meta["sysid"] = sysid
    return arrays, meta
