"""The first seconds of `sfe serve` on a fresh machine (issue 16): an empty HOME, so no compiled
level-set kernels (~/.cache/sfe/hj_kernels) and no value database. The first ok frame comes from the coarse uncompiled solve within
10 s; while the database is built in the background (from the first exact envelope on, when the
kernels are compiled) the stream keeps >= 20 Hz; the start-up
output names the PFD first and holds no access lines."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import httpx
import pytest
from test_server_api import REPO, free_port, stop_server

FIRST_OK_S = 10.0
MIN_RATE_HZ = 20.0


def poll_first_ok(http: httpx.Client, proc: subprocess.Popen, started: float, deadline_s: float) -> float | None:
    """Seconds from `started` to the first /api/limits answer with status ok (None past deadline_s)."""
    while time.monotonic() - started < deadline_s:
        assert proc.poll() is None, "server exited"
        try:
            r = http.get("/api/limits")
            if r.status_code == 200 and r.json()["status"] == "ok":
                return time.monotonic() - started
        except httpx.TransportError:
            pass
        time.sleep(0.05)
    return None


def stream_rate(http: httpx.Client, window_s: float) -> float:
    """Frames per second over `window_s`, from the frames' seq."""
    seq0, t0 = http.get("/api/limits").json()["seq"], time.monotonic()
    time.sleep(window_s)
    seq1, t1 = http.get("/api/limits").json()["seq"], time.monotonic()
    return (seq1 - seq0) / (t1 - t0)


@pytest.fixture(scope="module")
def simulator_kernels():
    """numba keeps the truth simulator's compiled kernels beside its sources (its in-tree cache),
    part of the checkout, not of HOME: compiled by the checkout's first run (at install). A start
    with that cache empty as well is bounded by that compile (README, Display server and PFD)."""
    code = (
        "from core.rcam.truth.simulator import Simulator; from core.scenario import load_scenario; "
        "Simulator(load_scenario('nominal')).step(1)"
    )
    subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True, env={**os.environ, "PYTHONPATH": str(REPO)})


@pytest.mark.slow
@pytest.mark.usefixtures("simulator_kernels")
def test_fresh_machine_first_ok_within_10_s_and_20_hz_during_database_build(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("SFE_DB", "SFE_KERNEL_DIR")}
    env.update(HOME=str(home), SFE_TOKEN="")
    port = free_port()
    out, err = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    started = time.monotonic()
    with out.open("w") as o, err.open("w") as e:
        # oracle mode: in identified mode ok waits besides for the identification to converge, which
        # takes flight time, not start-up (about 8 s of it in nominal flight)
        proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(port), "--no-viewer", "--mode", "oracle"],
            cwd=REPO,
            env=env,
            stdout=o,
            stderr=e,
            text=True,
            start_new_session=True,
        )
    http = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=5.0)
    try:
        first_ok = poll_first_ok(http, proc, started, 60.0)
        limits = http.get("/api/limits").json()
        health = http.get("/api/health").json()
        deadline = time.monotonic() + 180.0  # the build starts at the first exact envelope
        while health["database_build"] != "running" and time.monotonic() < deadline:
            time.sleep(1.0)
            health = http.get("/api/health").json()
        rate = stream_rate(http, 10.0)
        building = http.get("/api/health").json()["database_build"]
    finally:
        http.close()
        stop_server(proc)
    stdout, stderr = out.read_text(), err.read_text()
    print(f"first ok frame {first_ok} s after start; stream {rate:.1f} Hz during the build ({building})")
    assert first_ok is not None and first_ok <= FIRST_OK_S, (first_ok, stderr[-3000:])
    assert limits["envelope_source"] in ("coarse", "exact"), limits["envelope_source"]
    assert building == "running", health
    assert rate >= MIN_RATE_HZ, (rate, stderr[-3000:])
    assert stdout.splitlines()[0] == f"sfe serve: PFD at http://localhost:{port}/", stdout
    assert "GET /api/limits" not in stderr  # access log off by default
    assert "first envelope from the coarse solve" in stderr, stderr[-3000:]
