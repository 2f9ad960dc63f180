"""The telemetry topics' rate limit on simulated time, stated once (docs/telemetry.md), and its compiled twin for the
topics of a block published together (TelemetryPublisher.publish_block).

A topic of rate_hz sends at most one frame per period = 1 / rate_hz of simulated time (period 0: every frame). A frame
at time t [s] is held back while last_t <= t < next_due - RATE_SLACK * period: before the topic's next due time, and
not earlier than its last frame (time going backwards is a reset of the simulation, which sends at once). A frame sent
at t moves the schedule on: next_due + period while t is before that, which keeps the average rate when frames come
faster than it, else t + period (after a gap or a reset).
tests/test_telemetry_rate_limit.py holds advance_all equal to held and advanced applied topic by topic.
"""
from __future__ import annotations

from compiled import njit

RATE_SLACK = 1e-3  # fraction of a period: samples due "at" the period boundary are not lost to rounding


def held(period: float, last_t: float, next_due: float, t: float) -> bool:
    """Whether the rate limit holds back a frame at simulated time t [s]."""
    return bool(period) and last_t <= t < next_due - RATE_SLACK * period


def advanced(period: float, last_t: float, next_due: float, t: float) -> float:
    """The next due time [s] after a frame sent at t (last_t becomes t)."""
    due = next_due + period
    return due if last_t <= t < due else t + period


@njit(cache=True)
def advance_all(t, period, next_due, last_t, seq, seq_out) -> bool:
    """For the topics of a block at simulated time t [s] (period, next_due, last_t: float64 arrays, one per topic;
    seq: int64, their next sequence numbers): if none is held back, move every schedule on (advanced), write each
    topic's sequence number into seq_out (int64), count it in seq (uint32, wrapping) and return True; else change
    nothing and return False."""
    n = period.size
    for k in range(n):
        p = period[k]
        if p != 0.0 and last_t[k] <= t < next_due[k] - RATE_SLACK * p:
            return False
    for k in range(n):
        due = next_due[k] + period[k]
        next_due[k] = due if last_t[k] <= t < due else t + period[k]
        last_t[k] = t
        seq_out[k] = seq[k]
        seq[k] = (seq[k] + 1) & 0xFFFFFFFF
    return True
