"""The Zenoh configuration of the vehicle's telemetry session, and the error it raises when it cannot open one.

Embedded default (issue 5): peer mode, multicast scouting off, listening on tcp/127.0.0.1:7447, so tools
connect there and nothing else is needed. `--zenoh-listen`, `--zenoh-connect` and `--zenoh-config FILE`
(standard zenoh JSON5) map onto `listen`, `connect` and `config_file` of build_config.
"""
from __future__ import annotations

import json
from pathlib import Path

import zenoh

DEFAULT_LISTEN = ("tcp/127.0.0.1:7447",)


class TelemetryError(OSError):
    """The telemetry session could not be set up (bad config file, endpoint in use): an OSError, like
    the socket error underneath, so a launcher's start-up error handling covers it."""


def _endpoints(name: str, value) -> list[str]:
    items = [value] if isinstance(value, str) else list(value)
    if not all(isinstance(e, str) and "/" in e for e in items):
        raise ValueError(f"{name} must be zenoh endpoints like 'tcp/127.0.0.1:7447', got {value!r}")
    return items


def _get(config: zenoh.Config, path: str):
    """A config value as a Python object (zenoh returns JSON text; None when unset)."""
    return json.loads(config.get_json(path))


def build_config(listen=DEFAULT_LISTEN, connect=(), config_file: str | Path | None = None) -> zenoh.Config:
    """The session's zenoh.Config: the file (if any) as the base, the embedded defaults where it is silent.

    Without a file: peer mode, multicast scouting off, listen on `listen`, connect to `connect`.
    With a file: its own mode, scouting and endpoints are kept; what it leaves unset gets the defaults
    above, and listen/connect arguments other than the defaults override it (command line over file).
    """
    listen, connect = _endpoints("listen", listen), _endpoints("connect", connect)
    if config_file is None:
        config = zenoh.Config()
        pristine = True
    else:
        try:
            config = zenoh.Config.from_file(str(config_file))
        except Exception as e:  # zenoh raises its own ZError with the parser's message
            raise TelemetryError(f"zenoh config {config_file}: {e}") from None
        pristine = False
    default_listen = _get(zenoh.Config(), "listen/endpoints")
    if pristine or _get(config, "mode") is None:
        config.insert_json5("mode", '"peer"')
    if pristine or _get(config, "scouting/multicast/enabled") is None:
        config.insert_json5("scouting/multicast/enabled", "false")
    if pristine or tuple(listen) != DEFAULT_LISTEN or _get(config, "listen/endpoints") == default_listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if pristine or connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    return config
