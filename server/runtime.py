"""The display server's loop: fly the simulated aircraft, estimate, and publish PFD limits.

Four threads and one worker process, so that no heavy numerics ever run on the asyncio event loop:

* simulator thread: steps `core.rcam.truth.simulator.Simulator` at its own rate (100 Hz of simulated time),
  paced to wall time times `speed` (real time by default);
* identification thread (identified mode only): feeds sensor samples to
  `core.identification.OnlineIdentifier` and updates the estimate;
* frame thread: at `frame_rate_hz` (>= 20 Hz) builds the current estimate (core.estimator.estimate),
  keeps the manoeuvring envelope current (core.estimator.envelope_manager) and turns both into the
  `limits` frame (core.estimator.pipeline; docs/limits.schema.json), handed to `publish` (the
  WebSocket hub) with the stream's `seq` and `wall_time_s` in front;
* watchdog thread: `failed` frames while the frame thread publishes none (see Supervision below);
* worker process (the envelope manager's): the exact reachability re-solve, swapped in when it is ready.

One module of about 500 lines on purpose: the threads share the Runtime's state and locks (the
simulator, the identifier, the published frame), and splitting them across modules would spread one
locking discipline over several files. What stands alone lives elsewhere: the estimate, envelope
policy, frame and status in core/estimator, process control in server/database_build.py, the fault
registry and back-off in server/supervision.py and core/backoff.py.

A missing or stale value database is built meanwhile in a low-priority child process
(server/database_build.py).

Supervision (server/supervision.py): a failure of the worker, the database build, the
identification, the simulator or the frame computation is caught where it happens and recorded as a
fault that the next frame shows (`degraded`/`failed` with the reason); what can be restarted is
restarted after a growing back-off (core.backoff): the worker (by the envelope manager), the build,
the identifier (with an empty window), a crashed thread. A watchdog thread turns a frame loop that
has published nothing for `stale_after_s` into `failed` frames of its own, on the stream, in
`health()` and in `limits_answer()`. `stop` ends every child process (worker, build) within seconds.

The database build starts once the exact-solve kernels are compiled (the first exact envelope; at
once with exact solves off; at the latest `database_build_delay_s` after the start) so that it
neither competes with the first envelopes for the cores nor compiles them a second time. The shown
status is the per-frame status through core.estimator.status.StatusFilter (hysteresis).
"""

from __future__ import annotations

import gc
import json
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from core.backoff import Backoff
from core.condition import AircraftCondition
from core.estimator.air_data import AirData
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
from core.jsbsim.spec import nominal_scenario, truth_aircraft
from core.rcam.parameters import RcamParameters, load_aircraft
from core.scenario import AIRCRAFT_EVENTS, Scenario, condition_at, load_scenario
from server.database_build import DatabaseBuild
from server.supervision import Faults, failed_frame, stale_reason, with_faults

if TYPE_CHECKING:
    from core.identification import IdentificationResult
    from core.identification.monitor import SampleScreen
    from core.rcam.truth.rcam6dof import TruthKernels

log = logging.getLogger("sfe.runtime")

RATE_WINDOW_S = 2.0  # health's frame and step rates count the last this many seconds


def truth_kernels(speed: float, interpreted_max_speed: float) -> TruthKernels:
    """The truth simulator's dynamics for a flight at `speed` x real time. Up to `interpreted_max_speed`
    interpreted (core.rcam.truth.rcam6dof.interpreted_kernels): nothing to compile, so a checkout that
    never ran the compiled ones flies at once, for ~220 us of CPU per 100 Hz step (2 % of a core at
    real time, 9 % at 4x); faster flights take the compiled ones (~55 us), which a fresh checkout
    compiles before its first step."""
    from core.rcam.truth.rcam6dof import COMPILED, interpreted_kernels

    if speed <= interpreted_max_speed:
        log.info("truth simulator: interpreted dynamics (nothing to compile at %g x real time)", speed)
        return interpreted_kernels()
    log.info("truth simulator: compiled dynamics for %g x real time (compiled the first time on a checkout)", speed)
    return COMPILED


class InjectionLimit(RuntimeError):
    """More injections in one run of a scenario than `RuntimeConfig.max_injections`."""


class EventNotApplicable(ValueError):
    """An event kind the flown aircraft does not take; `allowed` names the kinds it does."""

    def __init__(self, message: str, allowed: str):
        super().__init__(message)
        self.allowed = allowed


@dataclass(frozen=True)
class RuntimeConfig:
    scenario: Scenario = field(default_factory=lambda: load_scenario("nominal"))
    mode: str = "oracle"  # "oracle" | "identified"
    speed: float = 1.0  # simulated seconds per wall second
    sim_rate_hz: float = 100.0
    frame_rate_hz: float = 25.0
    identification_period_s: float = 0.5
    identification_screen_period_s: float = 0.05  # the sequential change test between updates
    identification_window_s: float = 30.0
    exact_solve: bool = True
    value_db_path: str | None = None  # None: core.rcam.database's default database
    build_database: bool = True  # build a missing or stale database in a background process
    seed: int = 0
    frame: FrameSettings = FrameSettings()  # status age limit and tape scales
    stale_after_s: float = 1.0  # no frame for this long: the watchdog reports the loop failed
    max_injections: int = 10_000  # per run of a scenario (until the next start or reset)
    database_retry_s: float = 30.0  # first retry of a failed database build (doubling, <= 10 min)
    status_hold: StatusHold = StatusHold()  # how long a status condition holds before it is shown
    database_build_delay_s: float = 120.0  # start the build then at the latest (module docstring)
    truth: str = "rcam"  # the truth simulator: "rcam" or "jsbsim:NAME" (core/jsbsim/spec.py)
    aircraft: str | None = None  # aircraft file the estimator uses (None: the truth's own)
    interpreted_truth_max_speed: float = 4.0  # up to this speed the truth flies interpreted (`truth_kernels`)


class Runtime:
    """Owns the simulator, the estimator and the frame publisher. Thread-safe commands:
    `start_scenario`, `inject`, `reset`; frames go to `publish(frame_dict, frame_json)`."""

    def __init__(self, config: RuntimeConfig, publish: Callable[[dict, str], None]):
        self.config = config
        self.publish = publish
        self.params = self._aircraft_parameters()
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._threads: list[threading.Thread] = []
        self._samples: deque = deque(maxlen=10000)
        self._ident_result: IdentificationResult | None = None
        self.sample_screen: SampleScreen | None = None
        self.mode = config.mode
        self.seq = 0
        self.frames_published = 0
        self.faults = Faults()
        self._publish_lock = threading.Lock()
        self._loop_frame: LimitsFrame | None = None  # the frame loop's latest, as published
        self._published: LimitsFrame | None = None  # the latest published (loop or watchdog)
        self._loop_published_at: float | None = None
        self._frame_times: deque = deque(maxlen=int(RATE_WINDOW_S * config.frame_rate_hz * 2))
        self._step_times: deque = deque(maxlen=int(RATE_WINDOW_S * 100))
        self._frame_error: str | None = None
        self._db_build: DatabaseBuild | None = None
        self._db_path: str | None = None
        self._db_retry_at: float | None = None
        self._db_backoff = Backoff(initial_s=config.database_retry_s, max_s=600.0)
        self._db_build_pending: str | None = None  # path to build once the first envelope is up
        self._started = time.monotonic()
        self.status_filter = StatusFilter(config.status_hold)
        self.envelopes = self._envelope_manager()
        self.envelopes.start_coarse()  # its worker starts up while the simulator is built
        self._truth_kernels = truth_kernels(config.speed, config.interpreted_truth_max_speed)
        t0 = time.perf_counter()
        self._new_simulator(config.scenario)
        log.info("truth simulator ready in %.1f s", time.perf_counter() - t0)

    # -- set-up (what an aircraft with another envelope overrides: server/citation_runtime.py)
    def _aircraft_parameters(self):
        return load_aircraft(self.config.aircraft or truth_aircraft(self.config.truth))

    def _envelope_manager(self) -> EnvelopeManager:
        """With the value database if a current one has been built, and the exact-solve grid: the
        database's, else core.rcam.envelope's product grid. A missing or stale database is built in a
        background process (minutes of solves, `DatabaseBuild`) and picked up when it is ready;
        until then envelopes come from exact solves alone."""
        from core.rcam import database as value_db
        from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V

        if self.params.name != "rcam":  # the value database and the default grid are the RCAM's
            log.info("aircraft %s: envelopes from exact solves (no value database)", self.params.name)
            return EnvelopeManager(
                None, speed_axis(self.params), DEFAULT_GAMMA, 5.0, self.config.exact_solve, on_solved=self._wake.set
            )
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
        log.warning(
            "no usable value database at %s (%s): envelopes come from exact solves until one is built", path, problem
        )
        if self.config.build_database:
            self._db_path = str(path)
            self._db_build_pending = str(path)
        return EnvelopeManager(None, DEFAULT_V, DEFAULT_GAMMA, 5.0, self.config.exact_solve, on_solved=self._wake.set)

    def _poll_database_build(self, now: float) -> None:
        """Start the build once the exact kernels are compiled (module docstring); pick a finished
        build up; a failed one is retried after the back-off."""
        env = self.envelopes
        kernels_ready = env.exact_solves > 0 or not env.exact  # without exact solves nothing else compiles
        if self._db_build_pending is not None and (
            kernels_ready or now - self._started >= self.config.database_build_delay_s
        ):
            self._db_build_pending = None
            self._start_database_build(now)
        if self._db_build is None and self._db_retry_at is not None and now >= self._db_retry_at:
            self._db_retry_at = None
            self._start_database_build(now)
        build = self._db_build
        if build is None or not build.finished():
            return
        self._db_build = None
        try:
            db = build.result()
        except (OSError, ValueError) as err:
            return self._database_build_failed(now, f"its file cannot be read: {err}")
        if db is None:
            return self._database_build_failed(now, f"exit {build.proc.returncode}")
        self._db_backoff.succeeded()
        self._use_built_database(db, build)

    def _use_built_database(self, db, build: DatabaseBuild) -> None:
        if not (np.array_equal(db.V, self.envelopes.V) and np.array_equal(db.gamma, self.envelopes.gamma)):
            log.warning(
                "background database %s has another (V, gamma) grid than the exact solves; not used", build.path
            )
            return
        self.envelopes.db = db
        log.info(
            "value database built in the background in %.0f s (%s conditions) and in use",
            time.monotonic() - build.started,
            db.meta.get("conditions"),
        )

    def _start_database_build(self, now: float) -> None:
        try:
            self._db_build = self._database_build(self._db_path)
            self.faults.clear("database build")
        except OSError as err:
            self._database_build_failed(now, f"cannot start: {err}")

    def _database_build(self, path) -> DatabaseBuild:
        return DatabaseBuild(path)

    def _database_build_failed(self, now: float, problem: str) -> None:
        delay = self._db_backoff.failed()
        self._db_retry_at = now + delay
        self.faults.set(
            "database build",
            "degraded",
            f"value database build failed ({problem}); envelopes from exact solves only; retrying in {delay:.0f} s",
        )

    def _new_simulator(self, scenario: Scenario) -> None:
        from core.jsbsim.truth import truth_simulator

        cfg = self.config
        sim = truth_simulator(
            cfg.truth,
            scenario,
            aircraft=cfg.aircraft,
            rcam_kernels=self._truth_kernels,
            seed=cfg.seed,
            rate_hz=cfg.sim_rate_hz,
        )
        identifier, air_data, sample_screen = None, None, None
        if self.config.mode == "identified":
            from core.identification import OnlineIdentifier
            from core.identification.monitor import SampleScreen

            identifier = OnlineIdentifier(
                self.params, window_s=self.config.identification_window_s, rate_hz=self.config.sim_rate_hz
            )
            air_data = AirData()
            sim.autopilot_input = air_data.autopilot_state  # the autopilot flies on the sensed state
            sample_screen = SampleScreen(self.params)
        # the oracle's lift: the truth's own along its trims (what the identification estimates), its
        # trim sweeps for the conditions at the scenario's events done now rather than in the frame thread
        oracle_lift = sim.trimmed_lift() if self.config.mode == "oracle" else None
        if oracle_lift is not None:
            for t in {0.0, *(t for e in scenario.events for t in (e.at_s, e.at_s + getattr(e, "ramp_s", 0.0)))}:
                oracle_lift.polar(condition_at(scenario, t))
        self._install(sim, scenario, identifier, air_data, sample_screen, oracle_lift)

    def _install(self, sim, scenario: Scenario, identifier=None, air_data=None, sample_screen=None, oracle_lift=None):
        """Fly `sim` from now on, with the estimator parts of its flight (a fresh window)."""
        with self._lock:
            self.sim, self.scenario, self.identifier, self.air_data = sim, scenario, identifier, air_data
            self._oracle_lift = oracle_lift
            self.sample_screen = sample_screen
            self._ident_result = None
            self._samples.clear()
            self._injections = 0
            self._anchor = (time.monotonic(), sim.t_s)
            self.status_filter.reset()

    def start(self) -> None:
        # A full collection walks every object alive; after start-up (numba, pydantic, scipy, the
        # simulator's kernels) one took 255 ms on the loaded 2-core machine, a stream gap of that much
        # whichever thread it falls on (the GIL is held throughout). Collected once here, before any
        # frame, and frozen, later collections walk only what the running server allocates.
        gc.collect()
        gc.freeze()
        self._started = time.monotonic()
        self.envelopes.start()
        targets = [self._sim_loop, self._frame_loop, self._watchdog_loop]
        if self.mode == "identified":
            targets.append(self._identification_loop)
        for target in targets:
            name = target.__name__.strip("_").replace("_", " ")
            t = threading.Thread(target=self._supervised, args=(name, target), name=f"sfe-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def _supervised(self, name: str, target: Callable[[], None]) -> None:
        """Run a thread's loop; restart it after the back-off if it crashes (each loop catches
        its own computations' failures: this is for what escapes them)."""
        backoff = Backoff()
        while not self._stop.is_set():
            try:
                target()
                return
            except Exception as err:
                delay = backoff.failed()
                log.exception("%s crashed; restarting it in %.1f s", name, delay)
                self.faults.set(name, "failed", f"{name} crashed ({err}); restarting")
                self._stop.wait(delay)
                self.faults.clear(name)

    def stop(self, timeout_s: float = 3.0) -> None:
        """Stop the threads and end the child processes: the frame loop first (it uses the
        worker), then the worker and the database build, whatever the other threads are doing."""
        deadline = time.monotonic() + timeout_s
        self._stop.set()
        self._wake.set()
        for t in self._threads:
            if t.name == "sfe-frame loop":
                t.join(timeout=min(1.0, timeout_s))
        self.envelopes.stop()
        if self._db_build is not None:
            self._db_build.cancel()
        for t in self._threads:
            t.join(timeout=max(0.0, deadline - time.monotonic()))

    # -- commands (any thread)
    def start_scenario(self, scenario: Scenario) -> None:
        self._new_simulator(scenario)
        self._wake.set()

    def reset(self) -> None:
        self.start_scenario(load_scenario(nominal_scenario(self.config.truth)))

    def inject(self, event) -> None:
        """Apply the event now; InjectionLimit beyond `max_injections` in this run of the scenario,
        ValueError for an event kind the flown aircraft does not take (core.scenario.AIRCRAFT_EVENTS)."""
        aircraft = truth_aircraft(self.config.truth)
        allowed = AIRCRAFT_EVENTS.get(aircraft, AIRCRAFT_EVENTS["rcam"])
        if event.kind not in allowed:
            raise EventNotApplicable(
                f"event kind {event.kind!r} does not apply to aircraft {aircraft!r}",
                "one of: " + ", ".join(sorted(allowed)),
            )
        with self._lock:
            if self._injections >= self.config.max_injections:
                raise InjectionLimit(
                    f"at most {self.config.max_injections} injections per run of a scenario; "
                    "reset or start a scenario to inject more"
                )
            self.sim.apply_event(event)
            self._injections += 1
        self._wake.set()

    # -- threads
    def _sim_loop(self) -> None:
        rate, speed = self.config.sim_rate_hz, self.config.speed
        max_steps = max(1, int(rate * speed * 0.25))  # fall behind by at most 0.25 s, then re-anchor
        backoff = Backoff()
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
                    rows: list[np.ndarray] = []
                    for _ in range(max(n, 0)):
                        self.sim.step(1)
                        self._sensed(rows)
                    if self.sample_screen is not None and rows:  # before the next frame (SampleScreen)
                        self.sample_screen.push(np.array(rows))
                except Exception as err:
                    failure: Exception | None = err
                else:
                    failure = None
            if failure is not None:
                delay = backoff.failed()
                log.exception(
                    "simulator step failed; the scenario stays where it is, retried in %.1f s", delay, exc_info=failure
                )
                self.faults.set("simulator", "failed", f"simulator step failed ({failure}); retrying")
                self._stop.wait(delay)
                continue
            if backoff.failures:
                backoff.succeeded()
                self.faults.clear("simulator")
            if n > 0:
                self._step_times.append((time.monotonic(), n, time.perf_counter() - t0))
            self._stop.wait(0.01)

    def _sensed(self, rows: list) -> None:
        """After a simulator step, under the lock: its sensor sample to the estimator's inputs."""
        if self.air_data is not None:  # dropped-out channels included (NaN: held)
            # the air-data computer releases the samples with their airspeed bias
            # corrected (core.estimator.air_data), those of a step once it is sized
            for row in self.air_data.update(self.sim.sensor_row()):
                rows.append(row)
                if not np.isnan(row).any():  # the identification takes whole samples
                    self._samples.append(row)

    def _identification_loop(self) -> None:
        backoff = Backoff()
        next_update = time.monotonic()
        while not self._stop.is_set():
            with self._lock:
                identifier = self.identifier
                samples = list(self._samples)
                self._samples.clear()
            wait = self.config.identification_screen_period_s
            if identifier is not None:
                try:
                    for s in samples:
                        identifier.add(s)
                    # the full update every identification_period_s, the sequential test of the
                    # blocks in between (core.identification.monitor: degraded within blocks of a change)
                    due = time.monotonic() >= next_update
                    if due:
                        next_update = time.monotonic() + self.config.identification_period_s
                    result = identifier.update() if due else identifier.screen()
                    if result is not None:
                        with self._lock:
                            if self.identifier is identifier:
                                self._ident_result = result
                                self._screen_samples_against(identifier, result)
                    backoff.succeeded()
                    self.faults.clear("identification")
                except ValueError as err:  # too few samples in the window yet
                    log.debug("identification: %s", err)
                except Exception as err:
                    wait = backoff.failed()
                    log.exception("identification update failed; restarting it with an empty window in %.1f s", wait)
                    self.faults.set(
                        "identification",
                        "degraded",
                        f"identification failed ({err}); restarted, previous estimate kept",
                    )
                    self._restart_identifier(identifier)
            self._stop.wait(wait)

    def _screen_samples_against(self, identifier, result: IdentificationResult) -> None:
        """The per-sample test's reference (core.identification.monitor.SampleScreen)."""
        screen = self.sample_screen
        if screen is None:
            return
        reference = identifier.settled_reference(result)
        if reference is None:
            screen.pause()
        else:
            screen.compare_with(*reference)

    def _restart_identifier(self, failed) -> None:
        from core.identification import OnlineIdentifier

        fresh = OnlineIdentifier(
            self.params, window_s=self.config.identification_window_s, rate_hz=self.config.sim_rate_hz
        )
        with self._lock:
            if self.identifier is failed:
                self.identifier = fresh

    def _frame_loop(self) -> None:
        period = 1.0 / self.config.frame_rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            self._wake.wait(max(0.0, next_t - time.monotonic()))
            self._wake.clear()
            # A wake-up (a command, a finished solve) right after a frame waits until half a period
            # has passed since it, as a late frame does below: frames sooner would come in bursts
            # that fill the clients' short frame queues (server/broadcast.py) before they are sent.
            since = time.monotonic() - (self._loop_published_at or -math.inf)
            if self._stop.wait(max(0.0, 0.5 * period - since)):
                break
            now = time.monotonic()
            # Keep the cadence, but a late frame does not pull the next one closer than half a
            # period: a burst would fill the clients' frame queues before they are sent.
            # A command's wake-up frame restarts the cadence.
            late = now >= next_t
            next_t = next_t + period if late and next_t + period - now >= 0.5 * period else now + period
            self._poll_database_build(now)
            frame = self._computed_frame(now)
            if frame is not None:
                self._publish(with_faults(frame, self.faults.snapshot().values()), loop=True)

    def _computed_frame(self, now: float) -> LimitsFrame | None:
        """This tick's frame; where the computation fails, the last one (the `frame` fault makes
        it failed). A failure is logged with its traceback once, not at every tick."""
        try:
            frame = self.compute_frame(now)
        except Exception as err:
            if str(err) != self._frame_error:
                log.exception("frame computation failed (logged again only when the error changes)")
            self._frame_error = str(err)
            self.faults.set("frame", "failed", f"frame computation failed ({err})")
            return self._loop_frame
        self._frame_error = None
        self.faults.clear("frame")
        worker = self.envelopes.worker_fault
        if worker is None:
            self.faults.clear("exact-solve worker")
        else:
            self.faults.set("exact-solve worker", "degraded", worker)
        return frame

    def _publish(self, frame: LimitsFrame, loop: bool) -> None:
        """Number and stamp the frame, hand it to `publish`. loop: from the frame loop (it counts
        for the rate and the age), else from the watchdog."""
        with self._publish_lock:
            self.seq += 1
            frame = frame.model_copy(update={"seq": self.seq, "wall_time_s": round(time.time(), 4)})
            self._published = frame
            if loop:
                self._loop_frame = frame
                self._loop_published_at = time.monotonic()
                self.frames_published += 1
                self._frame_times.append(self._loop_published_at)
            wire = frame.to_wire()
            self.publish(wire, json.dumps(wire, allow_nan=False))

    def _watchdog_loop(self) -> None:
        period = 1.0 / self.config.frame_rate_hz
        while not self._stop.wait(max(period, 0.1)):
            age = self.frame_age()
            if age is not None and age > self.config.stale_after_s:
                self._publish(self._stale_frame(age), loop=False)

    def frame_age(self, now: float | None = None) -> float | None:
        """Seconds since the frame loop last published (None before its first frame)."""
        at = self._loop_published_at
        return None if at is None else (time.monotonic() if now is None else now) - at

    def _stale_frame(self, age: float) -> LimitsFrame:
        frame = self._loop_frame
        assert frame is not None, "a frame age implies a first frame"
        return failed_frame(frame, frame.status_reasons + [stale_reason(age, self.config.stale_after_s)])

    def limits_answer(self) -> dict | None:
        """`GET /api/limits`: the latest frame with its age, failed if the loop is stale; None
        before the first frame."""
        with self._publish_lock:
            frame, age = self._published, self.frame_age()
        if frame is None or age is None:
            return None
        if age > self.config.stale_after_s:
            frame = self._stale_frame(age).model_copy(update={"seq": frame.seq, "wall_time_s": frame.wall_time_s})
        return frame.model_copy(update={"frame_age_s": round(age, 3)}).to_wire()

    # -- one frame
    def _estimate(self, truth_condition: AircraftCondition) -> Estimate:
        if self.mode == "identified":
            result = self._ident_result
            if result is not None:
                return identified_estimate(self.params, truth_condition, result)
            return unidentified_estimate(self.params, truth_condition)
        lift = None if self._oracle_lift is None else self._oracle_lift.polar(truth_condition)
        return oracle_estimate(self.params, truth_condition, lift)

    def compute_frame(self, now: float) -> LimitsFrame:
        with self._lock:
            truth = self.sim.truth()
            truth_cond = self.sim.condition()
            t_s = self.sim.t_s
            scenario = self.scenario
            events, count = list(self.sim.events_applied), self.sim.events_count
            # identified mode: the bands go against the sensed state, the truth rides along for evaluation
            air_data = self.air_data if self.air_data is not None and self.air_data.ready else None
            sensed = None if air_data is None else air_data.state(truth)
            sensor_alerts = [] if air_data is None else air_data.alerts()
            # the samples stopped fitting the estimate (SampleScreen): adapting, before the identifier says so
            misfit = self.sample_screen is not None and self.sample_screen.alarmed(t_s)
        true_state = FlightState.from_truth(truth)
        frame = self.frame_for(
            now,
            sensed or true_state,
            truth_cond,
            t_s,
            scenario.name,
            events,
            count,
            truth_state=None if sensed is None else true_state,
            sensor_alerts=sensor_alerts,
            misfit=misfit,
        )
        status, reasons = self.status_filter(frame.status, frame.status_reasons, now)
        return frame.model_copy(update={"status": status, "status_reasons": reasons})

    def frame_for(
        self,
        now: float,
        state: FlightState,
        truth_condition: AircraftCondition,
        t_s: float,
        scenario_name: str,
        events_applied: list,
        events_count: int | None = None,
        truth_state: FlightState | None = None,
        sensor_alerts: Sequence[str] = (),
        misfit: bool = False,
    ) -> LimitsFrame:
        """The frame for one state of the aircraft: the current estimate, the envelope kept current
        for it, and core.estimator.pipeline.limits_frame. Frame thread only (the envelope manager).
        `misfit`: the per-sample screen alarmed, the estimate counts as adapting."""
        est = self._estimate(truth_condition)
        if misfit:
            est = replace(est, adapting=True)
        model = estimate_model(self.params, est, state.altitude_m)
        self.envelopes.update(
            EnvelopeRequest(
                model=model,
                condition=est.condition,
                phi=state.phi_rad,
                beta=state.beta_rad,
                sigma=est.sigma,
                altitude_m=state.altitude_m,
                window_start_s=est.window_start_s,
            ),
            now,
        )
        return limits_frame(
            t_s=t_s,
            state=state,
            estimate=est,
            model=model,
            envelope=self.envelopes.view(now),
            bank_amber_rad=self.params.bank_amber,
            scenario_name=scenario_name,
            events_applied=events_applied,
            events_count=events_count,
            settings=self.config.frame,
            truth_state=truth_state,
            sensor_alerts=sensor_alerts,
        )

    # -- health
    def health(self) -> dict:
        """`GET /api/health`'s loop part. Rates count the last RATE_WINDOW_S only, so that a loop
        that stops shows a falling rate, not its last one. status: failed while the frame loop is
        stale, degraded when the last frame is not ok or the loop runs below 20 Hz, else ok."""
        now = time.monotonic()
        frames, steps = list(self._frame_times), list(self._step_times)
        frame_rate = _rate(now, frames, [1] * len(frames))
        sim_rate = _rate(now, [t for t, _, _ in steps], [n for _, n, _ in steps])
        age = self.frame_age(now)
        published = self._published
        if age is not None and age > self.config.stale_after_s:
            status = "failed"
        elif published is not None and published.status == "ok" and (frame_rate >= 20.0 or self.frames_published < 10):
            status = "ok"
        else:
            status = "degraded"
        env = self.envelopes
        return {
            "status": status,
            "frame_age_s": rounded(age, 3),
            "limits_status": None if published is None else published.status,
            "mode": self.mode,
            "speed": self.config.speed,
            "sim_t_s": round(self.sim.t_s, 3),
            "scenario": self.scenario.name,
            "frame_rate_hz": round(frame_rate, 2),
            "sim_rate_hz": round(sim_rate, 1),
            "frames_published": self.frames_published,
            "faults": {name: f.reason for name, f in self.faults.snapshot().items()},
            "envelope_source": None if env.shown is None else env.shown.source,
            "last_exact_solve_s": rounded(env.last_exact_solve_s),
            "last_database_s": rounded(env.last_database_s),
            "exact_solves": env.exact_solves,
            "exact_solving": env.solving,
            "worker_pid": env.worker_pid,
            "worker_restarts": env.worker_restarts,
            "value_database": env.db is not None,
            "problems": dict(env.problems),
            "status_changes": self.status_filter.changes,
            "database_build": (
                "pending" if self._db_build_pending is not None else "running" if self._db_build is not None else None
            ),
        }


def speed_axis(params: RcamParameters, n: int = 101) -> np.ndarray:
    """The exact solves' airspeed grid for an aircraft other than the RCAM: from 0.7 x its sea-level
    stall speed (eq. 9's lift at alpha_max carrying the weight) to 1.3 x the sea-level speed at
    alpha_min, so that the trim envelope lies inside it at any altitude up to about 3000 m (its
    speeds grow with 1 / sqrt(rho): 16 % at 3000 m) with room for the reachable sets beside it."""
    c = params.c

    def speed(alpha: float) -> float:
        return math.sqrt(2.0 * params.weight / (params.rho0 * params.S * (c[3] + c[4] * alpha)))

    return np.linspace(0.7 * speed(params.alpha_max), 1.3 * speed(params.alpha_min), n)


def _rate(now: float, times: list[float], counts: list[int]) -> float:
    """Events per second over the last RATE_WINDOW_S (or since the oldest kept time, if later)."""
    if not times:
        return 0.0
    span = min(RATE_WINDOW_S, now - times[0])
    recent = sum(c for t, c in zip(times, counts, strict=True) if now - t <= RATE_WINDOW_S)
    return recent / span if span > 0 else 0.0
