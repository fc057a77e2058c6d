"""Supervised runtime (issue 17, item 1): a worker killed while idle, a frame computation that
fails, a frame loop that stalls, and the back-off between restarts. In-process runtimes with their
threads, frames collected from `publish`."""

from __future__ import annotations

import logging
import os
import re
import signal
import threading
import time

import pytest

from core.backoff import Backoff
from core.scenario import validate_event
from server.runtime import Runtime, RuntimeConfig

ICE = {"kind": "aero_scale", "lift": 0.9, "drag": 1.1}
# Issue 17: a fault shows on the stream within 1 s. That is a real-time requirement, so it is
# judged in wall time, on the server's publish instants (Recorder), not on this test's waits.
SHOWN_WITHIN_S = 1.0
LIVENESS_S = 10.0  # how long a wait for frames that keep coming may take; a timeout, not a verdict


class Recorder:
    """publish(): (monotonic time, frame) of every frame. The runtime calls publish from its
    publishing thread under its publish lock, so the time is the server's own publish instant."""

    def __init__(self):
        self.frames: list[tuple[float, dict]] = []
        self._lock = threading.Lock()

    def __call__(self, frame: dict, text: str) -> None:
        with self._lock:
            self.frames.append((time.monotonic(), frame))

    def since(self, t: float) -> list[dict]:
        with self._lock:
            return [f for at, f in self.frames if at >= t]

    def wait(self, predicate, timeout_s: float, since: float = 0.0) -> tuple[float, dict]:
        deadline = time.monotonic() + timeout_s
        seen = 0
        while True:
            with self._lock:
                new = [(at, f) for at, f in self.frames[seen:] if at >= since]
                seen = len(self.frames)
            for at, f in new:
                if predicate(f):
                    return at, f
            assert time.monotonic() < deadline, f"no matching frame within {timeout_s} s; last {self.frames[-1:]}"
            time.sleep(0.02)

    def published_within(self, t: float, span_s: float) -> list[dict]:
        """The frames published in [t, t + span_s), once one has been published after that span:
        a frame count over the server's publish instants, whatever this test's own waits took."""
        self.wait(lambda f: True, LIVENESS_S, since=t + span_s)
        with self._lock:
            return [f for at, f in self.frames if t <= at < t + span_s]


@pytest.fixture
def runtime_of(tmp_path):
    """runtime_of(**config) -> a started Runtime in oracle mode without a value database."""
    made = []

    def make(**kw):
        rec = Recorder()
        cfg = RuntimeConfig(
            **{"mode": "oracle", "build_database": False, "value_db_path": str(tmp_path / "none.npz"), **kw}
        )
        rt = Runtime(cfg, publish=rec)
        rt.start()
        made.append(rt)
        return rt, rec

    yield make
    for rt in made:
        rt.stop()


def test_backoff_doubles_up_to_its_cap_and_starts_over_after_a_success():
    b = Backoff(initial_s=0.5, max_s=3.0)
    assert [b.failed() for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    b.succeeded()
    assert b.failed() == 0.5


def test_worker_killed_while_idle_shows_within_1s_and_the_stream_recovers(runtime_of):
    """The failure of issue 17 item 1: SIGKILL the idle exact-solve worker, then inject. Before the
    supervision no frame was sent again (the submit raised BrokenProcessPool at every tick)."""
    rt, rec = runtime_of(exact_solve=True)
    rec.wait(lambda f: f["status"] == "ok" and f["envelope_source"] == "exact", 240.0)
    deadline = time.monotonic() + 60.0
    while rt.envelopes.worker_pid is None or rt.envelopes.solving:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    old_pid = rt.envelopes.worker_pid
    killed = time.monotonic()
    os.kill(old_pid, signal.SIGKILL)
    at, degraded = rec.wait(lambda f: f["status"] == "degraded", 5.0, since=killed)
    assert at - killed <= SHOWN_WITHIN_S
    assert any("exact-solve worker died" in r for r in degraded["status_reasons"])
    time.sleep(0.3)
    rt.inject(validate_event(ICE))
    injected = time.monotonic()
    after = rec.published_within(injected, 1.0)
    assert len(after) >= 15  # the stream goes on (25 Hz, loaded machine)
    assert after[-1]["scenario"]["events_count"] == 1
    assert rt.health()["faults"].get("exact-solve worker", "").startswith("exact-solve worker died")

    # a new worker, then the exact envelope for the iced estimate, and status ok again
    rec.wait(
        lambda f: f["status"] == "ok" and f["envelope_source"] == "exact" and f["envelope_age_s"] == 0.0,
        120.0,
        since=injected,
    )
    h = rt.health()
    assert h["worker_pid"] not in (None, old_pid) and h["worker_restarts"] == 1
    assert h["status"] == "ok" and h["faults"] == {} and h["frame_rate_hz"] >= 20.0
    assert rt.limits_answer()["status"] == "ok"


def test_a_failing_frame_computation_is_published_as_failed_and_logged_once(runtime_of, caplog):
    rt, rec = runtime_of(exact_solve=False)
    rec.wait(lambda f: True, 30.0)
    real = rt.compute_frame

    def broken(now):
        raise RuntimeError("boom")

    caplog.set_level(logging.ERROR, logger="sfe.runtime")
    rt.compute_frame = broken
    t0 = time.monotonic()
    at, frame = rec.wait(lambda f: "frame computation failed (boom)" in f["status_reasons"], 5.0, since=t0)
    assert at - t0 <= SHOWN_WITHIN_S and frame["status"] == "failed"
    assert frame["speed_tape"] == frame["vs_tape"] == {"amber": [], "red": []} and frame["bank"]["phi_max_deg"] is None
    later = rec.published_within(at, 1.0)
    assert len(later) >= 15  # still at the frame rate
    # each re-published frame names the fault once (it re-publishes the last frame, which has it)
    assert all(f["status_reasons"].count("frame computation failed (boom)") == 1 for f in later)
    assert sum("frame computation failed" in r.getMessage() for r in caplog.records) == 1
    rt.compute_frame = real
    t1 = time.monotonic()
    rec.wait(lambda f: not any("frame computation" in r for r in f["status_reasons"]), 5.0, since=t1)
    assert "frame" not in rt.health()["faults"]


def test_watchdog_turns_a_stalled_frame_loop_into_failed_everywhere(runtime_of):
    rt, rec = runtime_of(exact_solve=False)
    rec.wait(lambda f: True, 30.0)
    time.sleep(0.5)
    assert rt.health()["status"] != "failed" and rt.health()["frame_age_s"] < 0.5
    release = threading.Event()
    real = rt.compute_frame

    def stuck(now):
        release.wait(30.0)
        return real(now)

    rt.compute_frame = stuck
    t0 = time.monotonic()
    at, frame = rec.wait(lambda f: any("frame loop stalled" in r for r in f["status_reasons"]), 5.0, since=t0)
    # the server's own measure: the watchdog's age of the last loop frame, on its monotonic clock
    (age_s,) = (float(m[1]) for r in frame["status_reasons"] if (m := re.search(r"no new frame for ([\d.]+) s", r)))
    assert rt.config.stale_after_s <= age_s <= rt.config.stale_after_s + SHOWN_WITHIN_S and frame["status"] == "failed"
    time.sleep(1.0)
    h = rt.health()
    assert h["status"] == "failed" and h["frame_age_s"] > 1.5 and h["frame_rate_hz"] < 20.0
    answer = rt.limits_answer()
    assert answer["status"] == "failed" and answer["frame_age_s"] > 1.5
    assert any("frame loop stalled" in r for r in answer["status_reasons"])
    rt.compute_frame = real
    release.set()
    t1 = time.monotonic()
    rec.wait(lambda f: not any("stalled" in r for r in f["status_reasons"]), 5.0, since=t1)
    time.sleep(0.3)
    assert rt.health()["frame_age_s"] < 0.5 and rt.limits_answer()["frame_age_s"] < 0.5


def test_a_failed_database_build_shows_and_is_retried_after_the_back_off(runtime_of, monkeypatch):
    import subprocess
    import sys

    import server.runtime
    from server.database_build import DatabaseBuild

    starts: list[float] = []

    class FailingBuild(DatabaseBuild):
        def __init__(self, path):
            self.path = path
            self.proc = subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"])
            starts.append(time.monotonic())

    monkeypatch.setattr(server.runtime, "DatabaseBuild", FailingBuild)
    rt, rec = runtime_of(exact_solve=False, build_database=True, database_retry_s=1.0)
    deadline = time.monotonic() + 5.0  # without exact solves the build starts at the first frame
    while not starts and time.monotonic() < deadline:
        time.sleep(0.02)
    assert len(starts) == 1
    rt._db_build.proc.wait()
    exited = time.monotonic()
    at, frame = rec.wait(
        lambda f: any("value database build failed (exit 3)" in r for r in f["status_reasons"]), 5.0, since=starts[0]
    )
    assert at - exited <= SHOWN_WITHIN_S and any("retrying in 1 s" in r for r in frame["status_reasons"])
    rec.wait(lambda f: any("retrying in 2 s" in r for r in f["status_reasons"]), 10.0, since=at)
    assert len(starts) == 2 and starts[1] - at >= 0.9  # retried after the 1 s back-off, not at once


def test_a_failing_identification_shows_and_restarts_with_a_fresh_identifier(runtime_of, monkeypatch):
    from core.identification import OnlineIdentifier

    created, raised = [], []
    real_init = OnlineIdentifier.__init__

    def init(self, *args, **kw):
        real_init(self, *args, **kw)
        created.append(self)

    def broken(self):
        raised.append(time.monotonic())
        raise RuntimeError("singular")

    monkeypatch.setattr(OnlineIdentifier, "__init__", init)
    monkeypatch.setattr(OnlineIdentifier, "update", broken)
    rt, rec = runtime_of(exact_solve=False, mode="identified", identification_period_s=0.2)
    at, frame = rec.wait(lambda f: any("identification failed (singular)" in r for r in f["status_reasons"]), 5.0)
    assert at - raised[0] <= SHOWN_WITHIN_S  # from the failure itself: the runtime's start-up is not its latency
    assert len(created) >= 2 and rt.identifier is created[-1]
    assert rt.health()["faults"]["identification"].startswith("identification failed (singular)")
