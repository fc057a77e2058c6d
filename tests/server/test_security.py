"""Issue 17 items 2, 5, 6: who may reach `sfe serve` and what its answers say.

Against a real `sfe serve` (oracle mode, no envelope computations: these checks are about the
gate, the stream's admission and the error bodies, not the limits) on a free loopback port. Each
check first shows the request of the issue's report being refused, then that the server's own
page and plain clients still get through, and that a refused request changed nothing.
"""

from __future__ import annotations

import selectors
import socket
import time

import httpx
import pytest
from test_server_api import running_server
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from server.http_timeouts import HEAD_TIMEOUT_S
from server.security import SameOrigin

FRAMING = {
    "content-security-policy": "frame-ancestors 'none'",
    "x-frame-options": "DENY",
    "x-content-type-options": "nosniff",
}
SILENT_CLIENTS = 256
PER_ADDRESS = 32  # ServerConfig.max_clients_per_address
PING_DROP_S = 10.0  # sfe serve: ws_ping_interval 5 s + ws_ping_timeout 5 s
KEEP_ALIVE_S = 5.0  # sfe serve: timeout_keep_alive
SILENT_TCP, PARTIAL_TCP = 300, 100
ICING = {"kind": "aero_scale", "lift": 0.8, "drag": 1.2}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    db = tmp_path_factory.mktemp("nodb") / "none.npz"
    with running_server("--mode", "oracle", "--no-exact", wait_ok=False, env={"SFE_DB": str(db)}) as s:
        yield s


def scenario_state(http: httpx.Client) -> dict:
    """`scenario` (name, events applied) of a frame built after every request sent so far: a
    command takes effect before its answer, a frame being built meanwhile is published one
    frame period later at most, so the second frame from now shows it."""
    first = http.get("/api/limits").json()["seq"]
    deadline = time.monotonic() + 5.0
    while (frame := http.get("/api/limits").json())["seq"] < first + 2:
        assert time.monotonic() < deadline, "frames stopped"
        time.sleep(0.02)
    return frame["scenario"]


def control_state(server) -> dict:
    return scenario_state(server.http)


def iced(server) -> dict:
    """Start from nominal + icing, so that a reset or an injection that got through would show."""
    assert server.post("/api/reset").status_code == 200
    assert server.post("/api/inject", ICING).status_code == 200
    state = control_state(server)
    assert state["name"] == "nominal" and [e["kind"] for e in state["events_applied"]] == ["aero_scale"], state
    return state


def error_of(r: httpx.Response, status: int, field: str) -> dict:
    assert r.status_code == status, r.text
    body = r.json()
    assert body["schema"] == "sfe/error/v1" and body["error"]
    assert [d["field"] for d in body["detail"]] == [field], body
    return body["detail"][0]


# ------------------------------------------------------------------ item 2: same-origin control
def test_rebinding_host_and_foreign_origin_are_refused_and_change_nothing(server):
    before = iced(server)
    port = server.port
    for path, body in (
        ("/api/reset", None),
        ("/api/inject", {"kind": "alpha_max", "alpha_max_deg": 8.0}),
        ("/api/scenario", {"name": "icing_stall"}),
    ):
        # DNS rebinding: the page at evil.example:PORT now resolves to 127.0.0.1
        r = server.post(path, body, headers={"Host": f"evil.example:{port}", "Origin": f"http://evil.example:{port}"})
        detail = error_of(r, 400, "Host")
        assert "evil.example" in detail["message"] and f"127.0.0.1:{port}" in detail["allowed"]
        # a page of another site posting to the right Host
        r = server.post(path, body, headers={"Origin": "http://evil.example"})
        assert error_of(r, 403, "Origin")["allowed"] == "absent, or this server's own origin"
        r = server.post(path, body, headers={"Origin": "null"})  # sandboxed frame, file://
        error_of(r, 403, "Origin")
        r = server.post(path, body, headers={"Origin": f"http://127.0.0.1:{port + 1}"})  # another local port
        error_of(r, 403, "Origin")
    assert error_of(server.http.get("/api/limits", headers={"Host": f"evil.example:{port}"}), 400, "Host")
    assert error_of(server.http.get("/", headers={"Host": "127.0.0.1"}), 400, "Host")  # port 80 is not ours
    assert control_state(server) == before

    for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}"):
        r = server.post("/api/inject", {"kind": "alpha_max", "alpha_max_deg": 9.0}, headers={"Origin": origin})
        assert r.status_code == 200, r.text
    r = server.http.get("/api/health", headers={"Host": f"localhost:{port}"})
    assert r.status_code == 200 and r.json()["token_required"] is False


def test_control_posts_need_a_json_content_type(server):
    before = iced(server)
    for content_type in (
        "text/plain",
        "application/x-www-form-urlencoded",
        "multipart/form-data; boundary=x",
        "",
        None,
    ):
        headers = {} if content_type is None else {"Content-Type": content_type}
        for body in (b"", b"{}"):
            if content_type is None and not body:
                continue  # neither body nor type: nothing to interpret (below)
            detail = error_of(server.http.post("/api/reset", content=body, headers=headers), 415, "Content-Type")
            assert detail["allowed"] == "application/json"
        r = server.http.post("/api/inject", content=b'{"kind":"alpha_max","alpha_max_deg":8}', headers=headers)
        error_of(r, 415, "Content-Type")
    assert control_state(server) == before
    r = server.http.post("/api/reset", content=b"{}", headers={"Content-Type": "application/json; charset=utf-8"})
    assert r.status_code == 200, r.text
    assert server.http.post("/api/reset").status_code == 200  # curl -X POST: no body, no type


def test_foreign_origin_websocket_is_closed_with_a_reason(server):
    port = server.port
    for origin, named in (("http://evil.example", "evil.example"), (f"http://127.0.0.1:{port + 1}", f":{port + 1}")):
        with server.stream(origin=origin) as ws, pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=2.0)
        assert closed.value.rcvd.code == 1008 and named in closed.value.rcvd.reason, closed.value.rcvd
    # the rebinding case the old check (Origin against the request's own Host) let through
    with handshake(port, host=f"evil.example:{port}", origin=f"http://evil.example:{port}") as s:
        code, reason = close_frame(s)
    assert code == 1008 and "evil.example" in reason
    with server.stream(origin=f"http://localhost:{port}") as ws:
        assert '"sfe/limits/v1"' in ws.recv(timeout=2.0)


def test_framing_and_sniffing_headers_on_every_response(server):
    port = server.port
    responses = [
        server.http.get("/"),
        server.http.get("/pfd.js"),
        server.http.get("/api/health"),
        server.http.get("/api/limits"),
        server.http.get("/openapi.json"),
        server.http.get("/no-such-file"),
        server.http.get("/api/reset"),
        server.http.get("/api/health", headers={"Host": "evil.example"}),
        server.post("/api/inject", {"kind": "weather"}),
        server.post("/api/reset", headers={"Origin": "http://evil.example"}),
        server.http.post("/api/reset", content=b"x", headers={"Content-Type": "text/plain"}),
        server.http.post(
            "/api/inject", content=b"{" + b" " * 70_000 + b"}", headers={"Content-Type": "application/json"}
        ),
    ]
    assert [r.status_code for r in responses] == [200, 200, 200, 200, 200, 404, 405, 400, 422, 403, 415, 413]
    for r in responses:
        missing = {k: v for k, v in FRAMING.items() if r.headers.get(k) != v}
        assert not missing, f"{r.request.method} {r.request.url} ({r.status_code}): {missing}"
    assert f"127.0.0.1:{port}" in server.http.get("/api/health", headers={"Host": "evil.example"}).text


# ------------------------------------------------------------------ item 5: stream admission
def handshake(
    port: int, source: str = "127.0.0.1", host: str | None = None, origin: str | None = None, rcvbuf: int | None = None
) -> socket.socket:
    """A raw socket that sends a WebSocket handshake (any Host and Origin) and nothing else."""
    s = socket.socket()
    if rcvbuf is not None:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.bind((source, 0))
    s.connect(("127.0.0.1", port))
    lines = [
        f"Host: {host or f'127.0.0.1:{port}'}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
    ]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    s.sendall(("GET /ws/pfd HTTP/1.1\r\n" + "\r\n".join(lines) + "\r\n\r\n").encode())
    return s


def close_frame(s: socket.socket) -> tuple[int, str]:
    """(code, reason) of the close frame that follows a `101 Switching Protocols` (RFC 6455 5.5.1)."""
    s.settimeout(5.0)
    data = b""
    while b"\r\n\r\n" not in data or len(data) < data.index(b"\r\n\r\n") + 6:
        chunk = s.recv(4096)
        assert chunk, data
        data += chunk
    head, frame = data.split(b"\r\n\r\n", 1)
    assert head.startswith(b"HTTP/1.1 101"), head
    assert frame[0] == 0x88, frame  # FIN + close opcode, unmasked from the server
    length = frame[1] & 0x7F
    while len(frame) < 2 + length:
        frame += s.recv(4096)
    return int.from_bytes(frame[2:4], "big"), frame[4 : 2 + length].decode()


def stream_from(server, source: str):
    sock = socket.create_connection(("127.0.0.1", server.port), source_address=(source, 0))
    return connect(server.ws_url, sock=sock, open_timeout=10)


def test_silent_clients_do_not_lock_out_others_and_refusals_say_why(server):
    """256 never-reading connections from one address (127.0.0.2): 32 are admitted, the others
    are refused at once with 1013 and a reason; a client from another address still gets frames;
    the admitted silent ones are dropped once their keepalive pings go unanswered."""
    silent = [handshake(server.port, source="127.0.0.2", rcvbuf=2048) for _ in range(SILENT_CLIENTS)]
    try:
        deadline = time.monotonic() + 20.0
        while (h := server.http.get("/api/health").json())["rejected"] < SILENT_CLIENTS - PER_ADDRESS:
            assert time.monotonic() < deadline, h
            time.sleep(0.2)
        assert h["clients"] == PER_ADDRESS
        with stream_from(server, "127.0.0.2") as ws, pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=2.0)
        assert closed.value.rcvd.code == 1013
        assert closed.value.rcvd.reason == f"too many connections from 127.0.0.2 (limit {PER_ADDRESS}); retry later"
        with stream_from(server, "127.0.0.1") as ws:
            frames = [ws.recv(timeout=1.0) for _ in range(10)]
        assert all('"sfe/limits/v1"' in f for f in frames)

        t0 = time.monotonic()
        while server.http.get("/api/health").json()["clients"] > 0:
            assert time.monotonic() - t0 < PING_DROP_S + 5.0, "silent clients were not dropped"
            time.sleep(0.5)
    finally:
        for s in silent:
            s.close()


def test_idle_keep_alive_connections_are_closed(server):
    """An HTTP/1.1 connection left open after its answer is closed by the server after 5 s
    (`sfe serve`: uvicorn timeout_keep_alive). Judged: the close comes, and not before the
    keep-alive time; this client starts its clock before the server's timer starts, so host load
    can only lengthen what it measures. How soon after 5 s is a latency, not judged here."""
    with socket.create_connection(("127.0.0.1", server.port)) as s:
        s.sendall(f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n\r\n".encode())
        s.settimeout(KEEP_ALIVE_S + 5.0)  # a timeout: a connection that stays open fails here
        t0 = time.monotonic()
        received = b""
        while chunk := s.recv(65536):
            received += chunk
        assert received.startswith(b"HTTP/1.1 200")
        assert time.monotonic() - t0 >= KEEP_ALIVE_S - 1.0


def open_idle_connections(port: int) -> dict[socket.socket, float]:
    """SILENT_TCP connections that send nothing, then PARTIAL_TCP that send a request head without
    its closing blank line; each with the time it opened."""
    opened = {}
    for k in range(SILENT_TCP + PARTIAL_TCP):
        s = socket.create_connection(("127.0.0.1", port))
        if k >= SILENT_TCP:
            s.sendall(f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
        opened[s] = time.monotonic()
    return opened


def test_connections_without_a_complete_request_head_are_closed(server):
    """Silent and partial-header (slowloris: one more header line every second) connections are
    closed HEAD_TIMEOUT_S after they opened (`sfe serve`: server/http_timeouts.py; uvicorn's
    keep-alive timeout only starts after a response), without an answer; /api/health, on a
    kept-alive connection of its own, keeps answering meanwhile. Judged: every connection closes
    before the wait's deadline, none before HEAD_TIMEOUT_S (each clock here starts before the
    server's, so load only lengthens it); health's latency meanwhile is bench/idle_connections.py's."""
    opened = open_idle_connections(server.port)
    partial = list(opened)[SILENT_TCP:]
    sel = selectors.DefaultSelector()
    for s in opened:
        sel.register(s, selectors.EVENT_READ)
    closed_after: dict[socket.socket, float] = {}
    next_trickle = time.monotonic() + 1.0
    deadline = max(opened.values()) + HEAD_TIMEOUT_S + 3.0
    try:
        while len(closed_after) < len(opened) and time.monotonic() < deadline:
            assert server.http.get("/api/health").status_code == 200
            for key, _ in sel.select(timeout=0.02):
                s = key.fileobj
                try:
                    data = s.recv(4096)
                except ConnectionResetError:
                    data = b""
                assert data == b"", data
                closed_after[s] = time.monotonic() - opened[s]
                sel.unregister(s)
            if time.monotonic() >= next_trickle:
                next_trickle += 1.0
                for s in partial:
                    if s not in closed_after:
                        try:
                            s.sendall(b"X-Slow: 1\r\n")
                        except OSError:
                            pass
    finally:
        for s in opened:
            s.close()
    assert len(closed_after) == len(opened), f"{len(opened) - len(closed_after)} connections still open"
    assert HEAD_TIMEOUT_S - 0.2 <= min(closed_after.values())


# ------------------------------------------------------------------ item 6: strict types, 405
@pytest.mark.parametrize(
    "path, body, field",
    [
        ("/api/inject", {"kind": "aero_scale", "lift": "0.9"}, "lift"),
        ("/api/inject", {"kind": "aero_scale", "lift": True}, "lift"),
        ("/api/inject", {"kind": "aero_scale", "lift": 0.9, "ramp_s": True}, "ramp_s"),
        ("/api/inject", {"kind": "alpha_max", "alpha_max_deg": "8"}, "alpha_max_deg"),
        ("/api/inject", {"kind": "pilot", "excitation": 1}, "excitation"),
        ("/api/inject", {"kind": "alpha_max", "alpha_max_deg": 8.0, "at_s": False}, "at_s"),
        ("/api/inject", {"kind": "alpha_max", "alpha_max_deg": 8.0, "at_s": 0.5}, "at_s"),
        ("/api/scenario", {"name": "icing", "scenario": {"name": "x"}}, "(body)"),
        ("/api/scenario", {"name": None}, "name"),
        ("/api/scenario", {"scenario": {"name": "x", "duration_s": "60"}}, "scenario.duration_s"),
        ("/api/scenario", {"scenario": {"name": "x", "initial": {"tas_mps": True}}}, "scenario.initial.tas_mps"),
        ("/api/scenario", {"scenario": {"name": "x", "aircraft": "citation"}}, "scenario.aircraft"),
        ("/api/reset", {"scenario": "nominal"}, "scenario"),
    ],
)
def test_strict_types_are_rejected_and_change_nothing(server, path, body, field):
    before = iced(server)
    r = server.post(path, body)
    assert r.status_code == 422, r.text
    assert field in [d["field"] for d in r.json()["detail"]], r.json()
    assert control_state(server) == before


def test_wrong_methods_on_api_paths_are_405_with_allow(server):
    for method, path, allow in (
        ("GET", "/api/reset", "POST"),
        ("PUT", "/api/inject", "POST"),
        ("DELETE", "/api/scenario", "POST"),
        ("POST", "/api/health", "GET"),
        ("POST", "/api/limits", "GET"),
    ):
        r = server.http.request(method, path, headers={"Content-Type": "application/json"})
        assert r.status_code == 405 and r.headers["allow"] == allow, (method, path, r.status_code, r.text)
        assert r.json()["schema"] == "sfe/error/v1" and allow in r.json()["error"]
    r = server.http.get("/api/no-such-endpoint")
    assert r.status_code == 404 and r.json()["schema"] == "sfe/error/v1"


# ------------------------------------------------------------------ the bound names, unit level
@pytest.mark.parametrize(
    "bind, local, host, ok",
    [
        ("127.0.0.1", "127.0.0.1", "127.0.0.1:8000", True),
        ("127.0.0.1", "127.0.0.1", "LOCALHOST:8000", True),
        ("127.0.0.1", "127.0.0.1", "[::1]:8000", True),
        ("127.0.0.1", "127.0.0.1", "127.0.0.1", False),  # port 80
        ("127.0.0.1", "127.0.0.1", "127.0.0.1:8001", False),
        ("127.0.0.1", "127.0.0.1", "evil.example:8000", False),
        ("127.0.0.1", "127.0.0.1", None, False),
        ("::1", "::1", "[::1]:8000", True),
        ("pfd.example", "192.168.1.5", "pfd.example:8000", True),
        ("pfd.example", "192.168.1.5", "192.168.1.5:8000", False),  # bound by name: the name only
        ("0.0.0.0", "192.168.1.5", "192.168.1.5:8000", True),  # wildcard: the address it arrived on
        ("0.0.0.0", "192.168.1.5", "10.0.0.7:8000", False),
    ],
)
def test_host_rule(bind, local, host, ok):
    scope = {"server": (local, 8000)}
    headers = {} if host is None else {"host": host}
    assert (SameOrigin(bind_host=bind).host_refusal(scope, headers) is None) == ok


def test_origin_rule_uses_the_bound_names_not_the_request_host():
    policy = SameOrigin(extra_origins=("http://viewer.example:8081",))
    scope = {"server": ("127.0.0.1", 8000)}
    good = {"host": "127.0.0.1:8000"}
    assert policy.refusal(scope, good) is None  # no Origin: not a browser
    assert policy.refusal(scope, {**good, "origin": "http://localhost:8000"}) is None
    assert policy.refusal(scope, {**good, "origin": "http://viewer.example:8081"}) is None
    assert "Origin" in policy.refusal(scope, {**good, "origin": "https://127.0.0.1:8000"})  # other scheme
    rebound = {"host": "evil.example:8000", "origin": "http://evil.example:8000"}
    assert "Host" in policy.refusal(scope, rebound)
