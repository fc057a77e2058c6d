"""The display server's loop: fly the simulated aircraft, estimate, and publish PFD limits.

Three threads and one worker process, so that no heavy numerics ever run on the asyncio event loop:

* simulator thread: steps `core.rcam.truth.simulator.Simulator` at its own rate (100 Hz of simulated time),
  paced to wall time times `speed` (real time by default);
* identification thread (identified mode only): feeds sensor samples to
  `core.identification.OnlineIdentifier` and updates the estimate;
* frame thread: at `frame_rate_hz` (>= 20 Hz) builds the current estimate, keeps the manoeuvring
  envelope current (`EnvelopeManager`) and turns it into the `limits` object of
  docs/INTERFACES.md (core.estimator.pfd_limits), handed to `publish` (the WebSocket hub);
* worker process (`concurrent.futures.ProcessPoolExecutor`, spawn): the exact reachability
  re-solve, swapped in when it is ready.

The estimate. In oracle mode the coefficients c come from the truth's aircraft condition and every
frame says `"source": "oracle"`. In identified mode c and its covariance come from the on-line
identification; alpha_max, the stabilizer incidence i_h and the available thrust fraction are
aircraft configuration the crew knows (stall-warning setting, stabilizer position, engine state),
not identified quantities, so they are read from the truth condition. For the value database, which
is indexed by aircraft condition, the identified polars CL(alpha), CD(alpha) are mapped to
(lift_scale, drag_scale) by least squares against the nominal ones over the alpha range.

The envelope. When the estimate moves to a new condition the envelope is interpolated from the
precomputed value database at once (`"envelope_source": "database"`); an exact solve for the
estimate follows in the worker and replaces it (`"envelope_source": "exact"`) unless the database
already shows the estimate that is current when the solve ends; an exact envelope for an estimate
that has moved on since is still shown (it is the newest there is), aged from its submission. A computation that fails or returns NaN or an empty safe set is
rejected: the last good envelope stays and the frame says why.

Status of a frame: `failed` when no equilibrium exists anywhere on the grid at the current bank,
or no envelope has been computed yet (all bands empty, phi_max null: the PFD shows no bands);
`degraded` when the envelope lags the estimate by more than `max_envelope_age_s`, identification
has not converged, or the exact solve failed and the interpolated envelope is shown; else `ok`.
`envelope_age_s` is the time since the shown envelope last matched the current estimate (0 while
it does; it grows while a newer condition waits for its envelope).
"""
from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import subprocess
import sys
import threading
import time
from collections import deque
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from core.rcam.parameters import FORCE_COEFFICIENTS, load_rcam
from core.atmosphere import FPM_PER_MPS, FT_PER_M, density, tas_to_ias_kt
from core.condition import AircraftCondition
from core.estimator.pfd_limits import PfdBands, TapeScales, pfd_bands, trim_exists
from core.scenario import Scenario, load_scenario
from core.rcam.vgamma import VGammaModel, drag_coefficient, lift_coefficient, vgamma_model

log = logging.getLogger("sfe.runtime")

LIMITS_SCHEMA = "sfe/limits/v1"


# ----------------------------------------------------------------------------------------------
# Estimate: coefficients and the aircraft condition the envelope is computed for

@dataclass(frozen=True)
class Estimate:
    c: np.ndarray                     # [CD0, CDa, CDa2, CL0, CLa]
    sigma: np.ndarray | None          # 5x5 covariance of c (None in oracle mode)
    condition: AircraftCondition      # scales fitted to c, known alpha_max / i_h / thrust fraction
    source: str                       # "oracle" | "identified"
    converged: bool
    n_samples: int = 0


def coefficient_scales(c, c_nominal, alpha_min: float, alpha_max: float) -> tuple[float, float]:
    """(lift_scale, drag_scale) that best match the identified polars over the flown alpha range.

    The fit is on the curves CL(alpha), CD(alpha), not on the coefficients: CDa and CDa2 are
    strongly correlated in the posterior (the window rarely spans the whole alpha range), so a fit
    in coefficient space would follow the poorly determined CDa2 (0.5x on a nominal aircraft),
    while the polar over [alpha_min, alpha_max] is what the envelope depends on."""
    alpha = np.linspace(alpha_min, alpha_max, 16)
    def fit(curve):  # least-squares factor s minimising |curve(c) - s curve(c_nominal)| over alpha
        a, b = curve(np.asarray(c, dtype=float), alpha), curve(np.asarray(c_nominal, dtype=float), alpha)
        return float(a @ b / (b @ b))
    return fit(lift_coefficient), fit(drag_coefficient)


def oracle_estimate(params, truth_condition: AircraftCondition) -> Estimate:
    c = vgamma_model(params, truth_condition).c
    return Estimate(c=c, sigma=None, condition=truth_condition, source="oracle", converged=True)


def identified_estimate(params, truth_condition: AircraftCondition, result) -> Estimate:
    """From an IdentificationResult; only the aerodynamic scales come from identification."""
    model = vgamma_model(params, truth_condition)
    lift, drag = coefficient_scales(result.c, params.c, model.alpha_min, model.alpha_max)
    cond = replace(truth_condition, lift_scale=lift, drag_scale=drag)
    return Estimate(c=np.asarray(result.c, dtype=float), sigma=np.asarray(result.c_cov, dtype=float),
                    condition=cond, source="identified", converged=bool(result.converged),
                    n_samples=int(result.n_samples))


@dataclass(frozen=True)
class EnvelopeRequest:
    """What an envelope is computed for; `key` decides whether a shown envelope still applies."""
    model: VGammaModel
    condition: AircraftCondition
    phi: float
    beta: float
    sigma: np.ndarray | None
    altitude_m: float

    @property
    def key(self) -> tuple:
        # Resolution of the envelope's inputs: finer changes reuse the shown envelope.
        c = self.condition
        return (round(c.lift_scale / 0.005), round(c.drag_scale / 0.005),
                None if c.alpha_max_rad is None else round(math.degrees(c.alpha_max_rad) / 0.1),
                round(math.degrees(c.i_h_rad) / 0.1), round(c.thrust_max_fraction / 0.005),
                round(math.degrees(self.phi) / 2.0), round(self.altitude_m / 100.0))


def envelope_problem(env) -> str | None:
    """Why an envelope cannot be shown (None if it can): NaN values, wrong shapes, empty safe set."""
    shape = (np.size(env.gamma), np.size(env.V))
    for name in ("forward_value", "backward_value", "safe"):
        if np.shape(getattr(env, name)) != shape:
            return f"{name} has shape {np.shape(getattr(env, name))}, expected {shape}"
    if not (np.isfinite(env.forward_value).all() and np.isfinite(env.backward_value).all()):
        return "value function contains NaN or inf"
    if not np.asarray(env.safe).any():
        return "safe manoeuvring envelope is empty"
    return None


def _exact_solve(model, V, gamma, phi, beta, sigma, horizon_s):
    """Worker-process entry point: one exact forward + backward solve (core.rcam.envelope), returned
    without the intermediate snapshots (the display needs the final tubes only)."""
    from core.rcam.envelope import maneuvering_envelope
    env = maneuvering_envelope(model, V, gamma, phi=phi, beta=beta, horizon_s=horizon_s, sigma=sigma)
    return replace(env, forward_tube=None, backward_tube=None)


def _warm_worker():
    from core.rcam.envelope import warm_up
    warm_up()


# ----------------------------------------------------------------------------------------------
# Envelope manager: database at once, exact re-solve in the background

@dataclass
class Shown:
    envelope: object
    key: tuple
    source: str            # "database" | "exact"
    matched_wall: float    # last time its key equalled the estimate's


class EnvelopeManager:
    """Keeps the envelope shown on the PFD current. Called from the frame thread only."""

    def __init__(self, db=None, V=None, gamma=None, horizon_s: float = 5.0, exact: bool = True,
                 on_solved: Callable[[], None] | None = None):
        """on_solved: called (from the pool's thread) when an exact solve ends, so the frame thread
        can show it at once instead of at its next tick (up to a frame period later)."""
        self.db = db
        self.on_solved = on_solved
        self.V = np.asarray(V if V is not None else db.V, dtype=float)
        self.gamma = np.asarray(gamma if gamma is not None else db.gamma, dtype=float)
        self.horizon_s = horizon_s
        self.exact = exact
        self.shown: Shown | None = None
        self.problems: dict[str, str] = {}      # "database" / "exact" -> last failure
        self.last_exact_solve_s: float | None = None
        self.last_database_s: float | None = None
        self.exact_solves = 0
        self._pool: ProcessPoolExecutor | None = None
        self._future: Future | None = None
        self._future_key: tuple | None = None
        self._future_submitted = 0.0
        self._exact_key_done: tuple | None = None
        self._database_key_tried: tuple | None = None

    # -- worker process
    def start(self) -> None:
        if self.exact and self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_warm_worker)

    def stop(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    # -- per frame
    def update(self, req: EnvelopeRequest, now: float) -> None:
        key = req.key
        if self.shown is not None and self.shown.key == key:
            self.shown.matched_wall = now
        elif self.db is not None and self._database_key_tried != key:
            self._from_database(req, now)
        self._poll_exact(req, now)

    def _show(self, env, key, source, now) -> None:
        self.shown = Shown(envelope=env, key=key, source=source, matched_wall=now)

    def _from_database(self, req: EnvelopeRequest, now: float) -> None:
        self._database_key_tried = req.key
        t0 = time.perf_counter()
        try:
            env = self.db.interpolate(req.condition, phi=req.phi)
            problem = envelope_problem(env)
        except ValueError as err:     # a condition the lattice does not span: the exact solve covers it
            log.info("database does not cover the condition (%s); waiting for the exact solve", err)
            problem = f"database: {err}"
        except Exception as err:  # a failing computation never kills the loop
            log.exception("database interpolation failed")
            problem = f"database interpolation failed: {err}"
        self.last_database_s = time.perf_counter() - t0
        if problem is None:
            self._show(env, req.key, "database", now)
            self.problems.pop("database", None)
        else:
            self.problems["database"] = problem

    def _poll_exact(self, req: EnvelopeRequest, now: float) -> None:
        if self._pool is None:
            return
        key = req.key
        if self._future is not None and self._future.done():
            fut, fkey = self._future, self._future_key
            self._future = None
            self._exact_key_done = fkey
            try:
                env = fut.result()
                problem = envelope_problem(env)
            except BrokenProcessPool as err:
                log.error("exact-solve worker died; starting a new one")
                problem = f"exact solve failed: worker process died ({err})"
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                self.start()
            except Exception as err:
                log.exception("exact solve failed")
                problem = f"exact solve failed: {err}"
            if problem is None:
                self.exact_solves += 1
                self.last_exact_solve_s = float(getattr(env, "solve_s", math.nan))
                self.problems.pop("exact", None)
                # The solve is for the estimate at submission (about one solve time ago): newer than
                # anything shown unless a database envelope for the current estimate is up.
                current_db = self.shown is not None and self.shown.source == "database" and self.shown.key == key
                if fkey == key or not current_db:
                    self._show(env, fkey, "exact", now if fkey == key else self._future_submitted)
            else:
                self.problems["exact"] = problem
        shown_exact = self.shown is not None and self.shown.source == "exact" and self.shown.key == key
        if self._future is None and not shown_exact and self._exact_key_done != key and self._pool is not None:
            self._future_key = key
            self._future_submitted = now
            self._future = self._pool.submit(_exact_solve, req.model, self.V, self.gamma, req.phi, req.beta,
                                             req.sigma, self.horizon_s)
            if self.on_solved is not None:
                self._future.add_done_callback(lambda _: self.on_solved())

    @property
    def solving(self) -> bool:
        return self._future is not None


class DatabaseBuild:
    """`sfe db build --out PATH` in a low-priority child process; its progress goes to the server log.

    A separate process (not the exact-solve worker) so that the display keeps its exact re-solves
    while the database is built; niceness 10 so that the frame loop keeps its cadence."""

    def __init__(self, path):
        self.path = Path(path)
        log.info("building the value database at %s in the background (progress below)", self.path)
        self.proc = subprocess.Popen([sys.executable, "-m", "server.cli", "db", "build", "--out", str(self.path)],
                                     stdout=subprocess.DEVNULL, stderr=None, preexec_fn=lambda: os.nice(10))

    def finished(self) -> bool:
        return self.proc.poll() is not None

    def result(self):
        from core.rcam.database import ValueDatabase
        if self.proc.returncode != 0:
            log.error("background database build failed (exit %s); exact solves only", self.proc.returncode)
            return None
        return ValueDatabase.load(self.path)

    def cancel(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()


# ----------------------------------------------------------------------------------------------
# The limits object

def _r(x, digits=4):
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def state_fields(tas_mps, altitude_m, gamma_rad, phi_rad, theta_rad, beta_rad, alpha_rad, vs_mps) -> dict:
    return {"tas_mps": _r(tas_mps), "ias_kt": _r(float(tas_to_ias_kt(tas_mps, altitude_m))),
            "altitude_ft": _r(altitude_m * FT_PER_M, 2), "vs_fpm": _r(vs_mps * FPM_PER_MPS, 2),
            "gamma_deg": _r(math.degrees(gamma_rad)), "phi_deg": _r(math.degrees(phi_rad)),
            "theta_deg": _r(None if theta_rad is None else math.degrees(theta_rad)),
            "beta_deg": _r(math.degrees(beta_rad)),
            "alpha_deg": _r(None if alpha_rad is None else math.degrees(alpha_rad))}


def coefficient_fields(estimate: Estimate) -> dict:
    sig = np.zeros(5) if estimate.sigma is None else np.sqrt(np.clip(np.diag(estimate.sigma), 0.0, None))
    out = {n: _r(v, 6) for n, v in zip(FORCE_COEFFICIENTS, estimate.c)}
    out["sigma"] = {n: _r(v, 6) for n, v in zip(FORCE_COEFFICIENTS, sig)}
    return out


def frame_status(trim_exists_now: bool, have_envelope: bool, age_s: float, max_age_s: float,
                 converged: bool, exact_failed: bool) -> tuple[str, list[str]]:
    """(status, reasons) of the semantics in the module docstring."""
    failed = []
    if not trim_exists_now:
        failed.append("no equilibrium exists at the current bank angle: trim envelope empty")
    if not have_envelope:
        failed.append("no manoeuvring envelope computed yet")
    if failed:
        return "failed", failed
    degraded = []
    if age_s > max_age_s:
        degraded.append(f"envelope lags the estimate by {age_s:.1f} s (limit {max_age_s:g} s)")
    if not converged:
        degraded.append("identification not converged")
    if exact_failed:
        degraded.append("exact solve failed; interpolated envelope shown")
    return ("degraded" if degraded else "ok"), degraded


def limits_object(*, t_s: float, status: str, reasons: list[str], estimate: Estimate, state: dict,
                  bands: PfdBands | None, envelope_source: str | None, envelope_age_s: float | None,
                  horizon_s: float | None, scenario_name: str, events_applied: list[dict]) -> dict:
    """The `limits` object of docs/INTERFACES.md, plus the additive fields `status_reasons`,
    `envelope_source` and `horizon_s`. With status `failed` every band list is empty."""
    show = bands is not None and status != "failed"
    empty = {"amber": [], "red": []}
    return {
        "schema": LIMITS_SCHEMA, "t_s": _r(t_s, 3), "status": status, "status_reasons": reasons,
        "source": estimate.source, "envelope_source": envelope_source,
        "envelope_age_s": _r(envelope_age_s, 3), "horizon_s": horizon_s,
        "state": state,
        "speed_tape": {"amber": bands.speed_amber_kt, "red": bands.speed_red_kt} if show else empty,
        "vs_tape": {"amber": bands.vs_amber_fpm, "red": bands.vs_red_fpm} if show else dict(empty),
        "bank": {"amber_deg": _r(math.degrees(bands.bank_amber_rad) if bands else 35.0, 3),
                 "phi_max_deg": _r(math.degrees(bands.phi_max_rad), 3) if show else None},
        "coefficients": coefficient_fields(estimate),
        "scenario": {"name": scenario_name, "events_applied": events_applied},
    }


# ----------------------------------------------------------------------------------------------
# The runtime

@dataclass(frozen=True)
class RuntimeConfig:
    scenario: Scenario = field(default_factory=lambda: load_scenario("nominal"))
    mode: str = "oracle"                 # "oracle" | "identified"
    speed: float = 1.0                   # simulated seconds per wall second
    sim_rate_hz: float = 100.0
    frame_rate_hz: float = 25.0
    identification_period_s: float = 0.5
    identification_window_s: float = 30.0
    max_envelope_age_s: float = 1.0
    exact_solve: bool = True
    value_db_path: str | None = None     # None: core.rcam.database's default database
    build_database: bool = True          # build a missing or stale database in a background process
    seed: int = 0
    scales: TapeScales = TapeScales()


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
        self._ident_result = None
        self.mode = config.mode
        self.seq = 0
        self.frames_published = 0
        self._frame_times: deque = deque(maxlen=50)
        self._step_times: deque = deque(maxlen=50)
        self._db_build: DatabaseBuild | None = None
        self.envelopes = EnvelopeManager(*self._envelope_sources(), on_solved=self._wake.set)
        self._new_simulator(config.scenario)

    # -- set-up
    def _envelope_sources(self):
        """The value database if a current one has been built, and the exact-solve grid: the
        database's, else core.rcam.envelope's product grid. A missing or stale database is built in a
        background process (minutes of solves, `DatabaseBuild`) and picked up when it is ready;
        until then envelopes come from exact solves alone."""
        from core.rcam import database as value_db
        from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V
        path = self.config.value_db_path or value_db.default_path()
        try:
            db = value_db.ValueDatabase.load(path)
            problem = db.stale_reason()
        except (OSError, ValueError) as err:
            db, problem = None, str(err)
        if problem is None:
            log.info("value database loaded from %s (%s conditions)", path, db.meta.get("conditions"))
            return db, db.V, db.gamma, db.horizon_s, self.config.exact_solve
        log.warning("no usable value database at %s (%s): envelopes come from exact solves until one is built",
                    path, problem)
        if self.config.build_database:
            self._db_build = DatabaseBuild(path)
        return None, DEFAULT_V, DEFAULT_GAMMA, 5.0, self.config.exact_solve

    def _poll_database_build(self) -> None:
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
        log.info("value database built in the background (%s conditions) and in use", db.meta.get("conditions"))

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

    def start(self) -> None:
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
            frame = {"seq": self.seq, "wall_time_s": round(time.time(), 4), **frame}
            self.frames_published += 1
            self._frame_times.append(now)
            self.publish(frame, json.dumps(frame, allow_nan=False))

    # -- one frame
    def _estimate(self, truth_condition: AircraftCondition) -> Estimate:
        if self.mode == "identified":
            result = self._ident_result
            if result is not None:
                return identified_estimate(self.params, truth_condition, result)
            est = oracle_estimate(self.params, AircraftCondition(
                alpha_max_rad=truth_condition.alpha_max_rad, i_h_rad=truth_condition.i_h_rad,
                thrust_max_fraction=truth_condition.thrust_max_fraction))
            # nothing identified yet: nominal coefficients, flagged as not converged
            return replace(est, source="identified", converged=False)
        return oracle_estimate(self.params, truth_condition)

    def compute_frame(self, now: float) -> dict:
        with self._lock:
            truth = self.sim.truth()
            truth_cond = self.sim.condition()
            t_s = self.sim.t_s
            scenario = self.scenario
            events = [e.model_dump() for e in self.sim.events_applied]
        est = self._estimate(truth_cond)
        alt = truth.altitude_m
        model = vgamma_model(self.params, est.condition, rho=density(alt), c=est.c)
        req = EnvelopeRequest(model=model, condition=est.condition, phi=truth.phi_rad, beta=truth.beta_rad,
                              sigma=est.sigma, altitude_m=alt)
        self.envelopes.update(req, now)
        shown = self.envelopes.shown
        age = None if shown is None else now - shown.matched_wall
        exact_failed = "exact" in self.envelopes.problems and (shown is None or shown.source != "exact")
        status, reasons = frame_status(
            trim_exists(model, self.envelopes.V, self.envelopes.gamma, truth.phi_rad, truth.beta_rad),
            shown is not None, age or 0.0, self.config.max_envelope_age_s, est.converged, exact_failed)
        bands = pfd_bands(model, None if shown is None else shown.envelope, truth.tas_mps, truth.gamma_rad,
                          truth.phi_rad, truth.beta_rad, alt, self.params.bank_amber, self.config.scales)
        state = state_fields(truth.tas_mps, alt, truth.gamma_rad, truth.phi_rad, truth.theta_rad,
                             truth.beta_rad, truth.alpha_rad, truth.vs_mps)
        return limits_object(t_s=t_s, status=status, reasons=reasons, estimate=est, state=state, bands=bands,
                             envelope_source=None if shown is None else shown.source, envelope_age_s=age,
                             horizon_s=self.envelopes.horizon_s, scenario_name=scenario.name,
                             events_applied=events)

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
                "last_exact_solve_s": _r(env.last_exact_solve_s), "last_database_s": _r(env.last_database_s),
                "exact_solves": env.exact_solves, "exact_solving": env.solving,
                "value_database": env.db is not None, "problems": dict(env.problems)}
