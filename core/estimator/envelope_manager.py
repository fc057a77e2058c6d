"""The envelope shown on the PFD and its cache policy: database at once, exact re-solve in the background.

When the estimate moves to a new condition the envelope is interpolated from the precomputed value
database at once (`"envelope_source": "database"`), robust to the estimate's posterior like the exact
solve (core.rcam.database, `robust_scale_margins`; a posterior the lattice does not cover is left to
the exact solve); an exact solve for the estimate follows in a
worker process (`concurrent.futures.ProcessPoolExecutor`, spawn) and replaces it
(`"envelope_source": "exact"`) unless the database already shows the estimate that is current when
the solve ends; an exact envelope for an estimate that has moved on since is still shown (it is the
newest there is), aged from its submission. A move of the estimate alone (same configuration, bank
and altitude, a posterior no wider: `Shown.moved_within`) keeps the shown exact envelope up, aged,
for at most EXACT_WAIT_S while the worker solves the moved one (0.04-0.08 s), before the database
answers. A computation that fails or returns NaN or an empty safe set is rejected: the last good
envelope stays and `problems` says why.

The worker is supervised: one that dies (killed, out of memory), busy or idle, is noticed at the
next frame, replaced after a back-off that grows while replacements keep dying (core.backoff), and
`worker_fault` says so until the replacement has started. `stop` ends the worker process itself
rather than leaving it to finish a solve on its own.

Without a database, until the first exact solve ends (a fresh machine compiles the exact kernels
for 25-50 s), a second worker solves coarse envelopes (core.rcam.envelope.coarse_envelope: 31 x 31,
plain numpy, nothing to compile; `"envelope_source": "coarse"`), one at a time for the current
estimate at the coarse grid's own resolution (`EnvelopeRequest.coarse_key`); the first exact
envelope replaces them and stops that worker. A coarse solve takes 0.5-2 s on a loaded machine,
longer than the identification's 0.5 s between estimates, so a coarse envelope for an identified
estimate is solved robust to its posterior ellipsoid widened by `COARSE_WIDENING` and stays the
current one for every later estimate whose own ellipsoid lies inside (`CoarseFor.covers`): the
robust term of seed 000 eq. 25 is a max over the ellipsoid, so a larger one gives a larger
Hamiltonian and smaller forward, backward and safe sets, and the envelope holds for every aircraft
the current posterior admits. The lift and drag scales of the key are then not compared: they are
functions of the coefficients that the ellipsoid test already covers.

`EnvelopeView` is what a frame needs to know about the shown envelope (core.estimator.pipeline);
`envelope_age_s` is the time since the shown envelope last matched the current estimate (0 while it
does; it grows while a newer condition waits for its envelope).
"""

from __future__ import annotations

import abc
import logging
import math
import multiprocessing
import os
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace

import numpy as np

from core.backoff import Backoff
from core.condition import AircraftCondition
from core.estimator.frame import EnvelopeSource
from core.rcam.database import robust_scale_margins
from core.rcam.vgamma import VGammaModel

# The manager works for the display loop: its records go to the runtime's logger.
log = logging.getLogger("sfe.runtime")

# Coarse solves for a posterior are robust to its ellipsoid widened this much (module docstring): the
# estimates of the next seconds then mostly fall inside it, for a safe set a few percent smaller.
COARSE_WIDENING = 2.0
# key steps (0.5 % of a lift or drag scale or margin each) within which the shown exact envelope
# stays up until the exact solve for the moved estimate ends (Shown.near): 2 % of the lift scale
# moves the stall speed by 1 %, about 1 kt on the speed tape, for the fraction of a second a solve takes
NEAR_KEY_STEPS = 4
# the longest a shown exact envelope stays up after a larger move of the estimate (Shown.moved_within)
# while the exact solve for the moved one runs, before the database's answer replaces it: the worker
# solves a 101 x 101 pair in 0.04-0.08 s while the server flies (bench/impairment.py's database
# spans), so a flash of the database's envelope, 3-7 kt more conservative on the speed tape for those
# 2-3 frames after every update of an adapting estimate, becomes a delay of the same frames
EXACT_WAIT_S = 0.15
# the longest the exact worker waits for the coarse worker's first envelope (EnvelopeManager.start)
EXACT_START_DELAY_S = 20.0
# kappa of the robust solves (core.rcam.envelope.maneuvering_envelope's default): the ellipsoid is
# (c - c_hat)^T Sigma^-1 (c - c_hat) <= kappa^2
ROBUST_KAPPA = 2.0


@dataclass(frozen=True)
class EnvelopeRequest:
    """What an envelope is computed for; `key` decides whether a shown envelope still applies."""

    model: VGammaModel
    condition: AircraftCondition
    phi: float
    beta: float
    sigma: np.ndarray | None
    altitude_m: float
    # where the identification window starts: its last restart at a detected change
    # (IdentificationResult.change_t_s; None before any, and in oracle mode). Not in the key: it
    # tells a posterior widened by a restart from one that fluctuates within a window
    # (Shown.widened_in_window)
    window_start_s: float | None = None

    @property
    def key(self) -> tuple:
        # Resolution of the envelope's inputs: finer changes reuse the shown envelope.
        return self._key(1.0)

    @property
    def coarse_key(self) -> tuple:
        """The key at the coarse envelope's resolution: its cells (3.5 m/s x 1.5 deg, 3.3x the exact
        grid's) are wider than what a 4x finer change of the inputs moves, so a coarse envelope
        applies while the estimate stays within 4 of the exact key's steps."""
        return self._key(4.0)

    def _key(self, scale: float) -> tuple:
        c = self.condition
        scales = (round(c.lift_scale / (0.005 * scale)), round(c.drag_scale / (0.005 * scale)))
        # the posterior's width enters both sources as relative lift/drag scale margins (the robust
        # term of eq. 25, core.rcam.database.robust_scale_margins): quantised like the scales, so a
        # narrowing posterior replaces the more conservative envelope and a steady one keeps it
        margins = (0.0, 0.0) if self.sigma is None else robust_scale_margins(self.model, self.sigma)
        return scales + tuple(round(m / (0.005 * scale)) for m in margins) + self._configuration(scale)

    @property
    def coarse_configuration(self) -> tuple:
        """The coarse key without the lift and drag scales and their margins (what `CoarseFor.covers`
        compares through the posterior's ellipsoid)."""
        return self._configuration(4.0)

    def _configuration(self, scale: float) -> tuple:
        return self.aircraft_configuration(scale) + (
            round(math.degrees(self.phi) / (2.0 * scale)),
            round(self.altitude_m / (100.0 * scale)),
        )

    def aircraft_configuration(self, scale: float = 1.0) -> tuple:
        """The aircraft's own part of the configuration (alpha_max, stabilizer, thrust limit): what a
        configuration change alters, unlike the flown bank and altitude, which a manoeuvre moves."""
        c = self.condition
        return (
            None if c.alpha_max_rad is None else round(math.degrees(c.alpha_max_rad) / (0.1 * scale)),
            round(math.degrees(c.i_h_rad) / (0.1 * scale)),
            round(c.thrust_max_fraction / (0.005 * scale)),
        )


def ellipsoid_within(c_in, cov_in, c_out, cov_out, kappa: float) -> bool:
    """Whether {c: (c - c_in)^T cov_in^-1 (c - c_in) <= kappa^2} lies inside the same set of (c_out,
    cov_out). Sufficient test, by the triangle inequality in cov_out's metric (L L^T = cov_out): every
    c of the inner set is within |L^-1 (c_in - c_out)| + kappa sqrt(lambda_max(L^-1 cov_in L^-T)) of
    c_out. A singular cov_out is said to contain nothing."""
    try:
        L = np.linalg.cholesky(np.asarray(cov_out, dtype=float))
    except np.linalg.LinAlgError:
        return False
    shift = np.linalg.solve(L, np.asarray(c_in, dtype=float) - np.asarray(c_out, dtype=float))
    inner = np.linalg.solve(L, np.linalg.solve(L, np.asarray(cov_in, dtype=float)).T)  # L^-1 cov_in L^-T
    spread = float(np.linalg.eigvalsh(0.5 * (inner + inner.T))[-1])
    return float(np.linalg.norm(shift)) + kappa * math.sqrt(max(spread, 0.0)) <= kappa


@dataclass(frozen=True, eq=False)
class CoarseFor:
    """What a coarse envelope was solved for: the request's `coarse_key`, or, with a posterior, its
    `coarse_configuration` and the widened ellipsoid (c, cov) the solve is robust to (module
    docstring)."""

    key: tuple
    c: np.ndarray | None = None
    cov: np.ndarray | None = None  # what the solve is given as sigma: the posterior's, widened

    @classmethod
    def of(cls, req: EnvelopeRequest) -> CoarseFor:
        if req.sigma is None:
            return cls(req.coarse_key)
        sigma = np.asarray(req.sigma, dtype=float)
        return cls(req.coarse_configuration, np.asarray(req.model.c, dtype=float), COARSE_WIDENING**2 * sigma)

    def covers(self, req: EnvelopeRequest) -> bool:
        if self.cov is None or req.sigma is None:
            return self.cov is None and req.sigma is None and self.key == req.coarse_key
        return self.key == req.coarse_configuration and ellipsoid_within(
            req.model.c, req.sigma, self.c, self.cov, ROBUST_KAPPA
        )


@dataclass(frozen=True)
class EnvelopeView:
    """The envelope a frame is built from."""

    V: np.ndarray  # the envelope grid, also where trim existence is checked
    gamma: np.ndarray
    horizon_s: float
    envelope: object | None  # a ManeuveringEnvelope (core.rcam.envelope); None: none to show
    source: EnvelopeSource | None
    age_s: float | None  # None without an envelope
    exact_failed: bool = False  # the exact solve failed and no exact envelope is shown
    problem: str | None = None  # why the envelope was rejected, if it is to be reported
    # the shown envelope was solved for another aircraft configuration than the current estimate's
    # (EnvelopeRequest.aircraft_configuration): its limits belong to the old stabilizer or thrust
    other_configuration: bool = False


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
    without the intermediate snapshots (the display needs the final tubes only). Each tube on all
    cores, one after the other: the worker lives long and loaded that kernel at start (`_warm_worker`);
    on the 2-core machine that pair is faster than the two tubes side by side (bench/reach.py)."""
    from core.rcam.envelope import maneuvering_envelope

    env = maneuvering_envelope(model, V, gamma, phi=phi, beta=beta, horizon_s=horizon_s, sigma=sigma, all_cores=True)
    return replace(env, forward_tube=None, backward_tube=None)


def _coarse_solve(model, phi, beta, sigma, horizon_s, extent):
    """Coarse-worker entry point: core.rcam.envelope.coarse_envelope (plain numpy, nothing compiled)
    over the exact grid's extent."""
    from core.rcam.envelope import coarse_envelope

    return coarse_envelope(model, phi=phi, beta=beta, horizon_s=horizon_s, sigma=sigma, extent=extent)


def _worker_ready() -> None:
    """Submitted at start: a pool spawns its process at the first submission, so this starts the
    worker (its imports, the exact worker's kernel warm-up) while the server builds its simulator."""
    import core.rcam.envelope  # noqa: F401


def _warm_worker():
    from core.rcam.envelope import warm_up

    warm_up(all_cores=True)  # the kernels `_exact_solve` runs


def pool_broken(pool: ProcessPoolExecutor) -> bool:
    """Whether a worker of the pool has died. The executor's manager thread watches its workers'
    sentinels and marks the pool broken at once, idle or not, but says so only to the next submit
    (`_broken`; there is no public accessor)."""
    return bool(getattr(pool, "_broken", False))


def end_pool(pool: ProcessPoolExecutor, timeout_s: float = 2.0) -> None:
    """Shut the pool down and end its worker processes now: `shutdown(wait=False)` alone leaves a
    busy worker running its solve, and alive after the server has exited (it holds the resource
    tracker's pipe, so that stays too)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # pid -> Process, private too
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    deadline = time.monotonic() + timeout_s
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


class SupervisedWorker(abc.ABC):
    """The exact-solve worker's supervision, for an envelope source whose `start()` starts a one-process
    pool in `_pool` and submits `os.getpid` as `_probe`: a worker that dies is given up (its futures
    fail) and replaced after a growing back-off, its fault shown meanwhile. Called from the frame
    thread only (`_supervise_pool` per frame)."""

    _pool: ProcessPoolExecutor | None
    _future: object
    _probe: Future | None
    _backoff: Backoff
    _restart_at: float | None
    problems: dict[str, str]
    worker_fault: str | None
    worker_pid: int | None
    worker_restarts: int

    @abc.abstractmethod
    def start(self) -> None:
        """Start the pool (and its probe) if it is not running."""

    def _worker_died(self, now: float, err: BaseException | str) -> None:
        delay = self._backoff.failed()
        log.error("exact-solve worker died (%s); a new one starts in %.1f s", err, delay)
        self.worker_fault = f"exact-solve worker died; restarting (attempt {self._backoff.failures})"
        self.problems["exact"] = f"exact solve failed: worker process died ({err})"
        if self._pool is not None:
            end_pool(self._pool)
        self._pool, self._future, self._probe, self.worker_pid = None, None, None, None
        self._restart_at = now + delay

    def _supervise_pool(self, now: float) -> None:
        if self._pool is None:
            if self._restart_at is not None and now >= self._restart_at:
                self._restart_at = None
                self.worker_restarts += 1
                self.start()
            return
        if self._probe is not None and self._probe.done():
            probe, self._probe = self._probe, None
            try:
                self.worker_pid = probe.result()
                self.worker_fault = None
            except BrokenProcessPool as err:
                return self._worker_died(now, err)
        if pool_broken(self._pool):
            self._worker_died(now, "process pool broken")


@dataclass
class Shown:
    envelope: object
    key: tuple | CoarseFor  # CoarseFor for a coarse envelope
    source: EnvelopeSource
    matched_wall: float  # last time it applied to the estimate
    window_start_s: float | None = None  # the request's (EnvelopeRequest.window_start_s)

    def applies(self, req: EnvelopeRequest) -> bool:
        return self.key.covers(req) if isinstance(self.key, CoarseFor) else self.key == req.key

    def moved_within(self, req: EnvelopeRequest) -> bool:
        """An exact envelope solved for req's configuration, bank and altitude, for a posterior at
        most NEAR_KEY_STEPS key steps narrower than req's in its robust margins and any amount
        wider: req differs by the estimate's move and a narrowing posterior only, not by a widened
        one (a detected change) or a manoeuvre."""
        key = self.key
        if isinstance(key, CoarseFor) or not self._exact_for_the_flight_of(req):
            return False
        # a posterior that has narrowed by any amount: the shown envelope is the more conservative
        # one (robust to the wider posterior), the database's answer more conservative still
        return all(b - a <= NEAR_KEY_STEPS for a, b in zip(key[2:4], req.key[2:4], strict=True))

    def widened_in_window(self, req: EnvelopeRequest) -> bool:
        """An exact envelope solved for req's configuration, bank and altitude within the same
        identification window (no restart since), for a posterior of any width: the posterior of a
        window of a few seconds (after a change) widens and narrows from update to update (its
        drag margin, the largest relative sigma over [alpha_min, alpha_max], went 0.07 -> 0.19 ->
        0.09 in 1 s after an icing step, at its alpha_max end) while the exact envelopes for
        consecutive updates differed by 1-2 kt, and the database's answer, 3-7 kt more conservative,
        flashed up for the 2-3 frames of each solve. A restart (a detected change) is not this."""
        return (
            self._exact_for_the_flight_of(req)
            and self.window_start_s is not None
            and self.window_start_s == req.window_start_s
        )

    def _exact_for_the_flight_of(self, req: EnvelopeRequest) -> bool:
        """An exact envelope solved for req's configuration, bank and altitude (the key after the
        scales and their margins)."""
        return self.source == "exact" and not isinstance(self.key, CoarseFor) and self.key[4:] == req.key[4:]

    def near(self, req: EnvelopeRequest) -> bool:
        """`moved_within` with the lift and drag scales each within NEAR_KEY_STEPS key steps of
        req's: the estimate's noise, its slow drift and a narrowing posterior. It stays up until the
        exact solve for req ends, instead of the database's answer, which is the more conservative one
        by 3-7 kt on the speed tape (each corner of its robust box has its own trim envelope as the
        target, the exact solve the estimate's, core.rcam.database.robust_scale_margins)."""
        key = self.key
        return (
            not isinstance(key, CoarseFor)
            and self.moved_within(req)
            and all(abs(a - b) <= NEAR_KEY_STEPS for a, b in zip(key[:2], req.key[:2], strict=True))
        )

    def same_aircraft(self, req: EnvelopeRequest) -> bool:
        """Solved for req's aircraft configuration, at the resolution of its own key (a key ends in
        the aircraft configuration's 3 entries and the flight's 2: EnvelopeRequest._configuration)."""
        if isinstance(self.key, CoarseFor):
            return self.key.key[:3] == req.aircraft_configuration(4.0)
        return self.key[-5:-2] == req.aircraft_configuration()


class EnvelopeManager(SupervisedWorker):
    """Keeps the envelope shown on the PFD current. Called from the frame thread only."""

    def __init__(
        self,
        db=None,
        V=None,
        gamma=None,
        horizon_s: float = 5.0,
        exact: bool = True,
        on_solved: Callable[[], None] | None = None,
    ):
        """on_solved: called (from the pool's thread) when an exact solve ends, so the frame thread
        can show it at once instead of at its next tick (up to a frame period later)."""
        self.db = db
        self.on_solved = on_solved
        self.V = np.asarray(V if V is not None else db.V, dtype=float)
        self.gamma = np.asarray(gamma if gamma is not None else db.gamma, dtype=float)
        self.horizon_s = horizon_s
        self.exact = exact
        self.shown: Shown | None = None
        self._request: EnvelopeRequest | None = None  # the last update's
        self.problems: dict[str, str] = {}  # "database" / "exact" -> last failure
        self.last_exact_solve_s: float | None = None
        self.last_database_s: float | None = None
        self.exact_solves = 0
        self._pool: ProcessPoolExecutor | None = None
        self._future: Future | None = None
        self._future_key: tuple | None = None
        self._future_window: float | None = None  # the submitted request's window_start_s
        self._future_submitted = 0.0
        self._exact_key_done: tuple | None = None
        self._waiting_since: float | None = None  # a moved estimate waits for its exact solve (EXACT_WAIT_S)
        self._database_key_tried: tuple | None = None
        self.worker_fault: str | None = None  # the worker died; cleared once a replacement runs
        self.worker_pid: int | None = None
        self.worker_restarts = 0
        self._backoff = Backoff()
        self._restart_at: float | None = None
        self._probe: Future | None = None
        self._coarse_pool: ProcessPoolExecutor | None = None
        self._coarse: tuple[Future, CoarseFor, float] | None = None  # (future, solved for, submitted)
        self._coarse_done: CoarseFor | None = None
        self._coarse_ready: Future | None = None  # the coarse worker's start-up (its imports)
        self._exact_deferred = False  # the exact worker waits for the first coarse envelope (`start`)
        self._started = time.monotonic()

    # -- worker process
    def start(self) -> None:
        """Without a database the coarse worker (`start_coarse`), and the exact-solve worker (it loads
        or, on a fresh machine, compiles its kernels first: 25-50 s of a core, then reports its pid):
        at once, or while the coarse worker runs once it has shown its first envelope (at the latest
        EXACT_START_DELAY_S later), so that a compilation does not slow the coarse worker's start-up and
        first solve, which the first envelope of a fresh machine waits for."""
        self.start_coarse()
        self._exact_deferred = self._coarse_pool is not None and self.shown is None
        if not self._exact_deferred:
            self._start_exact()

    def _start_exact(self) -> None:
        if self.exact and self._pool is None:
            log.info(
                "exact-solve worker starting: loading the level-set kernels (compiling them takes "
                "25-50 s the first time on a machine)"
            )
            self._pool = ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context("spawn"), initializer=_warm_worker
            )
            self._probe = self._pool.submit(os.getpid)

    def start_coarse(self) -> None:
        """Without a database and before the first exact solve: the coarse worker, whose uncompiled
        solves give the first envelopes (module docstring)."""
        if not self.exact or self.db is not None or self.exact_solves or self._coarse_pool is not None:
            return
        log.info(
            "coarse worker starting: first envelopes from uncompiled 31 x 31 solves until the exact solves are ready"
        )
        self._started = time.monotonic()
        self._coarse_pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
        self._coarse_ready = self._coarse_pool.submit(_worker_ready)

    def stop(self) -> None:
        self._restart_at, self._exact_deferred = None, False
        if self._pool is not None:
            end_pool(self._pool)
            self._pool = None
        self._stop_coarse()

    def _stop_coarse(self) -> None:
        if self._coarse_pool is not None:
            end_pool(self._coarse_pool)  # its process too: nothing may outlive the server
            self._coarse_pool, self._coarse = None, None

    def _supervise_worker(self, now: float) -> None:
        if self._exact_deferred and (self.shown is not None or now - self._started >= EXACT_START_DELAY_S):
            self._exact_deferred = False
            self._start_exact()
        self._supervise_pool(now)

    # -- per frame
    def update(self, req: EnvelopeRequest, now: float) -> None:
        key = req.key
        shown = self.shown
        self._request = req
        if shown is not None and (shown.applies(req) or shown.near(req)):
            shown.matched_wall = now
            self._waiting_since = None
        elif self._waits_for_exact(req, now):
            pass  # the shown exact envelope ages (EnvelopeView.age_s) while the solve below runs
        elif self.db is not None and self._database_key_tried != key:
            self._from_database(req, now)
        self._poll_exact(req, now)
        self._poll_coarse(req, now)

    def _waits_for_exact(self, req: EnvelopeRequest, now: float) -> bool:
        """Whether the shown exact envelope stays up while the exact solve for req runs: req moved
        within it (`Shown.moved_within`) or its posterior widened within the same identification
        window (`Shown.widened_in_window`), the worker is up (it solves req next, `_poll_exact`),
        and EXACT_WAIT_S has not passed since the estimate left the shown envelope."""
        shown = self.shown
        if shown is None or self.worker_pid is None or self.worker_fault:
            return False
        if not (shown.moved_within(req) or shown.widened_in_window(req)):
            return False
        if self._waiting_since is None:
            self._waiting_since = now
        return now - self._waiting_since < EXACT_WAIT_S

    def view(self, now: float) -> EnvelopeView:
        """The shown envelope as of `now` (after `update`). The manager's `problems` are not
        reported per frame: a rejected computation leaves the last good envelope on display."""
        shown, req = self.shown, self._request
        exact_failed = "exact" in self.problems and (shown is None or shown.source != "exact")
        return EnvelopeView(
            V=self.V,
            gamma=self.gamma,
            horizon_s=self.horizon_s,
            envelope=None if shown is None else shown.envelope,
            source=None if shown is None else shown.source,
            age_s=None if shown is None else now - shown.matched_wall,
            exact_failed=exact_failed,
            other_configuration=shown is not None and req is not None and not shown.same_aircraft(req),
        )

    def _show(self, env, key, source, now, window_start_s: float | None = None) -> None:
        self.shown = Shown(envelope=env, key=key, source=source, matched_wall=now, window_start_s=window_start_s)

    def _from_database(self, req: EnvelopeRequest, now: float) -> None:
        self._database_key_tried = req.key
        t0 = time.perf_counter()
        try:
            # robust to the estimate's posterior and at the model's density, as the exact solve is
            env = self.db.interpolate(req.condition, phi=req.phi, sigma=req.sigma, rho=req.model.rho)
            problem = envelope_problem(env)
        except ValueError as err:  # a condition the lattice does not span: the exact solve covers it
            log.info("database does not cover the condition (%s); waiting for the exact solve", err)
            problem = f"database: {err}"
        except Exception as err:  # a failing computation never kills the loop
            log.exception("database interpolation failed")
            problem = f"database interpolation failed: {err}"
        self.last_database_s = time.perf_counter() - t0
        if problem is None:
            self._show(env, req.key, "database", now, req.window_start_s)
            self.problems.pop("database", None)
        else:
            self.problems["database"] = problem

    def _poll_exact(self, req: EnvelopeRequest, now: float) -> None:
        self._supervise_worker(now)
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
                return self._worker_died(now, err)
            except Exception as err:
                log.exception("exact solve failed")
                problem = f"exact solve failed: {err}"
            if problem is None:
                self._backoff.succeeded()
                if self.exact_solves == 0:
                    log.info(
                        "first exact envelope %.1f s after the workers started (solve %.2f s)%s",
                        time.monotonic() - self._started,
                        getattr(env, "solve_s", math.nan),
                        "; coarse solves stopped" if self._coarse_pool is not None else "",
                    )
                    self._stop_coarse()
                self.exact_solves += 1
                self.last_exact_solve_s = float(getattr(env, "solve_s", math.nan))
                self.problems.pop("exact", None)
                # The solve is for the estimate at submission (about one solve time ago): newer than
                # anything shown unless a database envelope for the current estimate is up.
                current_db = self.shown is not None and self.shown.source == "database" and self.shown.key == key
                if fkey == key or not current_db:
                    when = now if fkey == key else self._future_submitted
                    self._show(env, fkey, "exact", when, self._future_window)
            else:
                self.problems["exact"] = problem
        shown_exact = self.shown is not None and self.shown.source == "exact" and self.shown.key == key
        if self._future is None and not shown_exact and self._exact_key_done != key and self._pool is not None:
            self._future_key, self._future_window = key, req.window_start_s
            self._future_submitted = now
            try:
                self._future = self._pool.submit(
                    _exact_solve, req.model, self.V, self.gamma, req.phi, req.beta, req.sigma, self.horizon_s
                )
            except (BrokenProcessPool, RuntimeError) as err:  # RuntimeError: shut down after a death
                return self._worker_died(now, err)
            on_solved = self.on_solved
            if on_solved is not None:
                self._future.add_done_callback(lambda _: on_solved())

    @property
    def solving(self) -> bool:
        return self._future is not None

    def _poll_coarse(self, req: EnvelopeRequest, now: float) -> None:
        """Until the first exact solve: one coarse solve at a time for the current estimate, shown
        unless an exact or database envelope is up."""
        if self._coarse_pool is None:
            return
        if self._coarse is not None and self._coarse[0].done():
            fut, solved_for, submitted = self._coarse
            self._coarse, self._coarse_done = None, solved_for
            try:
                env = fut.result()
                problem = envelope_problem(env)
            except Exception as err:  # a failing computation never kills the loop
                log.exception("coarse solve failed")
                problem = f"coarse solve failed: {err}"
            if problem is not None:
                self.problems["coarse"] = problem
            elif self.shown is None or self.shown.source == "coarse":
                if self.shown is None:
                    log.info(
                        "first envelope from the coarse solve %.1f s after the workers started (solve %.2f s)",
                        time.monotonic() - self._started,
                        env.solve_s,
                    )
                self.problems.pop("coarse", None)
                self._show(env, solved_for, "coarse", now if solved_for.covers(req) else submitted)
        stale = self.shown is None or (self.shown.source == "coarse" and not self.shown.applies(req))
        done = self._coarse_done is not None and self._coarse_done.covers(req)
        # nothing is queued while the worker starts up (seconds): the first solve is then for the estimate
        # current when it can start, not for the one of the first frame, which the identification has left
        starting = self._coarse_ready is not None and not self._coarse_ready.done()
        if self._coarse is None and stale and not done and not starting:
            solve_for = CoarseFor.of(req)
            extent = ((self.V[0], self.V[-1]), (self.gamma[0], self.gamma[-1]))
            fut = self._coarse_pool.submit(
                _coarse_solve, req.model, req.phi, req.beta, solve_for.cov, self.horizon_s, extent
            )
            if self.on_solved is not None:
                on_solved = self.on_solved
                fut.add_done_callback(lambda _: on_solved())
            self._coarse = (fut, solve_for, now)
