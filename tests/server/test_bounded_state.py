"""Bounded state (issue 17, item 3): capped events, bounded frames, event replay at a cost that
does not grow with the number of past events."""

from __future__ import annotations

import json
import math

import pytest
from fastapi.testclient import TestClient

from core.condition import AircraftCondition
from core.scenario import RECENT_EVENTS, ConditionTrack, condition_at, validate_event, validate_scenario
from server.api_models import MAX_SCENARIO_EVENTS
from server.app import ServerConfig, create_app
from server.runtime import RuntimeConfig
from tests.server.test_server_api import LIVENESS_S, RATE_FRAMES, running_server, stamped_rate_hz

FRAME_BYTES = 4096


def test_condition_track_ramps_from_where_the_field_is_and_keeps_one_ramp_per_field():
    track = ConditionTrack()
    track.apply(validate_event({"kind": "aero_scale", "lift": 0.8, "drag": 1.2, "ramp_s": 10.0}), 20.0)
    assert track.at(25.0).lift_scale == pytest.approx(0.9) and track.at(25.0).drag_scale == pytest.approx(1.1)
    # a newer ramp on the same field takes over from 0.9 (its value at 25 s)
    track.apply(validate_event({"kind": "aero_scale", "lift": 1.0, "drag": 1.0, "ramp_s": 4.0}), 25.0)
    assert track.at(27.0).lift_scale == pytest.approx(0.95) and track.at(27.0).drag_scale == pytest.approx(1.05)
    track.apply(validate_event({"kind": "alpha_max", "alpha_max_deg": 8.0}), 27.0)
    assert track.at(27.0).alpha_max_rad == pytest.approx(math.radians(8.0))
    settled = track.at(29.0)
    assert settled == AircraftCondition(lift_scale=1.0, drag_scale=1.0, alpha_max_rad=math.radians(8.0))
    assert track.at(40.0) is settled  # no ramp running: the same object (callers cache on it)


def test_condition_at_of_the_icing_scenario_is_unchanged():
    sc = validate_scenario(
        {
            "name": "ice",
            "events": [
                {"at_s": 20.0, "kind": "aero_scale", "lift": 0.8, "drag": 1.2, "ramp_s": 10.0},
                {"at_s": 45.0, "kind": "alpha_max", "alpha_max_deg": 8.0},
            ],
        }
    )
    assert condition_at(sc, 10.0) == AircraftCondition()
    mid = condition_at(sc, 25.0)
    assert (mid.lift_scale, mid.drag_scale) == pytest.approx((0.9, 1.1))
    assert condition_at(sc) == AircraftCondition(lift_scale=0.8, drag_scale=1.2, alpha_max_rad=math.radians(8.0))


def test_simulator_keeps_a_bounded_event_history_and_one_ramp_per_field():
    from core.rcam.truth.simulator import Simulator

    events = [{"kind": "aero_scale", "lift": 0.8 + 1e-4 * i, "ramp_s": 600.0, "at_s": 0.01 * i} for i in range(1800)]
    sim = Simulator(validate_scenario({"name": "many", "events": events}), seed=0)
    sim.run_until(20.0)
    assert sim.events_count == 1800 and len(sim.events_applied) == RECENT_EVENTS
    assert sim.events_applied[-1].lift == pytest.approx(0.8 + 1e-4 * 1799)
    assert len(sim._track._ramps) == 2  # lift and drag, not 1800 ramps replayed per step


@pytest.fixture
def client(tmp_path):
    cfg = ServerConfig(
        runtime=RuntimeConfig(
            mode="oracle",
            exact_solve=False,
            build_database=False,
            value_db_path=str(tmp_path / "none.npz"),
            max_injections=3,
        )
    )
    with TestClient(create_app(cfg), base_url="http://127.0.0.1:8000") as c:
        yield c


def test_injections_per_run_are_capped_with_409_until_reset(client):
    for _ in range(3):
        assert client.post("/api/inject", json={"kind": "pilot", "gamma_deg": 1.0}).status_code == 200
    r = client.post("/api/inject", json={"kind": "pilot", "gamma_deg": 1.0})
    assert r.status_code == 409
    body = r.json()
    assert (
        body["schema"] == "sfe/error/v1"
        and body["detail"][0]["allowed"] == "at most 3 injections per run of a scenario"
    )
    assert client.post("/api/reset").status_code == 200
    assert client.post("/api/inject", json={"kind": "pilot", "gamma_deg": 1.0}).status_code == 200


def test_scenario_event_cap_is_a_422_naming_the_limit(client):
    events = [{"kind": "pilot", "at_s": i} for i in range(MAX_SCENARIO_EVENTS + 1)]
    r = client.post("/api/scenario", json={"scenario": {"name": "big", "events": events}})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail[0]["field"] == "scenario" and f"at most {MAX_SCENARIO_EVENTS} events" in detail[0]["message"]
    r = client.post("/api/scenario", json={"scenario": {"name": "big", "events": events[:-1]}})
    assert r.status_code == 200


@pytest.mark.slow
def test_1800_ramping_events_and_1000_injections_keep_frames_small_and_the_rate(tmp_path):
    """The issue's 63 KB request (1 800 ramps of 600 s) and 1 000 injections: frames stay under
    4 KB and the stream at >= 20 Hz (they grew to 145 KB and fell to ~4 Hz)."""
    with running_server(
        "--mode", "oracle", "--no-exact", env={"SFE_DB": str(tmp_path / "none.npz")}, wait_ok=False
    ) as s:
        body = json.dumps(
            {"scenario": {"name": "ramps", "events": [{"kind": "aero_scale", "ramp_s": 600}] * 1800}},
            separators=(",", ":"),
        )
        assert 60_000 < len(body) < 64 * 1024
        r = s.http.post("/api/scenario", content=body, headers={"content-type": "application/json", **s.auth()})
        assert r.status_code == 200
        for i in range(1000):
            assert s.post("/api/inject", {"kind": "pilot", "gamma_deg": (i % 5) * 0.5}).status_code == 200
        with s.stream() as ws:
            texts = [ws.recv(timeout=LIVENESS_S) for _ in range(RATE_FRAMES)]
        frames = [json.loads(text) for text in texts]
        frame, sizes = frames[-1], [len(text.encode()) for text in texts]
        assert frame["scenario"]["events_count"] == 2800 and len(frame["scenario"]["events_applied"]) == RECENT_EVENTS
        assert max(sizes) < FRAME_BYTES, max(sizes)
        assert stamped_rate_hz(frames) >= 20.0, stamped_rate_hz(frames)
        assert len(s.http.get("/api/limits").content) < FRAME_BYTES
