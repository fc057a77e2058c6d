"""Stable status (issue 16): over a minute of healthy nominal flight at the server's defaults
(identified mode, exact re-solves; no database, so every envelope is an exact solve) the PFD shows
ok in >= 99 % of frames. Before the status hysteresis (core/estimator/status.py) ENV DEGRADED
flickered: 57 changes in 344 s, mostly "envelope lags the estimate by 1.0-1.7 s (limit 1 s)"."""

from __future__ import annotations

import json
import time
from collections import Counter

import pytest
from test_server_api import running_server

WINDOW_S = 60.0


@pytest.mark.slow
def test_nominal_flight_ok_in_99_percent_of_frames(tmp_path):
    with running_server(env={"SFE_DB": str(tmp_path / "none.npz")}) as s:  # waits for the first ok
        statuses: Counter = Counter()
        reasons: Counter = Counter()
        with s.stream() as ws:
            t0 = time.monotonic()
            while time.monotonic() - t0 < WINDOW_S:
                frame = json.loads(ws.recv(timeout=5.0))
                statuses[frame["status"]] += 1
                reasons.update(frame["status_reasons"])
        health = s.http.get("/api/health").json()
    frames = sum(statuses.values())
    print(
        f"{frames} frames in {WINDOW_S:g} s: {dict(statuses)}; {health['status_changes']} status changes; "
        f"reasons {reasons.most_common(3)}"
    )
    assert frames >= 20 * WINDOW_S  # the stream kept >= 20 Hz
    assert statuses["ok"] >= 0.99 * frames, (statuses, reasons.most_common(5))
    assert health["status_changes"] <= 2, health
