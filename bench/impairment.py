"""Benchmark of the seconds after an impairment (issue 15, "What it must show").

    python bench/impairment.py [--speed 1] [--quick] [--case NAME ...] [--settle-s 30] [--json FILE]
                               [--frames FILE]

Flies each case below on a running `sfe serve` (a subprocess on a free loopback port, one in
`identified` and one in `oracle` mode, both with the server's seed (RuntimeConfig.seed, the same
for every scenario start), --speed times real time), each case an
inline scenario started with POST /api/scenario, and records every frame of `WS /ws/pfd`. Per case,
in simulated seconds after the event (`t_event`; a ramp ends at `t_end`):

* detect: the first identified frame whose reasons say that the aircraft or its sensors changed:
  `identification adapting` (the aerodynamics) or the air-data monitor's `airspeed suspect` (a
  sensor fault, core/estimator/air_data.py);
* degraded: the first identified frame with status `degraded`;
* 3 kt: from when on the identified low- and high-speed red limits stay within 3 kt of the
  reference (the first frame after which no frame leaves it);
* in 3 kt: the share of identified frames from t_end + 3 s on within those 3 kt (where '3 kt' finds
  no such time: how close it came);
* ok: the first `ok` frame after the degraded one;
* optimistic: seconds of identified `ok` frames whose envelope allows a speed more than 5 kt beyond
  the reference's (low-speed red limit below it, or high-speed red limit above it);
* optim fp: seconds of identified `ok` frames whose envelope allows a flight path more than 1 deg
  steeper than the reference's (the vertical-speed tape's red limits as flight-path angles
  asin(VS / V) at the frame's true airspeed: the lower one below the reference's, or the upper one
  above it);
* oracle degraded / ok: the same two times in oracle mode (the envelope's own lag).

Reference (issue 15): the oracle's limit at the same simulated time plus the steady
identified-minus-oracle offset, measured over [t_event - 10, t_event - 1] s before the event and
over the last 10 s of the run after it (the truth's effective model differs from Table 1's by the
tail term), the offset switching at a step and interpolated linearly across a ramp.
Goals: detect <= 1 s, 3 kt <= 3 s after t_end, optimistic and optim fp 0 s.

Times are in simulated seconds; frames arrive every `speed / frame_rate_hz` simulated seconds
(0.04 s at the default real time, 0.1 s at 2x), and an exact re-solve's or an identification
update's wall time counts `speed` times over in simulated time: the product flies at 1x, faster
runs (tests/server/test_server_modes.py: 2x, for the suite's budget) measure a slower system.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np
from websockets.sync.client import connect

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # this checkout's core, as the server subprocess (cwd REPO) uses

from core.atmosphere import FPM_PER_MPS  # noqa: E402
from core.estimator.air_data import AIRSPEED_SUSPECT  # noqa: E402
from core.estimator.pipeline import IDENTIFICATION_ADAPTING  # noqa: E402
from core.scenario import load_scenario  # noqa: E402

START_S = 180.0  # server start-up, first envelope included (cold caches on a shared machine)
PRE_WINDOW_S = (10.0, 1.0)  # pre-event offset over [t_event - 10, t_event - 1] s
POST_WINDOW_S = 10.0  # settled offset over the run's last 10 s
WITHIN_KT = 3.0
OPTIMISTIC_KT = 5.0
OPTIMISTIC_DEG = 1.0
DETECTIONS = (IDENTIFICATION_ADAPTING, AIRSPEED_SUSPECT)  # status reasons that say a change was seen


@dataclass(frozen=True)
class Case:
    name: str
    base: str  # the shipped scenario it is built from
    event_index: int  # which of its events the times count from
    ramp_s: float | None = None  # overrides the event's ramp (0: a step)


CASES = (
    Case("icing_step", "icing", 0, ramp_s=0.0),
    Case("icing_ramp", "icing", 0),
    Case("icing_stall", "icing_stall", 1),
    Case("stabilizer_-8", "stab_misalignment_8", 1),
    Case("thrust_50", "thrust_limit_50", 0),
    Case("airspeed_bias", "airspeed_bias", 0),
)
QUICK = ("icing_step", "airspeed_bias")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def inline_scenario(case: Case, settle_s: float) -> tuple[dict, float, float]:
    """(the scenario as POST /api/scenario takes it, t_event, t_end of its ramp)."""
    sc = load_scenario(case.base).model_dump(mode="json", exclude_none=True)
    ev = sc["events"][case.event_index]
    if case.ramp_s is not None:
        ev["ramp_s"] = case.ramp_s
    t_event = ev["at_s"]
    t_end = t_event + ev.get("ramp_s", 0.0)
    sc.update(name=f"bench_{case.name}".replace("-", "m"), duration_s=t_end + settle_s + 5.0)
    return sc, t_event, t_end


class Server:
    def __init__(self, mode: str, speed: float):
        self.port = free_port()
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "server.cli",
                "serve",
                "--port",
                str(self.port),
                "--mode",
                mode,
                "--speed",
                str(speed),
                "--no-db-build",
                "--no-viewer",
                "--log-level",
                "warning",
            ],
            cwd=REPO,
            start_new_session=True,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        self.http = httpx.Client(base_url=f"http://127.0.0.1:{self.port}", timeout=30.0, trust_env=False)
        deadline = time.monotonic() + START_S
        while True:
            if self.proc.poll() is not None:
                self.log.seek(0)
                raise RuntimeError(f"sfe serve exited: {self.log.read().decode(errors='replace')[-2000:]}")
            if time.monotonic() > deadline:
                raise RuntimeError("sfe serve showed no envelope in time")
            try:
                r = self.http.get("/api/limits")
                if r.status_code == 200 and r.json()["envelope_source"] is not None:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.5)

    def fly(self, scenario: dict, t_stop: float) -> list[dict]:
        """Every frame of the scenario from its start to t_stop (simulated)."""
        frames: list[dict] = []
        with connect(f"ws://127.0.0.1:{self.port}/ws/pfd", proxy=None, max_size=None) as ws:
            r = self.http.post("/api/scenario", json={"scenario": scenario})
            r.raise_for_status()
            while True:
                f = json.loads(ws.recv(timeout=60.0))
                if f["scenario"]["name"] != scenario["name"] or (frames and f["t_s"] < frames[-1]["t_s"]):
                    continue
                frames.append(f)
                if f["t_s"] >= t_stop:
                    return frames

    def stop(self) -> None:
        self.http.close()
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.log.close()


def red_limits(frame: dict, tape: str = "speed_tape", reading: str = "ias_kt") -> tuple[float, float]:
    """(lower red limit, upper red limit) of a tape around the shown reading (IAS kt on the speed
    tape, VS fpm on the vertical-speed tape); NaN where the tape has none (status failed: no bands)."""
    now, red = frame["state"][reading], frame[tape]["red"]
    below = [b[1] for b in red if b[1] is not None and b[1] <= now]
    above = [b[0] for b in red if b[0] is not None and b[0] >= now]
    return (max(below) if below else math.nan), (min(above) if above else math.nan)


def flight_path_limits(frame: dict) -> tuple[float, float]:
    """The vertical-speed tape's red limits as flight-path angles (deg) at the frame's airspeed."""
    v_fpm = frame["state"]["tas_mps"] * FPM_PER_MPS
    return tuple(
        math.degrees(math.asin(max(-1.0, min(1.0, x / v_fpm)))) for x in red_limits(frame, "vs_tape", "vs_fpm")
    )


@dataclass(frozen=True)
class Series:
    t: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    status: list[str]
    detected: np.ndarray  # the frame says the aircraft or its sensors changed (module docstring)
    fp_lo: np.ndarray  # flight-path limits, deg
    fp_hi: np.ndarray

    @classmethod
    def of(cls, frames: list[dict]) -> Series:
        lim = np.array([red_limits(f) for f in frames])
        fp = np.array([flight_path_limits(f) for f in frames])
        return cls(
            t=np.array([f["t_s"] for f in frames]),
            lo=lim[:, 0],
            hi=lim[:, 1],
            fp_lo=fp[:, 0],
            fp_hi=fp[:, 1],
            status=[f["status"] for f in frames],
            detected=np.array([any(r.startswith(DETECTIONS) for r in f["status_reasons"]) for f in frames]),
        )


def reference(ident_x: np.ndarray, oracle_x: np.ndarray, t: np.ndarray, t_event: float, share: np.ndarray):
    """The oracle's limit plus the steady identified-minus-oracle offset (module docstring):
    (reference, offset before, offset after)."""

    def offset(lo: float, hi: float) -> float:
        sel = (t >= lo) & (t <= hi)
        return float(np.nanmedian(ident_x[sel] - oracle_x[sel]))

    pre = offset(t_event - PRE_WINDOW_S[0], t_event - PRE_WINDOW_S[1])
    post = offset(t[-1] - POST_WINDOW_S, t[-1])
    return oracle_x + pre + share * (post - pre), pre, post


def first(t: np.ndarray, mask: np.ndarray, after: float) -> float:
    hits = t[mask & (t >= after)]
    return float(hits[0]) if hits.size else math.nan


def measure(ident: Series, oracle: Series, t_event: float, t_end: float) -> dict:
    share = (
        np.clip((ident.t - t_event) / (t_end - t_event), 0.0, 1.0)
        if t_end > t_event
        else (ident.t >= t_event).astype(float)
    )
    ref_lo, ref_hi, ref_fp_lo, ref_fp_hi = (
        reference(getattr(ident, x), np.interp(ident.t, oracle.t, getattr(oracle, x)), ident.t, t_event, share)
        for x in ("lo", "hi", "fp_lo", "fp_hi")
    )
    pre, post = (ref_lo[1], ref_hi[1]), (ref_lo[2], ref_hi[2])
    ref_lo, ref_hi, ref_fp_lo, ref_fp_hi = ref_lo[0], ref_hi[0], ref_fp_lo[0], ref_fp_hi[0]
    within = (np.abs(ident.lo - ref_lo) <= WITHIN_KT) & (np.abs(ident.hi - ref_hi) <= WITHIN_KT)
    # a frame stamped t_event shows the state before the event's first step (the simulator applies
    # an event at the start of the step from at_s): the event's frames are those after it
    after = ident.t > t_event
    outside = np.flatnonzero(after & ~within)
    settled = (
        ident.t[outside[-1] + 1]
        if outside.size and outside[-1] + 1 < ident.t.size
        else (t_event if not outside.size else math.nan)
    )
    ok = np.array([s == "ok" for s in ident.status])
    degraded = np.array([s == "degraded" for s in ident.status])
    optimistic = ok & after & ((ident.lo < ref_lo - OPTIMISTIC_KT) | (ident.hi > ref_hi + OPTIMISTIC_KT))
    optimistic_fp = (
        ok & after & ((ident.fp_lo < ref_fp_lo - OPTIMISTIC_DEG) | (ident.fp_hi > ref_fp_hi + OPTIMISTIC_DEG))
    )
    t_degraded = first(ident.t, degraded, t_event)
    t_detect = first(ident.t, ident.detected, t_event)
    # optimistic frames once the data have shown the change (a data-driven detector cannot flag the
    # frames between the event and the screen of the first block that holds it: 0.05 s of data plus
    # up to one screen period)
    late = ident.t >= t_detect if math.isfinite(t_detect) else after
    o_ok = np.array([s == "ok" for s in oracle.status])
    o_degraded = np.array([s == "degraded" for s in oracle.status])
    o_t_degraded = first(oracle.t, o_degraded, t_event)
    dt = float(np.median(np.diff(ident.t)))
    return {
        "detect": t_detect - t_event,
        "degraded": t_degraded - t_event,
        "within_3kt": settled - t_event,
        "within_after_end": settled - t_end,
        "within_share": float(within[ident.t >= t_end + 3.0].mean()),
        "ok": first(ident.t, ok, t_degraded) - t_event if math.isfinite(t_degraded) else math.nan,
        "optimistic_s": float(optimistic.sum()) * dt,
        "optimistic_fp_s": float(optimistic_fp.sum()) * dt,
        "optimistic_after_detect_s": float(((optimistic | optimistic_fp) & late).sum()) * dt,
        "oracle_degraded": o_t_degraded - t_event,
        "oracle_ok": first(oracle.t, o_ok, o_t_degraded) - t_event if math.isfinite(o_t_degraded) else math.nan,
        "offset_pre_kt": pre,
        "offset_post_kt": post,
        "frame_dt_s": dt,
    }


def cell(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.1f}"


def table(rows: dict[str, dict]) -> str:
    head = (
        f"{'case':<15}{'detect':>8}{'degraded':>10}{'3 kt':>7}{'(-end)':>8}{'in 3kt':>8}{'ok':>7}{'optim':>7}{'opt fp':>8}"
        f"{'or.deg':>8}{'or.ok':>7}   offset lo/hi pre -> post (kt)"
    )
    lines = [head, "-" * len(head)]
    for name, m in rows.items():
        lines.append(
            f"{name:<15}{cell(m['detect']):>8}{cell(m['degraded']):>10}{cell(m['within_3kt']):>7}"
            f"{cell(m['within_after_end']):>8}{m['within_share']:>8.0%}{cell(m['ok']):>7}{cell(m['optimistic_s']):>7}{cell(m['optimistic_fp_s']):>8}"
            f"{cell(m['oracle_degraded']):>8}{cell(m['oracle_ok']):>7}   "
            f"{m['offset_pre_kt'][0]:+.1f}/{m['offset_pre_kt'][1]:+.1f} -> "
            f"{m['offset_post_kt'][0]:+.1f}/{m['offset_post_kt'][1]:+.1f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per wall second (default 1: the product's)"
    )
    ap.add_argument("--settle-s", type=float, default=30.0, help="flown after the event's end (default 30 s)")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    ap.add_argument("--case", action="append", choices=[c.name for c in CASES], help="only this case (repeatable)")
    ap.add_argument("--json", type=Path, help="also write the measures to this file")
    ap.add_argument("--frames", type=Path, help="also write every recorded frame (per mode and case) to this file")
    args = ap.parse_args(argv)
    cases = [c for c in CASES if (not args.quick or c.name in QUICK) and (not args.case or c.name in args.case)]
    flown: dict[str, dict[str, Series]] = {c.name: {} for c in cases}
    recorded: dict[str, dict[str, list[dict]]] = {c.name: {} for c in cases}
    for mode in ("oracle", "identified"):
        server = Server(mode, args.speed)
        try:
            for case in cases:
                scenario, _, t_end = inline_scenario(case, args.settle_s)
                t0 = time.monotonic()
                recorded[case.name][mode] = server.fly(scenario, t_end + args.settle_s)
                flown[case.name][mode] = Series.of(recorded[case.name][mode])
                print(f"{mode:<10} {case.name:<15} flown in {time.monotonic() - t0:.0f} s", file=sys.stderr)
        finally:
            server.stop()
    rows = {}
    for case in cases:
        _, t_event, t_end = inline_scenario(case, args.settle_s)
        rows[case.name] = measure(flown[case.name]["identified"], flown[case.name]["oracle"], t_event, t_end)
    print(
        f"seconds after the event (simulated; speed {args.speed:g}x, frame every "
        f"{next(iter(rows.values()))['frame_dt_s']:.2f} s); 3 kt (-end): after the ramp's end"
    )
    print(table(rows))
    print("goals: detect <= 1 s, 3 kt (-end) <= 3 s, optim 0 s, opt fp 0 s")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    if args.frames:
        args.frames.write_text(json.dumps(recorded))


if __name__ == "__main__":
    main()
