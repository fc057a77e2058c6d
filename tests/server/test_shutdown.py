"""Clean shutdown (issue 17, item 4): SIGTERM / SIGINT to `sfe serve` ends every process it
started (exact-solve worker, its resource tracker, the background database build) within 5 s.
Before: in 7 of 14 stops the worker and the tracker were left behind (reparented to PID 1)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx
import psutil
import pytest

from tests.server.test_server_api import REPO, free_port

STOP_S = 5.0  # issue 17: stopped within 5 s, a real-time requirement, so wall time: no server clock outlives the stop


def start_server(tmp_path, db_build: bool) -> tuple[subprocess.Popen, str]:
    port = free_port()
    args = [
        sys.executable,
        "-m",
        "server.cli",
        "serve",
        "--port",
        str(port),
        "--mode",
        "oracle",
        "--no-viewer",
        *(() if db_build else ("--no-db-build",)),
    ]
    env = {**os.environ, "SFE_DB": str(tmp_path / "vgamma_db.npz")}
    proc = subprocess.Popen(
        args,
        cwd=REPO,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "stderr.txt", "w"),
    )
    return proc, f"http://127.0.0.1:{port}"


def wait_for_worker(proc: subprocess.Popen, url: str, db_build: bool, timeout_s: float = 120.0) -> dict:
    """Health once the exact-solve worker runs and, with `db_build`, the database build too (it
    starts after the first exact envelope, server/runtime.py)."""
    deadline = time.monotonic() + timeout_s
    with httpx.Client(base_url=url, timeout=5.0, trust_env=False) as http:
        while True:
            assert proc.poll() is None, "server exited"
            assert time.monotonic() < deadline, "the exact-solve worker did not start"
            try:
                h = http.get("/api/health").json()
                if h.get("worker_pid") and (not db_build or h.get("database_build") == "running"):
                    return h
            except (httpx.TransportError, ValueError):
                pass
            time.sleep(0.2)


def alive(procs: list[psutil.Process]) -> list[psutil.Process]:
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, busy, db_build",
    [
        (signal.SIGTERM, False, False),
        (signal.SIGTERM, True, True),
        (signal.SIGINT, False, True),
        (signal.SIGTERM, True, False),
    ],
)
def test_signal_stops_every_child_within_5s(tmp_path, sig, busy, db_build):
    proc, url = start_server(tmp_path, db_build)
    try:
        health = wait_for_worker(proc, url, db_build)
        tree = psutil.Process(proc.pid).children(recursive=True)
        pids = {p.pid for p in tree}
        assert health["worker_pid"] in pids
        assert len(tree) >= 2 + db_build  # worker, resource tracker (, database build)
        from websockets.sync.client import connect

        ws = connect(url.replace("http", "ws") + "/ws/pfd", proxy=None, open_timeout=10)
        ws.recv(timeout=5.0)
        if busy:  # a solve in flight when the signal comes
            httpx.post(
                url + "/api/inject",
                json={"kind": "aero_scale", "lift": 0.85, "drag": 1.15},
                timeout=5.0,
                trust_env=False,
            ).raise_for_status()
            time.sleep(0.1)
        t0 = time.monotonic()
        proc.send_signal(sig)
        left = alive(tree)
        while (left or proc.poll() is None) and time.monotonic() - t0 < STOP_S:
            time.sleep(0.05)
            left = alive(tree)
        took = time.monotonic() - t0
        ws.close()
        assert proc.poll() is not None, f"server still running {took:.1f} s after the signal"
        assert not left, f"orphans after {took:.1f} s: {[(p.pid, p.cmdline()[-3:]) for p in left]}"
        assert proc.returncode in (0, -sig)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
