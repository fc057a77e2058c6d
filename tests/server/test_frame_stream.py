"""Every frame `sfe serve` publishes, on the stream and on `GET /api/limits`, validates against the
frame model (core/estimator/frame.py, docs/limits.schema.json) and comes back unchanged from it."""

from __future__ import annotations

import json

from core.estimator.frame import LimitsFrame
from tests.server.test_server_api import running_server


def test_every_frame_the_server_publishes_validates(tmp_path):
    """Through an exact envelope (status ok), an injected thrust limit (failed) and a reset: the
    model carries every field the server writes, and nothing it does not allow."""
    texts: list[str] = []
    with running_server(wait_ok=False, env={"SFE_DB": str(tmp_path / "none.npz")}) as s, s.stream() as ws:

        def until(predicate, timeout_s: float) -> None:
            while True:
                texts.append(ws.recv(timeout=timeout_s))
                if predicate(json.loads(texts[-1])):
                    return

        until(lambda f: f["status"] == "ok" and f["envelope_source"] == "exact", 240.0)
        assert s.post("/api/inject", {"kind": "thrust_limit", "max_fraction": 0.05}).status_code == 200
        until(lambda f: f["status"] == "failed", 5.0)
        assert s.post("/api/reset").status_code == 200
        until(lambda f: f["status"] == "ok", 60.0)
        texts.append(s.http.get("/api/limits").text)
    statuses = set()
    for text in texts:
        wire = json.loads(text)
        frame = LimitsFrame.model_validate_json(text)
        assert frame.to_wire() == wire
        assert frame.seq is not None and frame.wall_time_s is not None and frame.envelope_solve_s is None
        statuses.add(frame.status)
    assert {"ok", "failed"} <= statuses
    seqs = [json.loads(t)["seq"] for t in texts[:-1]]
    assert seqs == sorted(seqs)
