"""Zenoh internal telemetry: the vehicle publishes its insides under rov/<sysid>/... (docs/telemetry.md).

topics.py is the table of topics and fields, encoding.py the wire format, publisher.py the session and
session_config.py its zenoh configuration.
"""
from .encoding import VERSION, Frame, TelemetryFormatError, VersionMismatchError, decode
from .publisher import TelemetryPublisher
from .session_config import DEFAULT_LISTEN, TelemetryError, build_config
from .topics import TOPICS, Topic, key, topic

__all__ = ["VERSION", "Frame", "TelemetryFormatError", "VersionMismatchError", "decode", "DEFAULT_LISTEN",
           "TelemetryError", "TelemetryPublisher", "build_config", "TOPICS", "Topic", "key", "topic"]
