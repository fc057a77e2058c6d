"""Stable status (issue 16): over 30 s of healthy nominal flight (750 frames: at most 7 not ok) at the server's defaults
(identified mode, exact re-solves; no database, so every envelope is an exact solve) the PFD shows
ok in >= 99 % of frames. Before the status hysteresis (core/estimator/status.py) ENV DEGRADED
flickered: 57 changes in 344 s, mostly "envelope lags the estimate by 1.0-1.7 s (limit 1 s)"."""

from __future__ import annotations

import json
from collections import Counter

import pytest
from test_server_api import LIVENESS_S, running_server, stamped_rate_hz

WINDOW_S = 30.0  # the suite's 15-minute budget; bench/soak.py flies 10 minutes


@pytest.mark.slow
def test_nominal_flight_ok_in_99_percent_of_frames(tmp_path):
    with running_server(env={"SFE_DB": str(tmp_path / "none.npz")}) as s:  # waits for the first ok
        statuses: Counter = Counter()
        reasons: Counter = Counter()
        with s.stream() as ws:
            window = [json.loads(ws.recv(timeout=LIVENESS_S))]
            # WINDOW_S of the server's publish stamps, not of this client's clock
            while window[-1]["wall_time_s"] - window[0]["wall_time_s"] < WINDOW_S:
                window.append(json.loads(ws.recv(timeout=LIVENESS_S)))
        health = s.http.get("/api/health").json()
    for frame in window:
        statuses[frame["status"]] += 1
        reasons.update(frame["status_reasons"])
    frames, rate = len(window), stamped_rate_hz(window)
    print(
        f"{frames} frames in {WINDOW_S:g} s ({rate:.1f} Hz on the server's stamps): {dict(statuses)}; "
        f"{health['status_changes']} status changes; reasons {reasons.most_common(3)}"
    )
    assert rate >= 20.0  # the stream kept >= 20 Hz
    assert statuses["ok"] >= 0.99 * frames, (statuses, reasons.most_common(5))
    assert health["status_changes"] <= 2, health
