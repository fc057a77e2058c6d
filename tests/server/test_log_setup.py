"""`sfe serve`'s logging (issue 16): each warning at most once per minute, with a count of those
held back; info lines always pass."""

from __future__ import annotations

import logging

from server.log_setup import OncePerMinute


def record(msg: str, level: int = logging.WARNING, *args) -> logging.LogRecord:
    return logging.LogRecord("sfe.runtime", level, __file__, 1, msg, args, None)


def test_warning_once_per_minute_then_with_the_count():
    clock = [0.0]
    f = OncePerMinute(60.0, clock=lambda: clock[0])
    template = "simulator %.2f s behind wall time; re-anchoring"
    passed = []
    for t in range(0, 130, 5):  # 26 warnings, one every 5 s
        clock[0] = float(t)
        r = record(template, logging.WARNING, 0.3)
        if f.filter(r):
            passed.append((t, r.getMessage()))
    assert [t for t, _ in passed] == [0, 60, 120]
    assert passed[0][1] == "simulator 0.30 s behind wall time; re-anchoring"
    assert passed[1][1].endswith("(and 11 more like it in the last 60 s)")
    other = record("another warning")
    assert f.filter(other)  # another template has its own minute
    assert all(f.filter(record("frame %d", logging.INFO, k)) for k in range(5))
