"""Benchmark of `GET /api/health` while connections without a request head wait (issue 17 item 5).

    python bench/idle_connections.py [--silent 300] [--partial 100] [--quick]

tests/server/test_security.py checks that such connections are closed HEAD_TIMEOUT_S after they
open and that /api/health keeps answering meanwhile; how fast it answers is wall time on a shared
host, so it is measured here. Starts `sfe serve --mode oracle --no-exact --no-db-build --no-viewer`
on a free loopback port, then times GET /api/health on one kept-alive connection for the same
window twice: baseline with no other connection open; loaded with `--silent` connections that send
nothing and `--partial` that send a request head without its blank line and one more header line
every second (slowloris), opened just before the window, which ends before their head timeout.
Prints per phase the answers, median and p99 latency and the server's CPU per answer (psutil,
user + system: host steal does not count), and the ratios loaded / baseline.
Goal (formerly asserted by the test): median <= 50 ms while the connections wait.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import psutil
from soak import free_port, stop_server

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this checkout's server, as the server subprocess (cwd REPO) uses

from server.http_timeouts import HEAD_TIMEOUT_S  # noqa: E402

WINDOW_S = HEAD_TIMEOUT_S - 1.5  # each phase; the loaded one ends before the idle connections are closed


def cpu_s(proc: psutil.Process) -> float:
    t = proc.cpu_times()
    return t.user + t.system


def open_idle(port: int, silent: int, partial: int) -> tuple[list[socket.socket], list[socket.socket]]:
    """`silent` connections that send nothing, `partial` that send a request head without its end."""
    quiet = [socket.create_connection(("127.0.0.1", port)) for _ in range(silent)]
    slow = [socket.create_connection(("127.0.0.1", port)) for _ in range(partial)]
    for s in slow:
        s.sendall(f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n".encode())
    return quiet, slow


def health_phase(http: httpx.Client, server: psutil.Process, trickle: list[socket.socket]) -> dict:
    """GET /api/health for WINDOW_S; one more header line on each `trickle` connection a second."""
    latencies, c0, t0 = [], cpu_s(server), time.monotonic()
    next_trickle = t0 + 1.0
    while time.monotonic() - t0 < WINDOW_S:
        t = time.monotonic()
        assert http.get("/api/health").status_code == 200
        latencies.append(time.monotonic() - t)
        if trickle and time.monotonic() >= next_trickle:
            next_trickle += 1.0
            for s in trickle:
                s.sendall(b"X-Slow: 1\r\n")
    ms = np.array(latencies) * 1e3
    return {
        "answers": ms.size,
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "cpu_ms": (cpu_s(server) - c0) / ms.size * 1e3,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--silent", type=int, default=300)
    ap.add_argument("--partial", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="a smoke run: 30 + 10 connections")
    args = ap.parse_args()
    silent, partial = (30, 10) if args.quick else (args.silent, args.partial)
    port = free_port()
    log = tempfile.NamedTemporaryFile("w+", prefix="idle-", suffix=".log", delete=False)
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "serve", "--port", str(port), "--mode", "oracle", "--no-exact"]
        + ["--no-db-build", "--no-viewer", "--log-level", "warning"],
        cwd=REPO,
        env={**os.environ, "SFE_DB": str(Path(tempfile.mkdtemp(prefix="sfe-bench-")) / "none.npz")},
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=log,
    )
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=10.0, trust_env=False) as http:
            deadline = time.monotonic() + 120.0
            while True:
                try:
                    if http.get("/api/limits").status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit(f"server did not start; log in {log.name}")
                time.sleep(0.3)
            server = psutil.Process(proc.pid)
            print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
            baseline = health_phase(http, server, [])
            quiet, slow = open_idle(port, silent, partial)
            try:
                loaded = health_phase(http, server, slow)
            finally:
                for s in quiet + slow:
                    s.close()
        for name, r in (("no other connection", baseline), (f"{silent} silent + {partial} partial", loaded)):
            print(
                f"{name:>24}: {r['answers']} answers in {WINDOW_S:g} s, latency p50 {r['p50_ms']:.1f} ms "
                f"p99 {r['p99_ms']:.1f} ms, server CPU {r['cpu_ms']:.2f} ms per answer"
            )
        print(
            f"ratio loaded / baseline: p50 x{loaded['p50_ms'] / baseline['p50_ms']:.2f}, "
            f"p99 x{loaded['p99_ms'] / baseline['p99_ms']:.2f}, CPU per answer x{loaded['cpu_ms'] / baseline['cpu_ms']:.2f}"
        )
        print(f"goal: median <= 50 ms while the connections wait: {'met' if loaded['p50_ms'] <= 50 else 'NOT met'}")
    finally:
        stop_server(proc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
