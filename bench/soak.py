"""Soak benchmark of the display server (issue 17): a long run with clients, injections and worker kills.

    python bench/soak.py [--minutes 10] [--clients 20] [--inject-every-s 10] [--kill-every-s 120]
                         [--startup-s 10] [--recovery-s 10] [--warmup-s 60]

Starts `sfe serve --mode oracle --no-viewer --no-db-build` on a free loopback port (value database:
$SFE_DB if set, else exact solves only), connects `--clients` WebSocket clients, POSTs an injection
every `--inject-every-s` (alternating icing on and off) and SIGKILLs the exact-solve worker every
`--kill-every-s`. At the end it stops the server with SIGTERM and prints:

* frame delivery: frames each client received / frames published while it was connected (by `seq`);
* frames the hub skipped (a client's frame queue full; /api/health `skipped`);
* max gap between two frames at a client outside the recovery windows (the goal) and inside them,
  each with when it happened and how far apart the server published those two frames (close to the
  gap: the frame loop was late; much less: delivery was). The recovery windows are the first
  `--startup-s` of the stream (from its first frame: the exact and coarse workers start up beside
  it) and `--recovery-s` after each worker kill (the replacement's start: spawn, imports, kernel
  load). docs/INTERFACES.md states them (10 s and 10 s: the recovery measured 4.9-7.7 s after the
  first frame and 2.9-9.6 s after a kill on the loaded 2-core VM, load average 7-14); each run prints
  its own recovery times and a gap profile (max gap by time since the start and since the last
  kill) to check them against;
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
GAP_LIMIT_S = 0.2  # the max gap outside the recovery windows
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


async def client(url: str, log: ClientLog) -> None:
    """Receive until cancelled. One task per client, no timeout wrapper per message: this process
    runs 20 of them, and every cost it adds per frame is starvation that its own timestamps count."""
    async with connect(url, proxy=None, compression=None, max_queue=None) as ws:
        async for text in ws:
            log.times.append(time.monotonic())
            frame = json.loads(text)
            log.seqs.append(frame["seq"])
            log.published.append(frame["wall_time_s"])


def recovered(health: dict, killed_pid: int | None) -> bool:
    """The start-up or a worker's replacement is over: an exact envelope solved, a worker running
    that is not the killed one, no worker fault."""
    pid = health["worker_pid"]
    return health["exact_solves"] > 0 and pid is not None and pid != killed_pid and not health["faults"]


async def drive(args, base: str, server: psutil.Process) -> dict:
    kills: list[float] = []
    injected: list[float] = []
    ready_s: list[float] = []  # first: start-up to the first exact envelope; then each kill to its replacement
    async with httpx.AsyncClient(base_url=base, timeout=5.0, trust_env=False) as http:
        await http.get(
            "/api/health"
        )  # this process's first request (connection, lazy imports) before any frame is timed
        logs = [ClientLog() for _ in range(args.clients)]
        tasks = [asyncio.create_task(client(base.replace("http", "ws") + "/ws/pfd", log)) for log in logs]
        t0 = time.monotonic()
        end = t0 + args.minutes * 60.0
        next_inject, next_kill = t0 + args.inject_every_s, t0 + args.kill_every_s
        rss_warm = None
        injections = failures = 0
        waiting: tuple[float, int | None] | None = (t0, None)  # (since, killed pid) until recovered
        while time.monotonic() < end:
            await asyncio.sleep(0.2)
            now = time.monotonic()
            if waiting is not None and recovered((await http.get("/api/health")).json(), waiting[1]):
                ready_s.append(time.monotonic() - waiting[0])
                waiting = None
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
                if pid is not None and waiting is None:
                    os.kill(pid, signal.SIGKILL)
                    kills.append(time.monotonic())
                    waiting = (kills[-1], pid)
                next_kill += args.kill_every_s
        health = (await http.get("/api/health")).json()
    rss_end = rss(server)
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return {
        "t0": t0,
        "logs": logs,
        "kills": kills,
        "injected": injected,
        "ready_s": ready_s,
        "rss_warm": rss_warm,
        "rss_end": rss_end,
        "injections": injections,
        "inject_failures": failures,
        "health": health,
    }


@dataclass(frozen=True)
class Windows:
    """The recovery windows: [start, start + startup_s] and [kill, kill + recovery_s] (monotonic s)."""

    start: float
    startup_s: float
    kills: tuple[float, ...]
    recovery_s: float

    def spans(self) -> list[tuple[float, float]]:
        return [(self.start, self.start + self.startup_s)] + [(k, k + self.recovery_s) for k in self.kills]

    def overlaps(self, a: float, b: float) -> bool:
        """Whether [a, b] meets a window."""
        return any(a <= hi and lo <= b for lo, hi in self.spans())

    def since_kill(self, t: float) -> float | None:
        """Seconds since the last kill at or before t (None before the first)."""
        return min((t - k for k in self.kills if k <= t), default=None)


def missed(log: ClientLog, injected: list[float], windows: Windows) -> tuple[int, int, int]:
    """(frames missed, of them just after an injection (1 s), in a recovery window), a missed frame
    placed at the receive time of the frame after it."""
    total = after_inject = in_window = 0
    for (s0, s1), t in zip(zip(log.seqs, log.seqs[1:], strict=False), log.times[1:], strict=False):
        n = s1 - s0 - 1
        if n <= 0:
            continue
        total += n
        after_inject += n * any(i <= t <= i + 1.0 for i in injected)
        in_window += n * windows.overlaps(t, t)
    return total, after_inject, in_window


@dataclass(frozen=True, order=True)
class Gap:
    received_s: float = 0.0  # between two frames' arrivals at a client
    published_s: float = 0.0  # between the same two frames' publication by the server
    at_s: float = 0.0  # arrival of the later one, since the stream's first frame


def client_gaps(log: ClientLog, start: float) -> list[tuple[float, float, Gap]]:
    """(arrival of the earlier frame, of the later one, the gap) for each pair of frames in a row. A
    gap the server's publication times share was the frame loop's; one they do not was delivery's
    (event loop, sockets, this client process)."""
    return [
        (a, b, Gap(b - a, log.published[k] - log.published[k - 1], b - start))
        for k, (a, b) in enumerate(zip(log.times, log.times[1:], strict=False), start=1)
    ]


def split_gaps(gaps: list[tuple[float, float, Gap]], windows: Windows) -> tuple[Gap, Gap]:
    """(largest gap outside the recovery windows, largest inside them); a gap that reaches into a
    window counts as inside."""
    outside = inside = Gap()
    for a, b, gap in gaps:
        if windows.overlaps(a, b):
            inside = max(inside, gap)
        else:
            outside = max(outside, gap)
    return outside, inside


def over_limit(gaps: list[tuple[float, float, Gap]], windows: Windows, limit_s: float) -> tuple[int, int]:
    """(gaps over limit_s outside the windows, of them the frame loop's: published as far apart)."""
    late = [g for a, b, g in gaps if g.received_s > limit_s and not windows.overlaps(a, b)]
    return len(late), sum(g.published_s > limit_s for g in late)


PROFILE_BINS_S = (0, 1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30)


def gap_profile(gaps: list[tuple[float, float, Gap]], since) -> list[float]:
    """Max gap (s) per PROFILE_BINS_S bin of `since(arrival)` (None: not counted); 0 where none."""
    worst = [0.0] * (len(PROFILE_BINS_S) - 1)
    for _, b, gap in gaps:
        t = since(b)
        for i, (lo, hi) in enumerate(zip(PROFILE_BINS_S, PROFILE_BINS_S[1:], strict=False)):
            if t is not None and lo <= t < hi:
                worst[i] = max(worst[i], gap.received_s)
    return worst


def print_profile(label: str, worst: list[float]) -> None:
    bins = zip(PROFILE_BINS_S, PROFILE_BINS_S[1:], strict=False)
    print(f"  {label}: " + ", ".join(f"{lo}-{hi} s {1000 * w:.0f}" for (lo, hi), w in zip(bins, worst, strict=True)))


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
    ap.add_argument(
        "--startup-s",
        type=float,
        default=10.0,
        help="recovery window from the stream's first frame (docs/INTERFACES.md)",
    )
    ap.add_argument("--recovery-s", type=float, default=10.0, help="recovery window after each worker kill")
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
    windows = Windows(result["t0"], args.startup_s, tuple(kills), args.recovery_s)
    delivered = [len(set(log.seqs)) / (max(log.seqs) - min(log.seqs) + 1) for log in logs if log.seqs]
    gaps = [client_gaps(log, result["t0"]) for log in logs]
    gap_out, gap_in = (max(g) for g in zip(*(split_gaps(g, windows) for g in gaps), strict=True))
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
    miss = [missed(log, result["injected"], windows) for log in logs]
    print(
        f"frames missed per client: max {max(m[0] for m in miss)}, of them within 1 s after an injection "
        f"{max(m[1] for m in miss)}, in a recovery window {max(m[2] for m in miss)}"
    )
    print(f"frames the hub skipped (a client's queue full, oldest dropped): {h['skipped']} over all clients")
    print(
        f"max gap outside the recovery windows (the first {args.startup_s:g} s, {args.recovery_s:g} s after each "
        f"kill): {1000 * gap_out.received_s:.0f} ms (goal <= {1000 * GAP_LIMIT_S:.0f} ms; at {gap_out.at_s:.1f} s, "
        f"the two frames published {1000 * gap_out.published_s:.0f} ms apart); "
        f"inside them: {1000 * gap_in.received_s:.0f} ms "
        f"(at {gap_in.at_s:.1f} s, published {1000 * gap_in.published_s:.0f} ms apart)"
    )
    n_over, n_loop = (sum(x) for x in zip(*(over_limit(g, windows, GAP_LIMIT_S) for g in gaps), strict=True))
    print(
        f"gaps over {1000 * GAP_LIMIT_S:.0f} ms outside the windows, all clients: {n_over} (published as far apart, "
        f"the frame loop's: {n_loop}; the others: delivery)"
    )
    ready = result["ready_s"]
    print(
        f"recovered (exact envelope, worker up, no fault): {ready[0]:.1f} s after the first frame (window "
        f"{args.startup_s:g} s); after the kills "
        + (", ".join(f"{r:.1f}" for r in ready[1:]) or "-")
        + f" s (window {args.recovery_s:g} s)"
        if ready
        else "never recovered from the start-up"
    )
    print(f"server rate at the end: {h['frame_rate_hz']} Hz, status {h['status']}")
    print(
        f"RSS of the server process: {warm / mb:.1f} MB after the {args.warmup_s:g} s warm-up, {end / mb:.1f} MB "
        f"at the end: growth {(end - warm) / mb:+.1f} MB (goal <= 10 MB); children {warm_children / mb:.1f} -> "
        f"{end_children / mb:.1f} MB"
    )
    print(f"orphans 5 s after SIGTERM: {len(orphans)} {orphans or ''}")
    all_gaps = [g for per_client in gaps for g in per_client]
    print("gap profile, max gap in ms at a client by seconds since:")
    print_profile("the first frame", gap_profile(all_gaps, lambda t: t - result["t0"]))
    after_start = [g for g in all_gaps if g[0] > result["t0"] + args.startup_s]
    print_profile("the last kill (after the start-up window)", gap_profile(after_start, windows.since_kill))
    print(f"server log: {err.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
