"""Benchmark of the display server (issue 5): WebSocket fan-out and injection-to-display latency.

    python bench/stream.py [--clients 32] [--duration-s 30] [--injections 15] [--db PATH] [--aircraft citation]

Starts `sfe serve --mode oracle` on a free loopback port, then

1. baseline: 1 WebSocket client for a third of the duration; fan-out: `--clients` clients for
   `--duration-s`. Per client: frames delivered / frames published in its window (by sequence
   number), delivery latency (receive time - the frame's wall_time_s, same clock). Server CPU from
   psutil (server process and its worker). Prints absolute numbers and the ratio fan-out / baseline.
2. injection-to-display latency: on the iced aircraft (lift x0.8, drag x1.2), POST /api/inject
   alternating alpha_max 8 and 14.5 deg (one event, about 19 kt of low-speed limit each way);
   the time from sending the POST to the first frame whose red low-speed limit has moved at least
   half way (past the midpoint of the two conditions' settled exact edges, learnt by one untimed
   round trip), (a) from the value database, (b) from the exact re-solve (first frame with
   envelope_source "exact" for the new condition). p50 / p99.

Without --db the product's value database is built first (`DEFAULT_LATTICE`, 1080 conditions, as
`sfe serve` builds it): icing's drag 1.2 lies between its nodes, so the database frames are blends.
Goals (issue 5): delivered >= 99 %, p99 <= 50 ms; database p99 <= 100 ms; exact p99 <= 100 ms (issue 19,
was 250 ms in issue 5).

`--aircraft citation` (issue 20): `sfe serve --aircraft citation` on the product's Citation database
(built first without --db, through a local Dask cluster), the same fan-out, and the tail-loss
event's latency to new limits on the display: tail loss alternating 50 and 75 %, the first frame of
the new damage whose sideslip limits have moved past the midpoint of the two (database; exact).
Goals: frames >= 20 Hz, tail loss -> new limits p99 <= 100 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import psutil
from websockets.asyncio.client import connect

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this checkout's core, as the server subprocess (cwd REPO) uses

from core.runtime_env import configure_process  # noqa: E402

configure_process()  # numba / OpenMP settings before numba is imported (core/runtime_env.py)

from server.app import ServerConfig  # noqa: E402

ICE = {"kind": "aero_scale", "lift": 0.8, "drag": 1.2}
TOGGLE = ({"kind": "alpha_max", "alpha_max_deg": 8.0}, {"kind": "alpha_max", "alpha_max_deg": 14.5})


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def product_database(path: Path) -> Path:
    from core.rcam.database import ValueDatabase

    return ValueDatabase.build(progress=True).save(path)


def cpu_s(proc: psutil.Process) -> float:
    total = 0.0
    for p in [proc, *proc.children(recursive=True)]:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.NoSuchProcess:
            pass
    return total


async def client(url: str, duration_s: float, out: dict) -> None:
    seqs, lat = [], []
    async with connect(url, proxy=None, compression=None, max_queue=None) as ws:
        t_end = time.monotonic() + duration_s
        while time.monotonic() < t_end:
            try:
                text = await asyncio.wait_for(ws.recv(), timeout=max(0.01, t_end - time.monotonic()))
            except TimeoutError:
                break
            now = time.time()
            frame = json.loads(text)
            seqs.append(frame["seq"])
            lat.append(now - frame["wall_time_s"])
    out["seqs"], out["lat"] = seqs[1:], lat[1:]  # the snapshot is not a delivery


async def fan_out(url: str, n: int, duration_s: float, server: psutil.Process) -> dict:
    results = [dict() for _ in range(n)]
    c0, t0 = cpu_s(server), time.monotonic()
    await asyncio.gather(*(client(url, duration_s, r) for r in results))
    cpu = (cpu_s(server) - c0) / (time.monotonic() - t0)
    delivered = []
    for r in results:
        span = r["seqs"][-1] - r["seqs"][0] + 1
        delivered.append(len(set(r["seqs"])) / span)
    lat = np.concatenate([r["lat"] for r in results]) * 1e3
    rate = np.mean([len(r["seqs"]) / duration_s for r in results])
    return {
        "clients": n,
        "delivered_min": min(delivered),
        "delivered_mean": float(np.mean(delivered)),
        "p50_ms": float(np.percentile(lat, 50)),
        "p99_ms": float(np.percentile(lat, 99)),
        "rate_hz": float(rate),
        "server_cpu": cpu,
    }


async def post_and_time(ws, http, event: dict, moved, done) -> tuple[float, float, dict]:
    """POST `event` (after draining the queued frames, so that every frame read is newer); seconds to
    the first `database` frame for which moved(frame) holds, and to the first frame for which
    done(frame) holds as well (that frame returned too)."""
    try:
        while True:
            await asyncio.wait_for(ws.recv(), timeout=0.001)
    except TimeoutError:
        pass
    t_post = time.perf_counter()
    r = await http.post("/api/inject", json=event)
    assert r.status_code == 200, r.text
    moved_db = math.nan
    while True:
        f = json.loads(await ws.recv())
        now = time.perf_counter() - t_post
        if moved(f):
            if math.isnan(moved_db) and f["envelope_source"] == "database":
                moved_db = now
            if done(f):
                return moved_db, now, f


def low_edge(bands):
    return bands[0][1] if bands and bands[0][0] == 0.0 else None


async def injection_latency(base: str, url: str, n: int) -> dict:
    out = {"database": [], "exact": []}
    async with (
        httpx.AsyncClient(base_url=base, trust_env=False, timeout=10) as http,
        connect(url, proxy=None, compression=None, max_queue=None) as ws,
    ):

        async def frame():
            return json.loads(await ws.recv())

        async def settle():
            """Until the exact envelope for the current condition is shown."""
            while True:
                f = await frame()
                if f["envelope_source"] == "exact" and f["status"] == "ok" and f["envelope_age_s"] == 0.0:
                    return f

        async def inject(event, moved) -> tuple[float, float, dict]:
            """POST `event`; seconds to the first database frame and to the first exact frame whose red
            low-speed limit satisfies `moved`, and the settled frame after it."""

            def red_moved(f):
                red = low_edge(f["speed_tape"]["red"])
                return red is not None and moved(red)

            db_s, exact_s, _ = await post_and_time(
                ws, http, event, red_moved, lambda f: f["envelope_source"] == "exact"
            )
            return db_s, exact_s, await settle()

        await http.post("/api/inject", json=ICE)
        current = await settle()
        # an untimed round trip (the iced aircraft starts at alpha_max 14.5 deg, TOGGLE[1]) learns each
        # condition's settled red edge (any clear move, > 5 kt, marks the new envelope), so that the
        # timed injections can wait for the midpoint between the two
        edges = {TOGGLE[1]["alpha_max_deg"]: low_edge(current["speed_tape"]["red"])}
        for event in TOGGLE:
            red0 = low_edge(current["speed_tape"]["red"])
            _, _, current = await inject(event, lambda red, red0=red0: abs(red - red0) > 5.0)
            edges[event["alpha_max_deg"]] = low_edge(current["speed_tape"]["red"])
        mid = sum(edges.values()) / len(edges)
        print(f"red low-speed limit, iced: {edges} kt by alpha_max; 'moved' = past {mid:.1f} kt")
        for i in range(n):
            event = TOGGLE[i % 2]
            side = math.copysign(1.0, edges[event["alpha_max_deg"]] - mid)
            db_s, exact_s, current = await inject(event, lambda red, side=side: (red - mid) * side > 0)
            out["database"].append(db_s)
            out["exact"].append(exact_s)
    return {k: np.array(v) * 1e3 for k, v in out.items()}


def slip_width(f: dict) -> float | None:
    lim = f.get("sideslip_limits")
    if not lim or lim["beta_min_deg"] is None or lim["beta_max_deg"] is None:
        return None
    return lim["beta_max_deg"] - lim["beta_min_deg"]


async def tail_loss_latency(base: str, url: str, n: int) -> dict:
    """Issue 20: POST a tail loss alternating near 50 and near 75 %; the time to the first frame with
    the new damage whose sideslip limits have moved past the midpoint of the two settled widths, (a)
    from the database, (b) from the exact re-solve (the first `exact` frame with them). Each timed
    loss is one the server has not seen (50 + k/2, 75 - k/2 %): it keeps the exact sets of the
    conditions it has flown, and a revisit would show those at once."""
    out = {"database": [], "exact": []}
    losses = (50.0, 75.0)
    async with (
        httpx.AsyncClient(base_url=base, trust_env=False, timeout=10) as http,
        connect(url, proxy=None, compression=None, max_queue=None) as ws,
    ):

        async def inject(loss: float, moved) -> tuple[float, float, dict]:
            def width_moved(f):
                w = slip_width(f)
                return f["damage"]["tail_loss_percent"] == loss and w is not None and moved(w)

            return await post_and_time(
                ws,
                http,
                {"kind": "tail_loss", "percent": loss},
                width_moved,
                lambda f: f["envelope_source"] == "exact" and f["status"] == "ok",
            )

        widths = {}
        for loss in losses:  # untimed: each loss's settled width
            widths[loss] = slip_width((await inject(loss, lambda w: True))[2])
        mid = sum(widths.values()) / 2
        print(f"sideslip limits' width by tail loss: {widths} deg; 'moved' = past {mid:.1f} deg")
        for i in range(n):
            side = math.copysign(1.0, widths[losses[i % 2]] - mid)
            loss = losses[i % 2] + (0.5 if i % 2 == 0 else -0.5) * (i // 2 + 1)
            db_s, exact_s, _ = await inject(loss, lambda w, side=side: (w - mid) * side > 0)
            out["database"].append(db_s)
            out["exact"].append(exact_s)
    return {k: np.array(v) * 1e3 for k, v in out.items()}


def citation_database(path: Path) -> Path:
    from core.citation.online import build_product_database

    build_product_database(str(path), near=(0.38, 5000.0), scheduler="local")
    print(f"(rerun with --db {path} to skip the build)")
    return path


def start_server(tmp: Path, args: list[str], env: dict) -> tuple[subprocess.Popen, str, str]:
    port = free_port()
    log = open(tmp / "server.log", "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "serve", "--port", str(port), "--mode", "oracle", "--no-viewer", *args],
        cwd=REPO,
        env={**os.environ, **env},
        stdout=log,
        stderr=log,
        start_new_session=True,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90
    while True:
        try:
            if httpx.get(base + "/api/limits", trust_env=False).json().get("status") == "ok":
                break
        except (httpx.TransportError, ValueError):
            pass
        if time.monotonic() > deadline or proc.poll() is not None:
            stop(proc)
            raise SystemExit(f"server did not start; log in {tmp / 'server.log'}")
        time.sleep(0.3)
    while httpx.get(base + "/api/health", trust_env=False).json()["exact_solving"]:
        time.sleep(0.2)  # start-up solves finished: CPU is the stream's
    return proc, base, f"ws://127.0.0.1:{port}/ws/pfd"


def stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def print_latency(lat: dict, what: str, goal_ms: float = 100.0) -> None:
    for name in ("database", "exact"):
        v = lat[name][np.isfinite(lat[name])]
        if v.size == 0:
            print(f"{what} -> display, {name:8s}: no such frame")
            continue
        print(
            f"{what} -> display, {name:8s}: n {v.size}, p50 {np.percentile(v, 50):.0f} ms, "
            f"p99 {np.percentile(v, 99):.0f} ms (goal p99 <= {goal_ms:.0f} ms: "
            f"{'met' if np.percentile(v, 99) <= goal_ms else 'NOT met'})"
        )
    db = lat["database"][np.isfinite(lat["database"])]
    if db.size:
        print(f"ratio exact / database p50: x{np.percentile(lat['exact'], 50) / np.percentile(db, 50):.1f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    # all clients come from 127.0.0.1: more than the server admits per address are closed with 1013
    ap.add_argument("--clients", type=int, default=ServerConfig.max_clients_per_address)
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--injections", type=int, default=15)
    ap.add_argument("--db", type=Path, default=None, help="database (default: build the product's)")
    ap.add_argument("--aircraft", choices=("rcam", "citation"), default="rcam", help="which server (default rcam)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="sfe-bench-"))
    citation = args.aircraft == "citation"
    if citation:
        db = args.db or citation_database(tmp / "citation_product.zarr")
        serve_args, env = ["--aircraft", "citation", "--no-db-build"], {"SFE_CITATION_PRODUCT_DB": str(db)}
    else:
        db = args.db or product_database(tmp / "vgamma_db.npz")
        serve_args, env = [], {"SFE_DB": str(db)}
    proc, base, url = start_server(tmp, serve_args, env)
    try:
        server = psutil.Process(proc.pid)
        print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
        baseline = asyncio.run(fan_out(url, 1, args.duration_s / 3, server))
        fan = asyncio.run(fan_out(url, args.clients, args.duration_s, server))
        for r in (baseline, fan):
            print(
                f"{r['clients']:3d} clients: {r['rate_hz']:.1f} frames/s each, delivered min {100 * r['delivered_min']:.2f} % "
                f"(mean {100 * r['delivered_mean']:.2f} %), latency p50 {r['p50_ms']:.1f} ms p99 {r['p99_ms']:.1f} ms, "
                f"server CPU {100 * r['server_cpu']:.0f} % of one core"
            )
        print(
            f"ratio {args.clients} / 1 clients: p99 latency x{fan['p99_ms'] / baseline['p99_ms']:.2f}, "
            f"server CPU x{fan['server_cpu'] / baseline['server_cpu']:.2f}"
        )
        print(
            "goals: delivered >= 99 %: "
            + ("met" if fan["delivered_min"] >= 0.99 else "NOT met")
            + "; p99 <= 50 ms: "
            + ("met" if fan["p99_ms"] <= 50 else "NOT met")
            + "; frames >= 20 Hz: "
            + ("met" if fan["rate_hz"] >= 20.0 else "NOT met")
        )
        if citation:
            print_latency(asyncio.run(tail_loss_latency(base, url, args.injections)), "tail loss")
        else:
            print_latency(asyncio.run(injection_latency(base, url, args.injections)), "injection")
        health = httpx.get(base + "/api/health", trust_env=False).json()
        print(f"last exact solve inside the worker: {health['last_exact_solve_s']} s")
    finally:
        stop(proc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
