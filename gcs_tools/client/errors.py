"""What stops a ground-station action: one exception family, each kind with the exit code rov-gcs returns."""
from __future__ import annotations


class GcsError(Exception):
    """Anything that stops a ground-station action; str() is a one-line reason."""
    exit_code = 1


class NoVehicle(GcsError):
    exit_code = 3


class Refused(GcsError):
    exit_code = 1


class TimedOut(GcsError):
    exit_code = 4


class BadInput(GcsError):
    exit_code = 2


class PortInUse(NoVehicle):
    """A udpin port another program already listens on: the kernel would split the vehicle's datagrams
    between the two listeners, so each would see only part of the stream."""
