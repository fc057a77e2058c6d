"""The display server's loop: fly the simulated aircraft, estimate, and publish PFD limits.

Three threads and one worker process, so that no heavy numerics ever run on the asyncio event loop:

* simulator thread: steps `core.rcam.truth.simulator.Simulator` at its own rate (100 Hz of simulated time),
  paced to wall time times `speed` (real time by default);
* identification thread (identified mode only): feeds sensor samples to
  `core.identification.OnlineIdentifier` and updates the estimate;
* frame thread: at `frame_rate_hz` (>= 20 Hz) builds the current estimate (core.estimator.estimate),
  keeps the manoeuvring envelope current (core.estimator.envelope_manager) and turns both into the
  `limits` frame (core.estimator.pipeline; docs/limits.schema.json), handed to `publish` (the
  WebSocket hub) with the stream's `seq` and `wall_time_s` in front;
* worker process (the envelope manager's): the exact reachability re-solve, swapped in when it is ready.

A missing or stale value database is built meanwhile in a low-priority child process
(server/database_build.py), started once the exact-solve kernels are compiled (the first exact
envelope; at once with exact solves off; at the latest `database_build_delay_s` after the start)
so that it neither competes with the first envelopes for the cores nor compiles them a second time.
The shown status is the per-frame status through core.estimator.status.StatusFilter (hysteresis).
"""
from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from core.condition import AircraftCondition
from core.estimator.envelope_manager import EnvelopeManager, EnvelopeRequest
from core.estimator.estimate import (
    Estimate,
    estimate_model,
    identified_estimate,
    oracle_estimate,
    unidentified_estimate,
)
from core.estimator.frame import LimitsFrame, rounded
from core.estimator.pipeline import FlightState, FrameSettings, limits_frame
from core.estimator.status import StatusFilter, StatusHold
from core.rcam.parameters import load_rcam
from core.scenario import Scenario, load_scenario
from server.database_build import DatabaseBuild

if TYPE_CHECKING:
    from core.identification import IdentificationResult

log = logging.getLogger("sfe.runtime")


@dataclass(frozen=True)
class RuntimeConfig:
    scenario: Scenario = field(default_factory=lambda: load_scenario("nominal"))
    mode: str = "oracle"                 # "oracle" | "identified"
    speed: float = 1.0                   # simulated seconds per wall second
    sim_rate_hz: float = 100.0
    frame_rate_hz: float = 25.0
    identification_period_s: float = 0.5
    identification_window_s: float = 30.0
    exact_solve: bool = True
    value_db_path: str | None = None     # None: core.rcam.database's default database
    build_database: bool = True          # build a missing or stale database in a background process
    seed: int = 0
    frame: FrameSettings = FrameSettings()   # status age limit and tape scales
    status_hold: StatusHold = StatusHold()   # how long a status condition holds before it is shown
    database_build_delay_s: float = 120.0    # start the build then at the latest (module docstring)


class Runtime:
    """Owns the simulator, the estimator and the frame publisher. Thread-safe commands:
    `start_scenario`, `inject`, `reset`; frames go to `publish(frame_dict, frame_json)`."""

    def __init__(self, config: RuntimeConfig, publish: Callable[[dict, str], None]):
        self.config = config
        self.publish = publish
        self.params = load_rcam()
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._threads: list[threading.Thread] = []
        self._samples: deque = deque(maxlen=10000)
        self._ident_result: IdentificationResult | None = None
        self.mode = config.mode
        self.seq = 0
        self.frames_published = 0
        self._frame_times: deque = deque(maxlen=50)
        self._step_times: deque = deque(maxlen=50)
        self._db_build: DatabaseBuild | None = None
        self._db_build_pending: str | None = None   # path to build once the first envelope is up
        self._started = time.monotonic()
        self.status_filter = StatusFilter(config.status_hold)
        self.envelopes = self._envelope_manager()
        self.envelopes.start_coarse()   # its worker starts up while the simulator's kernels load or compile
        log.info("truth simulator: loading its kernels (compiled the first time on a machine)")
        t0 = time.perf_counter()
        self._new_simulator(config.scenario)
        log.info("truth simulator ready in %.1f s", time.perf_counter() - t0)

    # -- set-up
    def _envelope_manager(self) -> EnvelopeManager:
        """With the value database if a current one has been built, and the exact-solve grid: the
        database's, else core.rcam.envelope's product grid. A missing or stale database is built in a
        background process (minutes of solves, `DatabaseBuild`) and picked up when it is ready;
        until then envelopes come from exact solves alone."""
        from core.rcam import database as value_db
        from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V
        path = self.config.value_db_path or value_db.default_path()
        db: value_db.ValueDatabase | None
        try:
            db = value_db.ValueDatabase.load(path)
            problem = db.stale_reason()
        except (OSError, ValueError) as err:
            db, problem = None, str(err)
        if db is not None and problem is None:
            log.info("value database loaded from %s (%s conditions)", path, db.meta.get("conditions"))
            return EnvelopeManager(db, db.V, db.gamma, db.horizon_s, self.config.exact_solve, on_solved=self._wake.set)
        log.warning("no usable value database at %s (%s): envelopes come from exact solves until one is built",
                    path, problem)
        if self.config.build_database:
            self._db_build_pending = str(path)
        return EnvelopeManager(None, DEFAULT_V, DEFAULT_GAMMA, 5.0, self.config.exact_solve, on_solved=self._wake.set)

    def _poll_database_build(self) -> None:
        env = self.envelopes
        kernels_ready = env.exact_solves > 0 or not env.exact   # without exact solves nothing else compiles
        if self._db_build_pending is not None and (
                kernels_ready or time.monotonic() - self._started >= self.config.database_build_delay_s):
            self._db_build = DatabaseBuild(self._db_build_pending)
            self._db_build_pending = None
        build = self._db_build
        if build is None or not build.finished():
            return
        self._db_build = None
        db = build.result()
        if db is None:
            return
        if not (np.array_equal(db.V, self.envelopes.V) and np.array_equal(db.gamma, self.envelopes.gamma)):
            log.warning("background database %s has another (V, gamma) grid than the exact solves; not used",
                        build.path)
            return
        self.envelopes.db = db
        log.info("value database built in the background in %.0f s (%s conditions) and in use",
                 time.monotonic() - build.started, db.meta.get("conditions"))

    def _new_simulator(self, scenario: Scenario) -> None:
        from core.rcam.truth.simulator import Simulator
        sim = Simulator(scenario, seed=self.config.seed, rate_hz=self.config.sim_rate_hz)
        identifier = None
        if self.config.mode == "identified":
            from core.identification import OnlineIdentifier
            identifier = OnlineIdentifier(self.params, window_s=self.config.identification_window_s,
                                          rate_hz=self.config.sim_rate_hz)
        with self._lock:
            self.sim, self.scenario, self.identifier = sim, scenario, identifier
            self._ident_result = None
            self._samples.clear()
            self._anchor = (time.monotonic(), sim.t_s)
            self.status_filter.reset()

    def start(self) -> None:
        self._started = time.monotonic()
        self.envelopes.start()
        targets = [self._sim_loop, self._frame_loop]
        if self.mode == "identified":
            targets.append(self._identification_loop)
        for target in targets:
            t = threading.Thread(target=target, name=f"sfe-{target.__name__.strip('_')}", daemon=True)
            t.start()
            self._threads.append(t)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        for t in self._threads:
            t.join(timeout=5.0)
        self.envelopes.stop()
        if self._db_build is not None:
            self._db_build.cancel()

    # -- commands (any thread)
    def start_scenario(self, scenario: Scenario) -> None:
        self._new_simulator(scenario)
        self._wake.set()

    def reset(self) -> None:
        self.start_scenario(load_scenario("nominal"))

    def inject(self, event) -> None:
        with self._lock:
            self.sim.apply_event(event)
        self._wake.set()

    # -- threads
    def _sim_loop(self) -> None:
        rate, speed = self.config.sim_rate_hz, self.config.speed
        max_steps = max(1, int(rate * speed * 0.25))   # fall behind by at most 0.25 s, then re-anchor
        while not self._stop.is_set():
            t0 = time.perf_counter()
            with self._lock:
                wall0, sim0 = self._anchor
                target = sim0 + (time.monotonic() - wall0) * speed
                n = int((target - self.sim.t_s) * rate)
                if n > max_steps:
                    log.warning("simulator %.2f s behind wall time; re-anchoring", n / rate)
                    n = max_steps
                    self._anchor = (time.monotonic(), self.sim.t_s + n / rate)
                try:
                    for _ in range(max(n, 0)):
                        self.sim.step(1)
                        if self.identifier is not None:
                            sample = self.sim.sensors()
                            if sample is not None:
                                self._samples.append(sample)
                except Exception:
                    log.exception("simulator step failed; the scenario stays where it is")
                    self._stop.wait(0.5)
            if n > 0:
                self._step_times.append((time.monotonic(), n, time.perf_counter() - t0))
            self._stop.wait(0.01)

    def _identification_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                identifier = self.identifier
                samples = list(self._samples)
                self._samples.clear()
            if identifier is not None:
                try:
                    for s in samples:
                        identifier.add(s)
                    result = identifier.update()
                    with self._lock:
                        if self.identifier is identifier:
                            self._ident_result = result
                except ValueError as err:       # too few samples in the window yet
                    log.debug("identification: %s", err)
                except Exception:
                    log.exception("identification update failed; keeping the previous estimate")
            self._stop.wait(self.config.identification_period_s)

    def _frame_loop(self) -> None:
        period = 1.0 / self.config.frame_rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            self._wake.wait(max(0.0, next_t - time.monotonic()))
            self._wake.clear()
            if self._stop.is_set():
                break
            now = time.monotonic()
            # Keep the cadence, but a late frame does not pull the next one closer than half a
            # period: a burst would overwrite the clients' latest-frame slots before they are sent.
            # A command's wake-up frame restarts the cadence.
            late = now >= next_t
            next_t = next_t + period if late and next_t + period - now >= 0.5 * period else now + period
            try:
                self._poll_database_build()
                frame = self.compute_frame(now)
            except Exception:  # never kill the loop; the frame says what happened
                log.exception("frame computation failed")
                continue
            self.seq += 1
            wire = frame.model_copy(update={"seq": self.seq, "wall_time_s": round(time.time(), 4)}).to_wire()
            self.frames_published += 1
            self._frame_times.append(now)
            self.publish(wire, json.dumps(wire, allow_nan=False))

    # -- one frame
    def _estimate(self, truth_condition: AircraftCondition) -> Estimate:
        if self.mode == "identified":
            result = self._ident_result
            if result is not None:
                return identified_estimate(self.params, truth_condition, result)
            return unidentified_estimate(self.params, truth_condition)
        return oracle_estimate(self.params, truth_condition)

    def compute_frame(self, now: float) -> LimitsFrame:
        with self._lock:
            truth = self.sim.truth()
            truth_cond = self.sim.condition()
            t_s = self.sim.t_s
            scenario = self.scenario
            events = list(self.sim.events_applied)
        frame = self.frame_for(now, FlightState.from_truth(truth), truth_cond, t_s, scenario.name, events)
        status, reasons = self.status_filter(frame.status, frame.status_reasons, now)
        return frame.model_copy(update={"status": status, "status_reasons": reasons})

    def frame_for(self, now: float, state: FlightState, truth_condition: AircraftCondition, t_s: float,
                  scenario_name: str, events_applied: list) -> LimitsFrame:
        """The frame for one state of the aircraft: the current estimate, the envelope kept current
        for it, and core.estimator.pipeline.limits_frame. Frame thread only (the envelope manager)."""
        est = self._estimate(truth_condition)
        model = estimate_model(self.params, est, state.altitude_m)
        self.envelopes.update(EnvelopeRequest(model=model, condition=est.condition, phi=state.phi_rad,
                                              beta=state.beta_rad, sigma=est.sigma, altitude_m=state.altitude_m), now)
        return limits_frame(t_s=t_s, state=state, estimate=est, model=model, envelope=self.envelopes.view(now),
                            bank_amber_rad=self.params.bank_amber, scenario_name=scenario_name,
                            events_applied=events_applied, settings=self.config.frame)

    # -- health
    def health(self) -> dict:
        frames = list(self._frame_times)
        steps = list(self._step_times)
        frame_rate = (len(frames) - 1) / (frames[-1] - frames[0]) if len(frames) > 1 and frames[-1] > frames[0] else 0.0
        sim_rate = (sum(n for _, n, _ in steps[1:]) / (steps[-1][0] - steps[0][0])
                    if len(steps) > 1 and steps[-1][0] > steps[0][0] else 0.0)
        env = self.envelopes
        return {"mode": self.mode, "speed": self.config.speed, "sim_t_s": round(self.sim.t_s, 3),
                "scenario": self.scenario.name, "frame_rate_hz": round(frame_rate, 2),
                "sim_rate_hz": round(sim_rate, 1), "frames_published": self.frames_published,
                "envelope_source": None if env.shown is None else env.shown.source,
                "last_exact_solve_s": rounded(env.last_exact_solve_s), "last_database_s": rounded(env.last_database_s),
                "exact_solves": env.exact_solves, "exact_solving": env.solving,
                "value_database": env.db is not None, "problems": dict(env.problems),
                "status_changes": self.status_filter.changes,
                "database_build": ("pending" if self._db_build_pending is not None
                                   else "running" if self._db_build is not None else None)}
