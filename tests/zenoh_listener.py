"""A separate-process telemetry subscriber for tests/test_zenoh_telemetry.py; prints one JSON line per frame.

It decodes twice, independently of the vehicle's code: with a raw decoder written from the frame layout
of docs/telemetry.md (struct + numpy only), and with gcs_tools.telemetry.decode (the named fields).
Prints "READY" once subscribed, then {"key", "version", "schema_id", "time_s", "seq", "values", "text",
"fields"} per frame (or {"key", "error"} when a frame is refused), and exits after --count frames or
--timeout seconds, always closing its zenoh session.

    python tests/zenoh_listener.py --connect tcp/127.0.0.1:7447 --key 'rov/1/**' --count 10
"""
from __future__ import annotations

import argparse
import json
import struct
import sys
import threading

import numpy as np
import zenoh

from gcs_tools.telemetry import TelemetryDecodeError, decode


def decode_raw(payload: bytes) -> dict:
    """The frame layout of docs/telemetry.md, and nothing else."""
    magic, version, flags, schema_id, time_s, seq, n = struct.unpack_from("<4sBBHdII", payload)
    if magic != b"ROVT":
        raise ValueError(f"bad magic {magic!r}")
    if version != 1:
        raise ValueError(f"telemetry version {version}, this decoder reads version 1")
    values = np.frombuffer(payload, "<f8", n, 24)
    text = payload[24 + 8 * n:].decode("utf-8") if flags & 1 else ""
    return {"version": version, "schema_id": schema_id, "time_s": time_s, "seq": seq,
            "values": values.tolist(), "text": text}


def _jsonable(v):
    return v.tolist() if isinstance(v, np.ndarray) else v


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="the vehicle's zenoh endpoint")
    ap.add_argument("--key", required=True, help="key expression to subscribe to, e.g. rov/1/**")
    ap.add_argument("--count", type=int, required=True, help="exit after this many frames")
    ap.add_argument("--timeout", type=float, default=20.0, help="exit after this many seconds regardless")
    args = ap.parse_args()

    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("connect/endpoints", json.dumps([args.connect]))
    lines: list[str] = []
    done = threading.Event()
    lock = threading.Lock()

    def on_sample(sample) -> None:
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        try:
            record = {"key": key, **decode_raw(payload)}
            record["fields"] = {k: _jsonable(v) for k, v in decode(key, payload).fields.items()}
        except (ValueError, TelemetryDecodeError) as e:
            record = {"key": key, "error": str(e)}
        with lock:
            lines.append(json.dumps(record))
            if len(lines) >= args.count:
                done.set()

    session = zenoh.open(config)
    try:
        subscriber = session.declare_subscriber(args.key, on_sample)
        print("READY", flush=True)
        done.wait(args.timeout)
        subscriber.undeclare()
    finally:
        session.close()
    with lock:
        for line in lines:
            print(line)
    return 0 if done.is_set() else 3


if __name__ == "__main__":
    sys.exit(main())
