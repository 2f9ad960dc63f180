"""Where a running `rov-gcs session` says which link it holds, so that every other connection to that link
goes through it (gcs_tools/session.py is the session itself).

A session holds one link (e.g. udpin:127.0.0.1:14550, where the vehicle sends) and serves it to the ground
programs of this user on a loopback UDP port, as MAVProxy's `--out` does. It announces itself in a small
JSON file, one per link, in the user's runtime directory ($XDG_RUNTIME_DIR/rov-gcs, else
/tmp/rov-gcs-UID): {"pid", "url", "serve"}. A file whose process is gone is stale and removed.
"""
from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path


def directory() -> Path:
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    return Path(runtime) / "rov-gcs" if runtime else Path(tempfile.gettempdir()) / f"rov-gcs-{os.getuid()}"


def path(url: str) -> Path:
    """The announcement file of a session holding `url`."""
    return directory() / ("session-" + re.sub(r"[^A-Za-z0-9.]+", "_", url.strip().lower()) + ".json")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def find(url: str) -> dict | None:
    """The live session holding `url` ({"pid", "url", "serve"}; serve is a pymavlink URL), or None.
    A stale or unreadable file is removed."""
    p = path(url)
    try:
        info = json.loads(p.read_text())
        pid, serve = int(info["pid"]), str(info["serve"])
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        p.unlink(missing_ok=True)
        return None
    if pid == os.getpid():
        return None                       # the session itself
    if not _alive(pid):
        p.unlink(missing_ok=True)
        return None
    return {"pid": pid, "url": info.get("url", url), "serve": serve}


def announce(url: str, serve: str) -> Path:
    """Write this process's announcement for `url` atomically (write, fsync, rename); returns its path."""
    d = directory()
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    p = path(url)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".session-")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump({"pid": os.getpid(), "url": url, "serve": serve}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def withdraw(url: str) -> None:
    """Remove this process's announcement for `url` (another process's is left alone)."""
    p = path(url)
    try:
        if int(json.loads(p.read_text())["pid"]) == os.getpid():
            p.unlink()
    except (OSError, ValueError, KeyError, TypeError):
        pass
