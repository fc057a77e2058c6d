"""The first seconds of `sfe serve` on a fresh machine and a fresh checkout (issue 16), in the default
(identified) mode: a copy of the tree without any numba cache beside its sources, NUMBA_CACHE_DIR an
empty directory and an empty HOME, so no compiled truth, Hamiltonian or level-set kernel
(~/.cache/sfe/hj_kernels) and no value database. The truth flies interpreted (compiles nothing), the
first envelopes come from the coarse uncompiled solve, and the first ok frame, which waits for the
identification to converge (a 5 s window of flight), comes within 10 s; while the database is built
in the background (from the first exact envelope on, once the kernels are compiled) the stream keeps
>= 20 Hz; the start-up output names the PFD first and holds no access lines."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

import httpx
import pytest
from test_server_api import REPO, free_port, stop_server

FIRST_OK_S = 10.0
MIN_RATE_HZ = 20.0
# what a fresh checkout does not have: numba's caches beside the sources, and what no checkout ships
NOT_IN_A_CHECKOUT = (".git", "__pycache__", "*.nbi", "*.nbc", "*.egg-info", ".pytest_cache", "artifacts")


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


@pytest.mark.slow
def test_fresh_checkout_first_ok_within_10_s_and_20_hz_during_database_build(tmp_path):
    checkout, home, numba_cache = tmp_path / "checkout", tmp_path / "home", tmp_path / "numba"
    shutil.copytree(REPO, checkout, ignore=shutil.ignore_patterns(*NOT_IN_A_CHECKOUT))
    home.mkdir()
    numba_cache.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("SFE_DB", "SFE_KERNEL_DIR")}
    env.update(HOME=str(home), NUMBA_CACHE_DIR=str(numba_cache), PYTHONPATH=str(checkout), SFE_TOKEN="")
    port = free_port()
    out, err = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    started = time.monotonic()
    with out.open("w") as o, err.open("w") as e:
        proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(port), "--no-viewer"],
            cwd=checkout,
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
        deadline = time.monotonic() + 240.0  # the build starts at the first exact envelope
        while health["database_build"] != "running" and time.monotonic() < deadline:
            time.sleep(1.0)
            health = http.get("/api/health").json()
        rate = stream_rate(http, 10.0)
        building = http.get("/api/health").json()["database_build"]
    finally:
        http.close()
        stop_server(proc)
    stdout, stderr = out.read_text(), err.read_text()
    steps = "\n".join(line for line in stderr.splitlines() if " sfe." in line)  # what ran when
    print(f"first ok frame {first_ok} s after start; stream {rate:.1f} Hz during the build ({building})\n{steps}")
    assert first_ok is not None and first_ok <= FIRST_OK_S, (first_ok, steps[:3000])
    assert limits["source"] == "identified" and limits["envelope_source"] in ("coarse", "exact"), limits
    assert "interpreted dynamics" in stderr, stderr[-3000:]
    # the server compiled no truth kernel: numba's cache holds none of core/rcam/truth/rcam6dof.py's
    assert not [p.name for p in numba_cache.rglob("rcam6dof.*")]
    assert building == "running", health
    assert rate >= MIN_RATE_HZ, (rate, stderr[-3000:])
    assert stdout.splitlines()[0] == f"sfe serve: PFD at http://localhost:{port}/", stdout
    assert "GET /api/limits" not in stderr  # access log off by default
    assert "first envelope from the coarse solve" in stderr, stderr[-3000:]
