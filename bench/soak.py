"""Soak benchmark of the display server (issue 17): a long run with clients, injections and worker kills.

    python bench/soak.py [--minutes 10] [--clients 20] [--inject-every-s 10] [--kill-every-s 120]
                         [--recovery-s 5] [--warmup-s 60]

Starts `sfe serve --mode oracle --no-viewer --no-db-build` on a free loopback port (value database:
$SFE_DB if set, else exact solves only), connects `--clients` WebSocket clients, POSTs an injection
every `--inject-every-s` (alternating icing on and off) and SIGKILLs the exact-solve worker every
`--kill-every-s`. At the end it stops the server with SIGTERM and prints:

* frame delivery: frames each client received / frames published while it was connected (by `seq`);
* frames the hub skipped (a client's frame queue full; /api/health `skipped`);
* max gap between two frames at a client, outside the recovery windows (`--recovery-s` after each
  worker kill), over all, and outside the recovery windows after the warm-up (start-up is not
  steady state); each with when it happened and how far apart the server published those two
  frames (close to the gap: the frame loop was late; much less: delivery was);
* RSS growth of the server process from the end of the warm-up to the end (its children's RSS
  is printed too; the worker is replaced at every kill, so its RSS starts over);
* orphans: processes of the server's tree still alive 5 s after the SIGTERM.

Goals (issue 17): delivery >= 99.9 %, max gap <= 200 ms outside the recovery windows, RSS growth
<= 10 MB after warm-up, 0 orphans.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import psutil
from websockets.asyncio.client import connect

REPO = Path(__file__).resolve().parents[1]
INJECTIONS = ({"kind": "aero_scale", "lift": 0.85, "drag": 1.15}, {"kind": "aero_scale", "lift": 1.0, "drag": 1.0})


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class ClientLog:
    seqs: list[int] = field(default_factory=list)
    times: list[float] = field(default_factory=list)  # monotonic receive times
    published: list[float] = field(default_factory=list)  # the frames' wall_time_s (server clock)


def rss(proc: psutil.Process) -> tuple[int, int]:
    """(RSS of the process, RSS of its children), bytes."""
    children = 0
    for p in proc.children(recursive=True):
        try:
            children += p.memory_info().rss
        except psutil.NoSuchProcess:
            pass
    return proc.memory_info().rss, children


def worker_pid(proc: psutil.Process) -> int | None:
    for p in proc.children(recursive=True):
        try:
            if any("spawn_main" in part for part in p.cmdline()):
                return p.pid
        except psutil.NoSuchProcess:
            pass
    return None


async def client(url: str, stop: asyncio.Event, log: ClientLog) -> None:
    async with connect(url, proxy=None, compression=None, max_queue=None) as ws:
        while not stop.is_set():
            try:
                text = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            log.times.append(time.monotonic())
            frame = json.loads(text)
            log.seqs.append(frame["seq"])
            log.published.append(frame["wall_time_s"])


async def drive(args, base: str, server: psutil.Process) -> dict:
    stop = asyncio.Event()
    logs = [ClientLog() for _ in range(args.clients)]
    tasks = [asyncio.create_task(client(base.replace("http", "ws") + "/ws/pfd", stop, log)) for log in logs]
    kills: list[float] = []
    injected: list[float] = []
    t0 = time.monotonic()
    end = t0 + args.minutes * 60.0
    next_inject, next_kill = t0 + args.inject_every_s, t0 + args.kill_every_s
    rss_warm = None
    injections = failures = 0
    async with httpx.AsyncClient(base_url=base, timeout=5.0, trust_env=False) as http:
        while time.monotonic() < end:
            await asyncio.sleep(0.2)
            now = time.monotonic()
            if rss_warm is None and now - t0 >= args.warmup_s:
                rss_warm = rss(server)
            if now >= next_inject:
                injected.append(time.monotonic())
                r = await http.post("/api/inject", json=INJECTIONS[injections % 2])
                injections += 1
                failures += r.status_code != 200
                next_inject += args.inject_every_s
            if now >= next_kill:
                pid = worker_pid(server)
                if pid is not None:
                    os.kill(pid, signal.SIGKILL)
                    kills.append(time.monotonic())
                next_kill += args.kill_every_s
        health = (await http.get("/api/health")).json()
    rss_end = rss(server)
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    return {
        "t0": t0,
        "logs": logs,
        "kills": kills,
        "injected": injected,
        "rss_warm": rss_warm,
        "rss_end": rss_end,
        "injections": injections,
        "inject_failures": failures,
        "health": health,
    }


def missed(log: ClientLog, injected: list[float], kills: list[float], recovery_s: float) -> tuple[int, int, int]:
    """(frames missed, of them just after an injection (1 s), in a recovery window after a kill),
    a missed frame placed at the receive time of the frame after it."""
    total = after_inject = after_kill = 0
    for (s0, s1), t in zip(zip(log.seqs, log.seqs[1:], strict=False), log.times[1:], strict=False):
        n = s1 - s0 - 1
        if n <= 0:
            continue
        total += n
        after_inject += n * any(i <= t <= i + 1.0 for i in injected)
        after_kill += n * any(k <= t <= k + recovery_s for k in kills)
    return total, after_inject, after_kill


@dataclass(frozen=True, order=True)
class Gap:
    received_s: float = 0.0  # between two frames' arrivals at a client
    published_s: float = 0.0  # between the same two frames' publication by the server
    at_s: float = 0.0  # arrival of the later one, since the soak began


def gaps(log: ClientLog, kills: list[float], recovery_s: float, t0: float, warmup_s: float) -> tuple[Gap, Gap, Gap]:
    """(largest gap outside the recovery windows after the warm-up, outside them, overall). A gap
    the server's publication times share was the frame loop's; one they do not was delivery's
    (event loop, sockets, this client process)."""
    inside = outside = warm = Gap()
    for k in range(1, len(log.times)):
        a, b = log.times[k - 1], log.times[k]
        gap = Gap(b - a, log.published[k] - log.published[k - 1], b - t0)
        inside = max(inside, gap)
        if not any(t <= b and a <= t + recovery_s for t in kills):
            outside = max(outside, gap)
            if a - t0 >= warmup_s:
                warm = max(warm, gap)
    return warm, outside, inside


def stop_server(proc: subprocess.Popen, timeout_s: float = 5.0) -> list[str]:
    """SIGTERM; the processes of its tree still alive after timeout_s."""
    tree = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    left: list[psutil.Process] = tree
    while time.monotonic() < deadline:
        left = [p for p in tree if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        if not left and proc.poll() is not None:
            break
        time.sleep(0.05)
    orphans = [f"{p.pid} {' '.join(p.cmdline()[-2:])}" for p in left if p.is_running()]
    if proc.poll() is None:
        orphans.append(f"{proc.pid} (the server itself)")
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
    return orphans


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--inject-every-s", type=float, default=10.0)
    ap.add_argument("--kill-every-s", type=float, default=120.0)
    ap.add_argument("--recovery-s", type=float, default=5.0, help="window after a worker kill left out of the max gap")
    ap.add_argument("--warmup-s", type=float, default=60.0, help="RSS growth is measured from here")
    args = ap.parse_args()

    port = free_port()
    err = tempfile.NamedTemporaryFile("w+", prefix="soak-", suffix=".log", delete=False)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "server.cli",
            "serve",
            "--port",
            str(port),
            "--mode",
            "oracle",
            "--no-viewer",
            "--no-db-build",
            "--log-level",
            "warning",
        ],
        cwd=REPO,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=err,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120.0
    while True:
        try:
            if httpx.get(base + "/api/limits", timeout=2.0, trust_env=False).status_code == 200:
                break
        except httpx.TransportError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            print(f"server did not start; its log: {err.name}")
            return 1
        time.sleep(0.2)
    try:
        result = asyncio.run(drive(args, base, psutil.Process(proc.pid)))
    finally:
        orphans = stop_server(proc)
    logs, kills = result["logs"], result["kills"]
    delivered = [len(set(log.seqs)) / (max(log.seqs) - min(log.seqs) + 1) for log in logs if log.seqs]
    gap_warm, gap_out, gap_all = (
        max(g)
        for g in zip(*(gaps(log, kills, args.recovery_s, result["t0"], args.warmup_s) for log in logs), strict=True)
    )
    h = result["health"]
    mb = 2.0**20
    (warm, warm_children), (end, end_children) = result["rss_warm"] or (float("nan"),) * 2, result["rss_end"]
    print(
        f"soak: {args.minutes:g} min, {args.clients} clients, {result['injections']} injections "
        f"({result['inject_failures']} failed), {len(kills)} worker kills (worker restarts {h['worker_restarts']})"
    )
    print(
        f"frame delivery: min {100 * min(delivered):.3f} %, mean {100 * sum(delivered) / len(delivered):.3f} % "
        f"(goal >= 99.9 %)"
    )
    miss = [missed(log, result["injected"], kills, args.recovery_s) for log in logs]
    print(
        f"frames missed per client: max {max(m[0] for m in miss)}, of them within 1 s after an injection "
        f"{max(m[1] for m in miss)}, in a recovery window {max(m[2] for m in miss)}"
    )
    print(f"frames the hub skipped (a client's queue full, oldest dropped): {h['skipped']} over all clients")
    print(
        f"max gap: {1000 * gap_out.received_s:.0f} ms outside {args.recovery_s:g} s recovery windows after the "
        f"kills (goal <= 200 ms; at {gap_out.at_s:.0f} s, the two frames published "
        f"{1000 * gap_out.published_s:.0f} ms apart), {1000 * gap_all.received_s:.0f} ms overall; after the "
        f"{args.warmup_s:g} s warm-up, outside the recovery windows: {1000 * gap_warm.received_s:.0f} ms "
        f"(at {gap_warm.at_s:.0f} s, published {1000 * gap_warm.published_s:.0f} ms apart)"
    )
    print(f"server rate at the end: {h['frame_rate_hz']} Hz, status {h['status']}")
    print(
        f"RSS of the server process: {warm / mb:.1f} MB after the {args.warmup_s:g} s warm-up, {end / mb:.1f} MB "
        f"at the end: growth {(end - warm) / mb:+.1f} MB (goal <= 10 MB); children {warm_children / mb:.1f} -> "
        f"{end_children / mb:.1f} MB"
    )
    print(f"orphans 5 s after SIGTERM: {len(orphans)} {orphans or ''}")
    print(f"server log: {err.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
