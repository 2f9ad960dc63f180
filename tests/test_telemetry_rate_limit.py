"""The telemetry rate limit (autopilot/telemetry/rate_limit.py): its compiled twin for a block of topics,
advance_all, held equal to held and advanced applied topic by topic, on schedules that are due, held back, reset by
time going backwards, and restarted after a gap."""
from __future__ import annotations

import math

import numpy as np

from autopilot.telemetry.rate_limit import advance_all, advanced, held


def _readable(t, period, next_due, last_t, seq):
    """advance_all's meaning, topic by topic: (sent?, next_due, last_t, seq, the sequence numbers sent)."""
    if any(held(p, lt, nd, t) for p, lt, nd in zip(period, last_t, next_due)):
        return False, list(next_due), list(last_t), list(seq), None
    return (True, [advanced(p, lt, nd, t) for p, lt, nd in zip(period, last_t, next_due)], [t] * len(period),
            [(s + 1) & 0xFFFFFFFF for s in seq], list(seq))


def test_advance_all_is_held_and_advanced_topic_by_topic():
    rng = np.random.default_rng(12)
    period = np.array([0.02, 0.02, 0.0, 0.1, 0.02, 1 / 30])
    next_due = np.full(period.size, -math.inf)
    last_t = np.full(period.size, -math.inf)
    seq = np.array([0, 5, 2**32 - 1, 7, 0, 100], np.int64)
    t, sent, kept = 0.0, 0, 0
    for step in range(3000):
        if step % 500 == 499:
            t -= 3.0                                   # a reset: time goes backwards
        elif step % 700 == 0:
            t += 2.5                                   # a gap
        else:
            t += float(rng.choice([0.02, 0.01, 0.0199999, 0.0005, 0.1]))
        want = _readable(t, period.tolist(), next_due.tolist(), last_t.tolist(), seq.tolist())
        out = np.full(period.size, -1, np.int64)
        got = advance_all(t, period, next_due, last_t, seq, out)
        assert (got, next_due.tolist(), last_t.tolist(), seq.tolist()) == want[:4], step
        if got:
            assert out.tolist() == want[4]
            sent += 1
        else:
            assert (out == -1).all()                   # nothing written when a topic is held back
            kept += 1
    assert sent > 500 and kept > 500                  # both branches were taken, many times
