"""Display server (issue 5) against a real `sfe serve` in a subprocess on a free loopback port,
driven by httpx and `websockets` clients: the `limits` stream, icing injection moving the
speed-tape limits and the bank limit within 1 s in oracle mode, bad input, clients
that misbehave, and scenario restarts that keep every connection."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from core.atmosphere import tas_to_ias_kt
from core.condition import AircraftCondition
from core.estimator.estimate import estimate_model, oracle_estimate
from core.rcam.bank import max_bank_angle
from core.rcam.parameters import load_rcam
from core.rcam.trim import trim_envelope
from core.rcam.truth.simulator import scenario_trimmed_lift
from core.scenario import validate_scenario

REPO = Path(__file__).resolve().parents[2]
START_S = 60.0  # start-up, first envelope included (worker spawn and JIT warm-up)
LIVENESS_S = 10.0  # a frame that never comes fails here; how fast it comes is judged on the stream's t_s
RATE_FRAMES = 100  # frames a rate is judged over (4 s at the server's 25 Hz)
LIMITS_KEYS = {
    "schema",
    "t_s",
    "status",
    "source",
    "envelope_age_s",
    "state",
    "speed_tape",
    "vs_tape",
    "bank",
    "coefficients",
    "scenario",
    "seq",
}
STATE_KEYS = {
    "tas_mps",
    "ias_kt",
    "altitude_ft",
    "vs_fpm",
    "gamma_deg",
    "phi_deg",
    "theta_deg",
    "beta_deg",
    "alpha_deg",
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, proc: subprocess.Popen, host: str, port: int, token: str | None):
        self.proc, self.port, self.token = proc, port, token
        self.url = f"http://127.0.0.1:{port}"
        self.ws_url = f"ws://127.0.0.1:{port}/ws/pfd"
        self.http = httpx.Client(base_url=self.url, timeout=10.0, trust_env=False)

    def auth(self) -> dict:
        return {"Authorization": f"Bearer {self.token}"} if self.token else {}

    def post(self, path: str, body=None, **kw) -> httpx.Response:
        headers = {**self.auth(), **kw.pop("headers", {})}
        return self.http.post(path, json=body, headers=headers, **kw)

    def limits(self) -> dict:
        return self.http.get("/api/limits").json()

    def stream(self, **kw):
        return connect(self.ws_url, proxy=None, open_timeout=10, **kw)


def stop_server(proc: subprocess.Popen) -> None:
    """SIGTERM (a graceful stop), SIGKILL after 15 s, then whatever is left of its process group
    (workers, a database build)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@contextmanager
def running_server(*args: str, host: str = "127.0.0.1", env: dict | None = None, wait_ok: bool = True):
    """`sfe serve` in a subprocess (its own process group, output to files); yields once
    /api/limits answers (with status ok if wait_ok); stops it with SIGTERM and records the exit."""
    port = free_port()
    out = tempfile.TemporaryFile("w+")
    err = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server.cli",
            "serve",
            "--host",
            host,
            "--port",
            str(port),
            "--no-db-build",
            *args,
            *(() if "--viewer-port" in args else ("--no-viewer",)),
        ],
        cwd=REPO,
        env={**os.environ, **(env or {})},
        start_new_session=True,
        stdout=out,
        stderr=err,
        text=True,
    )
    token = None
    if "--token" in args:
        token = args[args.index("--token") + 1]
    elif env and "SFE_TOKEN" in env:
        token = env["SFE_TOKEN"]
    server = Server(proc, host, port, token)
    try:
        deadline = time.monotonic() + START_S
        while True:
            if proc.poll() is not None:
                err.seek(0)
                raise AssertionError(f"server exited: {err.read()[-3000:]}")
            assert time.monotonic() < deadline, "server did not become ready"
            try:
                r = server.http.get("/api/limits")
                if r.status_code == 200 and (not wait_ok or r.json()["status"] == "ok"):
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        out.seek(0)
        server.stdout = out.read()
        yield server
    finally:
        server.http.close()
        stop_server(proc)
        server.exit_code = proc.returncode
        err.seek(0)
        server.stderr = err.read()
        out.close()
        err.close()


@pytest.fixture(scope="session")
def product_database(tmp_path_factory) -> Path:
    """The product's value database: `DEFAULT_LATTICE` (672 conditions) on the product grid and
    settings, as `sfe serve` builds it. Icing's drag 1.2 lies between its drag nodes 1.15 and 1.3,
    so every iced frame from the database is a blend of value functions, not a stored node.
    The build took 21 s of solves (32 s CPU) on the shared 2-core machine under load 2-3."""
    from core.rcam.database import DEFAULT_LATTICE, ValueDatabase

    assert 1.2 not in DEFAULT_LATTICE["drag_scale"], "icing's drag must fall between nodes"
    return ValueDatabase.build(progress=False).save(tmp_path_factory.mktemp("db") / "vgamma_db.npz")


# The papers' Table 3 phi_max and L6-L8 are sea-level numbers, and the shipped scenarios fly at
# 3000 ft: this module's server starts on the nominal flight at 0 m, as they do, over terrain
# put 100 m below so that the altitude hold's few metres stay clear of it.
SEA_LEVEL = "nominal_sea_level"
SEA_LEVEL_SCENARIO = validate_scenario(
    {
        "name": SEA_LEVEL,
        "terrain_elevation_m": -100.0,
        "initial": {"tas_mps": 75.0, "gamma_deg": 0.0, "altitude_m": 0.0},
    }
)


@pytest.fixture(scope="module")
def server(product_database, tmp_path_factory):
    scenario = tmp_path_factory.mktemp("scenario") / f"{SEA_LEVEL}.toml"
    scenario.write_text(
        f'name = "{SEA_LEVEL}"\nterrain_elevation_m = -100.0\n'
        "[initial]\ntas_mps = 75.0\ngamma_deg = 0.0\naltitude_m = 0.0\n"
    )
    with running_server("--mode", "oracle", "--scenario", str(scenario), env={"SFE_DB": str(product_database)}) as s:
        yield s


def next_frame(ws, predicate, timeout_s: float) -> tuple[dict, float]:
    """The first frame satisfying predicate, and the wall time it took."""
    t0 = time.monotonic()
    while True:
        left = timeout_s - (time.monotonic() - t0)
        if left <= 0:
            raise AssertionError(f"no matching frame within {timeout_s} s")
        frame = json.loads(ws.recv(timeout=left))
        if predicate(frame):
            return frame, time.monotonic() - t0


def frames_of(ws, count: int) -> list[dict]:
    """The next `count` frames of a stream (each within LIVENESS_S: a timeout, not a rate)."""
    return [json.loads(ws.recv(timeout=LIVENESS_S)) for _ in range(count)]


def stamped_rate_hz(frames: list[dict]) -> float:
    """Frames received per second of the server's own publish stamps (`wall_time_s`). A frame rate
    is a real-time figure, so wall time, but the server's: the client's scheduling, parsing and
    host steal on its side do not count; a frame the client missed lowers the rate."""
    return (len(frames) - 1) / (frames[-1]["wall_time_s"] - frames[0]["wall_time_s"])


def stamped_gaps_s(frames: list[dict]) -> list[float]:
    """Intervals between consecutive frames on the server's publish stamps."""
    return [b["wall_time_s"] - a["wall_time_s"] for a, b in zip(frames, frames[1:])]


def low_edge(bands) -> float:
    """Top of the band that starts at the bottom of the tape (the low-speed limit)."""
    assert bands and bands[0][0] == 0.0, bands
    return bands[0][1]


def trim_low_edge_kt(condition: AircraftCondition, frame: dict, oracle_lift=None) -> float:
    """Reference: trim envelope's low-speed edge (core.rcam.trim on a 0.005 m/s grid) at the frame's
    gamma, bank and altitude, in IAS knots; Table 1's polar, or with `oracle_lift` the oracle's."""
    s = frame["state"]
    alt = s["altitude_ft"] * 0.3048
    model = oracle_model(condition, alt, oracle_lift)
    V = np.linspace(40.0, 120.0, 16001)
    ok = trim_envelope(
        model, V, np.array([math.radians(s["gamma_deg"])]), math.radians(s["phi_deg"]), math.radians(s["beta_deg"])
    ).trimmable[0]
    return float(tas_to_ias_kt(V[ok].min(), alt))


def oracle_model(condition: AircraftCondition, altitude_m: float, oracle_lift=None):
    """The V-gamma model of the oracle's estimate (core.estimator.estimate.oracle_estimate); with
    `oracle_lift` (core.rcam.truth.simulator.OracleLift) the truth's trimmed lift at the condition."""
    params = load_rcam()
    lift = None if oracle_lift is None else oracle_lift.polar(condition)
    return estimate_model(params, oracle_estimate(params, condition, lift), altitude_m)


# ----------------------------------------------------------------------------------------------


def test_rest_endpoints_follow_the_contract(server):
    time.sleep(1.5)  # a rate needs a few frames
    h = server.http.get("/api/health").json()
    assert h["schema"] == "sfe/health/v1" and h["status"] in ("ok", "degraded") and h["version"]
    # the contract's 20 Hz is real time: judged by the server on its own monotonic publish stamps
    assert h["frame_rate_hz"] >= 20.0 and h["mode"] == "oracle"
    assert h["viewer_url"] is None  # started with --no-viewer
    lim = server.limits()
    assert LIMITS_KEYS <= lim.keys() and STATE_KEYS <= lim["state"].keys()
    assert lim["schema"] == "sfe/limits/v1" and lim["source"] == "oracle"
    assert lim["status"] == "ok" and lim["envelope_source"] in ("database", "exact")
    assert h["value_database"] is True
    assert set(lim["coefficients"]) >= {"CL0", "CLa", "CD0", "CDa", "CDa2", "sigma"}
    assert lim["bank"]["amber_deg"] == 35.0
    listed = server.http.get("/api/scenarios").json()["scenarios"]
    assert {"nominal", "icing", "icing_stall"} <= {s["name"] for s in listed}
    # an RCAM server flies the rcam scenarios only; another aircraft's is listed, not flyable, and refused
    assert all(s["flyable"] == (s["aircraft"] == "rcam") for s in listed)
    for other in ("737_nominal", "citation_tail_loss_50"):
        assert other in {s["name"] for s in listed if not s["flyable"]}
        r = server.post("/api/scenario", {"name": other})
        where = "--truth jsbsim:737" if other.startswith("737") else "--aircraft citation"
        assert r.status_code == 422 and f"fly on `sfe serve {where}`" in r.text, r.text
        assert server.limits()["scenario"]["name"] != other
    # the Citation's events are refused by the RCAM's truth, with the aircraft they apply to
    r = server.post("/api/inject", {"kind": "tail_loss", "percent": 50})
    assert r.status_code == 422 and "tail_loss" in r.text, r.text


def test_stream_snapshot_sequence_and_rate(server):
    with server.stream() as ws:
        frames = frames_of(ws, RATE_FRAMES)  # the first is the snapshot of the latest frame
    seqs = [f["seq"] for f in frames]
    assert all(f["envelope_age_s"] is not None for f in frames)
    assert stamped_rate_hz(frames) >= 20.0
    assert all(b > a for a, b in zip(seqs, seqs[1:]))


def test_icing_moves_speed_tape_and_bank_limits_within_1s(server):
    """Oracle mode, the product database. The oracle flies the RCAM truth's own lift along its trims
    (12 % below Table 1's, which holds the tail at zero elevator), so the papers' Table 3 / L6-L8
    values, which are Table 1's (reproduced offline: tests/rcam/test_bank_paper.py,
    test_trim_paper.py), become the oracle model's own: ice (lift x0.8, drag x1.2, drag between
    lattice nodes) lowers phi_max at 75 m/s to that model's value and alpha_max 8 deg lifts the
    low-speed amber edge to its trim envelope's edge. Both within 1 s of the injection on the
    stream's own clock (frame t_s against the t_s the POST answers, so host load delays the display's
    timeline, not the verdict; the wall-clock latency is bench/stream.py's figure); the red
    low-speed limit follows by a comparable amount."""
    lift = scenario_trimmed_lift(SEA_LEVEL_SCENARIO)
    with server.stream() as ws:
        base, _ = next_frame(ws, lambda f: f["status"] == "ok", LIVENESS_S)
        a0, r0 = low_edge(base["speed_tape"]["amber"]), low_edge(base["speed_tape"]["red"])
        assert a0 == pytest.approx(trim_low_edge_kt(AircraftCondition(), base, lift), abs=0.3)
        V, gamma = base["state"]["tas_mps"], math.radians(base["state"]["gamma_deg"])
        nominal_model = oracle_model(AircraftCondition(), 0.0, lift)
        assert base["bank"]["phi_max_deg"] == pytest.approx(
            math.degrees(max_bank_angle(nominal_model, V, gamma)[0]), abs=0.5
        )

        r = server.post("/api/inject", {"kind": "aero_scale", "lift": 0.8, "drag": 1.2})
        assert r.status_code == 200, r.text
        phi_nominal = base["bank"]["phi_max_deg"]
        iced, _ = next_frame(
            ws,
            lambda f: f["bank"]["phi_max_deg"] is not None and f["bank"]["phi_max_deg"] < phi_nominal - 4.0,
            LIVENESS_S,
        )
        assert iced["t_s"] - r.json()["t_s"] < 1.0
        V = iced["state"]["tas_mps"]
        iced_model = oracle_model(AircraftCondition(lift_scale=0.8, drag_scale=1.2), 0.0, lift)
        assert iced["bank"]["phi_max_deg"] == pytest.approx(
            math.degrees(max_bank_angle(iced_model, V, math.radians(iced["state"]["gamma_deg"]))[0]), abs=0.5
        )
        print(f"phi_max at {V:.1f} m/s: {phi_nominal:.1f} -> {iced['bank']['phi_max_deg']:.1f} deg")

        r = server.post("/api/inject", {"kind": "alpha_max", "alpha_max_deg": 8.0})
        assert r.status_code == 200
        ice8 = AircraftCondition(lift_scale=0.8, drag_scale=1.2, alpha_max_rad=math.radians(8.0))
        frame, _ = next_frame(
            ws, lambda f: f["status"] == "ok" and low_edge(f["speed_tape"]["amber"]) > a0 + 20, LIVENESS_S
        )
        a1 = low_edge(frame["speed_tape"]["amber"])
        assert a1 == pytest.approx(trim_low_edge_kt(ice8, frame, lift), abs=0.3)
        print(f"amber low edge {a0:.1f} -> {a1:.1f} kt")
        frame, _ = next_frame(ws, lambda f: low_edge(f["speed_tape"]["red"]) > r0 + 0.5 * (a1 - a0), LIVENESS_S)
        assert frame["t_s"] - r.json()["t_s"] < 1.0
        r1 = low_edge(frame["speed_tape"]["red"])
        assert r1 - r0 == pytest.approx(a1 - a0, rel=0.35)

        assert server.post("/api/reset").status_code == 200
        frame, _ = next_frame(
            ws,
            lambda f: (
                f["scenario"]["name"] == "nominal" and not f["scenario"]["events_applied"] and f["status"] == "ok"
            ),
            LIVENESS_S,
        )
        assert frame["t_s"] < 2.0  # the restarted flight's clock: ok again within 2 s of it
        assert low_edge(frame["speed_tape"]["amber"]) == pytest.approx(a0, abs=0.5)


def test_thrust_limit_without_equilibrium_reports_failed_with_no_bands(server):
    """thrust_limit max_fraction 0.05 leaves T_max = T_min: no trim anywhere -> status failed,
    every band list empty, phi_max null; reset brings the bands back."""
    with server.stream() as ws:
        r = server.post("/api/inject", {"kind": "thrust_limit", "max_fraction": 0.05})
        assert r.status_code == 200
        frame, _ = next_frame(ws, lambda f: f["status"] == "failed", LIVENESS_S)
        assert frame["t_s"] - r.json()["t_s"] < 1.0  # on the stream's clock, as the icing test
        assert frame["speed_tape"] == {"amber": [], "red": []} and frame["vs_tape"] == {"amber": [], "red": []}
        assert frame["bank"]["phi_max_deg"] is None
        assert any("trim envelope empty" in r for r in frame["status_reasons"])
        assert server.post("/api/reset").status_code == 200
        frame, _ = next_frame(ws, lambda f: f["status"] == "ok", LIVENESS_S)
        assert frame["t_s"] < 2.0 and frame["speed_tape"]["amber"] and frame["speed_tape"]["red"]


@pytest.mark.parametrize(
    "body, field, allowed",
    [
        ({"kind": "aero_scale", "lift": 5.0}, "lift", "0.3 <= lift <= 1.5"),
        ({"kind": "aero_scale", "lift": 0.8, "colour": "red"}, "colour", "fields: at_s, drag, kind, lift, ramp_s"),
        ({"kind": "pilot", "phi_deg": -90}, "phi_deg", "-67 <= phi_deg <= 67"),
        ({"kind": "weather"}, "kind", "one of: aero_scale"),
        ({"kind": "tail_loss", "percent": 20}, "kind", "one of: aero_scale"),  # Citation event on the RCAM
        ({"kind": "alpha_max", "alpha_max_deg": 8.0, "at_s": 3.0}, "at_s", "0 (or omit at_s)"),
    ],
)
def test_bad_injections_get_422_naming_field_and_range_and_change_nothing(server, body, field, allowed):
    before = server.limits()
    r = server.post("/api/inject", body)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert any(d["field"] == field and allowed in (d["allowed"] or "") for d in detail), detail
    after = server.limits()
    assert after["scenario"] == before["scenario"] and after["coefficients"] == before["coefficients"]


def test_malformed_json_oversized_body_and_unknown_scenario(server):
    before = server.limits()["scenario"]
    r = server.http.post(
        "/api/inject",
        content=b'{"kind": "aero_scale", "lift": ',
        headers={"content-type": "application/json", **server.auth()},
    )
    assert r.status_code == 422 and "malformed JSON" in r.json()["detail"][0]["message"]
    r = server.http.post(
        "/api/inject",
        content=b'{"kind":"aero_scale","lift":0.8' + b" " * 100_000 + b"}",
        headers={"content-type": "application/json", **server.auth()},
    )
    assert r.status_code == 413 and "bytes" in r.json()["detail"][0]["allowed"]
    r = server.post("/api/scenario", {"name": "no_such_scenario"})
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["field"] == "name" and "icing" in d["allowed"] and "nominal" in d["allowed"]
    r = server.post("/api/scenario", {"name": "icing", "scenario": {"name": "x"}})
    assert r.status_code == 422
    r = server.post("/api/scenario", {"scenario": {"name": "inline", "events": [{"kind": "aero_scale", "drag": 9}]}})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "scenario.events.0.drag"
    assert "0.5 <= drag <= 3" in r.json()["detail"][0]["allowed"]
    assert server.limits()["scenario"] == before


def test_garbage_and_never_reading_clients_do_not_disturb_others(server):
    """One client sends garbage (closed with 1003 and a reason), one never reads (the kernel's socket
    buffers take its frames for minutes before a send would block and the send timeout drop it);
    meanwhile a well-behaved client keeps getting every frame at rate."""
    with server.stream() as good:
        with server.stream() as bad:
            bad.send("{not json at all")
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    bad.recv(timeout=LIVENESS_S)
            assert closed.value.rcvd.code == 1003 and "read-only" in closed.value.rcvd.reason

        # never reads: a raw socket with a tiny receive buffer that completes the handshake only
        stuck = socket.socket()
        stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        stuck.connect(("127.0.0.1", server.port))
        stuck.sendall(
            f"GET /ws/pfd HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n".encode()
            + b"Upgrade: websocket\r\nConnection: Upgrade\r\n"
            b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        )
        try:
            while True:  # drain what queued up while the test was busy above
                try:
                    good.recv(timeout=0.0)
                except TimeoutError:
                    break
            frames = frames_of(good, RATE_FRAMES)
            seqs = [f["seq"] for f in frames]
            # every frame, in order: a hub held up by the stuck client would overflow the good
            # client's 4-frame queue and skip; the cadence is judged on the server's stamps
            assert all(b - a == 1 for a, b in zip(seqs, seqs[1:])), f"the good client skipped frames: {seqs}"
            assert max(stamped_gaps_s(frames)) < 0.25
            assert stamped_rate_hz(frames) >= 20.0
            health = server.http.get("/api/health").json()
            assert health["clients"] == 2
        finally:
            stuck.close()
    assert server.limits()["status"] == "ok"


def test_origin_is_checked_on_the_stream(server):
    with server.stream(origin="http://evil.example") as ws, pytest.raises(ConnectionClosed) as closed:
        ws.recv(timeout=LIVENESS_S)
    assert closed.value.rcvd.code == 1008 and "evil.example" in closed.value.rcvd.reason
    with server.stream(origin=f"http://127.0.0.1:{server.port}") as ws:  # same origin: the PFD page
        assert json.loads(ws.recv(timeout=LIVENESS_S))["schema"] == "sfe/limits/v1"


def test_scenario_restart_and_reset_keep_every_connection(server):
    with server.stream() as a, server.stream() as b:
        assert server.post("/api/scenario", {"name": "icing"}).status_code == 200
        for ws in (a, b):
            frame, _ = next_frame(ws, lambda f: f["scenario"]["name"] == "icing", LIVENESS_S)
            assert frame["t_s"] < 2.0  # sim time restarted
        inline = {"name": "inline_climb", "initial": {"tas_mps": 80.0, "gamma_deg": 2.0, "altitude_m": 500.0}}
        assert server.post("/api/scenario", {"scenario": inline}).status_code == 200
        next_frame(a, lambda f: f["scenario"]["name"] == "inline_climb", LIVENESS_S)
        assert server.post("/api/reset").status_code == 200
        for ws in (a, b):
            frame, _ = next_frame(ws, lambda f: f["scenario"]["name"] == "nominal", LIVENESS_S)
        s1 = frame["seq"]
        frame = json.loads(b.recv(timeout=LIVENESS_S))
        assert frame["seq"] == s1 + 1  # one sequence across restarts
    deadline = time.monotonic() + 3.0  # closed clients are forgotten
    while server.http.get("/api/health").json()["clients"] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert server.http.get("/api/health").json()["clients"] == 0
