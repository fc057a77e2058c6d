"""Keeps the damaged Citation's envelope current while it flies (the server's frame thread).

Per flight condition and damage (`CitationKey`: Mach to 0.01, altitude to 250 m, tail loss to
0.1 %) the shown sets come from, best first:

1. an exact solve at that key (core/citation/online.py `solve_sets`, product grid), labelled `exact`;
2. the envelope database interpolated at the current Mach, altitude and loss (the paper's on-line
   path), labelled `database`: shown in the frame that first has the new key;
3. the last exact sets of another key, with `other_configuration` set (the frame is `degraded`
   until the new key's sets are in).

The exact solves and the level-flight speed sweeps (the speed tape's limits) run in one worker
process, so that neither their numerics nor a first compilation hold the frame thread: the speed
sweep first (0.14 s: the database has no speed limits), then the lateral set (0.2 s), then the
longitudinal set (0.5-1.3 s). The database is
interpolated once per key on the frame thread (5-40 ms, the first time a case is read from the
store), so that a frame's slices read one field (1-2 ms). A worker that
dies is replaced after a growing back-off (core/backoff.py), its fault reported meanwhile.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import time
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from core.backoff import Backoff
from core.citation.online import LevelFlightSpeeds, SafeSets, database_sets, level_flight_speeds, solve_sets
from core.estimator.envelope_manager import SupervisedWorker, end_pool

log = logging.getLogger("sfe.runtime")

MACH_STEP = 0.01
ALTITUDE_STEP_M = 250.0
LOSS_STEP_PERCENT = 0.1
KEPT_KEYS = 8  # exact results kept per kind (a flight revisits few conditions)
MOTIONS = ("lateral", "longitudinal")


@dataclass(frozen=True)
class CitationKey:
    mach: float
    altitude_m: float
    tail_loss_percent: float

    @classmethod
    def of(cls, mach: float, altitude_m: float, tail_loss_percent: float) -> CitationKey:
        return cls(
            round(round(mach / MACH_STEP) * MACH_STEP, 4),
            round(altitude_m / ALTITUDE_STEP_M) * ALTITUDE_STEP_M,
            round(round(tail_loss_percent / LOSS_STEP_PERCENT) * LOSS_STEP_PERCENT, 3),
        )

    @property
    def speeds_key(self) -> tuple[float, float]:
        return (self.altitude_m, self.tail_loss_percent)


@dataclass(frozen=True)
class CitationView:
    """What a frame shows: the sets per motion (None: none yet), the speed sweep, and their labels."""

    longitudinal: SafeSets | None
    lateral: SafeSets | None
    speeds: LevelFlightSpeeds | None
    source: str | None  # "exact" when every shown set is, "database" when any comes from it
    other_configuration: bool  # a shown set is another key's (a re-solve for this one is under way)
    age_s: float | None  # since the shown sets last matched the current key
    problem: str | None  # a failed solve, shown as a status reason

    @property
    def complete(self) -> bool:
        return self.longitudinal is not None and self.lateral is not None


def _lru_put(cache: OrderedDict, key, value) -> None:
    cache[key] = value
    cache.move_to_end(key)
    while len(cache) > KEPT_KEYS:
        cache.popitem(last=False)


class CitationEnvelopes(SupervisedWorker):
    """The frame thread's source of Citation sets (module docstring); `db` the two motions'
    EnvelopeDatabase (None without a database)."""

    def __init__(self, exact: bool = True, on_solved: Callable[[], None] | None = None):
        self.exact = exact
        self.on_solved = on_solved
        self.db: dict | None = None  # motion -> EnvelopeDatabase
        self.problems: dict[str, str] = {}
        self.exact_solves = 0
        self.last_exact_solve_s: float | None = None
        self.last_database_s: float | None = None
        self.worker_pid: int | None = None
        self.worker_restarts = 0
        self.worker_fault: str | None = None
        self._solved: dict[str, OrderedDict] = {m: OrderedDict() for m in MOTIONS}
        self._interpolated: dict[str, OrderedDict] = {m: OrderedDict() for m in MOTIONS}
        self._speeds: OrderedDict = OrderedDict()
        self._latest: dict[str, tuple[CitationKey, SafeSets]] = {}  # motion -> the newest exact
        self._pool: ProcessPoolExecutor | None = None
        self._future: tuple[Future, str, CitationKey, float] | None = None  # (future, kind, key, submitted)
        self._probe: Future | None = None
        self._backoff = Backoff()
        self._restart_at: float | None = None
        self._matched_at: float | None = None
        # (motion, key) -> why it has no set: the solve found no trim set there (the paper's empty
        # envelope, e.g. 100 % loss), so no other condition's set stands in for it
        self._failed: dict[tuple[str, CitationKey], str] = {}
        self._view: CitationView | None = None

    # -- the database
    def attach_database(self, dbs: dict) -> None:
        self.db = dbs
        self._failed.clear()
        for kept in self._interpolated.values():
            kept.clear()

    def _database_sets(self, motion: str, key: CitationKey) -> SafeSets | None:
        """The database interpolated at the key (kept: a frame's slices then read one field)."""
        if self.db is None or motion not in self.db:
            return None
        kept = self._interpolated[motion]
        if key not in kept:
            t0 = time.perf_counter()
            try:
                sets = database_sets(self.db[motion], key.mach, key.altitude_m, key.tail_loss_percent)
            except ValueError as err:  # the condition leaves the database's lattice
                self.problems["database"] = f"{motion} database: {err}"
                return None
            self.last_database_s = time.perf_counter() - t0
            self.problems.pop("database", None)
            _lru_put(kept, key, sets)
        return kept[key]

    # -- the worker
    def start(self) -> None:
        if self.exact and self._pool is None:
            log.info("Citation exact-solve worker starting (compiles its kernels the first time on a machine)")
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))
            self._probe = self._pool.submit(os.getpid)

    def start_coarse(self) -> None:
        """The RCAM's manager starts a coarse worker here; the Citation's sets have none."""

    def stop(self) -> None:
        self._restart_at = None
        if self._pool is not None:
            end_pool(self._pool)
            self._pool, self._future = None, None

    @property
    def solving(self) -> bool:
        return self._future is not None

    @property
    def shown(self) -> CitationView | None:
        return self._view

    def _collect(self, now: float) -> None:
        if self._future is None or not self._future[0].done():
            return
        future, kind, key, submitted = self._future
        self._future = None
        try:
            result = future.result()
        except BrokenProcessPool as err:
            return self._worker_died(now, err)
        except ValueError as err:  # no trim set at this condition: the paper's empty envelope
            self._failed[(kind, key)] = f"no safe envelope: {err}"
            return
        self._backoff.succeeded()
        if kind == "speeds":
            _lru_put(self._speeds, key.speeds_key, result)
            return
        self.exact_solves += 1
        self.last_exact_solve_s = now - submitted
        self.problems.pop("exact", None)
        _lru_put(self._solved[kind], key, result)
        self._latest[kind] = (key, result)

    def _submit_next(self, now: float, key: CitationKey) -> None:
        """One job at a time for the current key: the speed sweep (the database has no speed limits),
        the lateral set, the longitudinal set."""
        if self._pool is None or self._future is not None or self._probe is not None:
            return
        jobs = [(m, solve_sets, (m, key.mach, key.altitude_m, key.tail_loss_percent)) for m in MOTIONS]
        jobs.insert(0, ("speeds", level_flight_speeds, (key.tail_loss_percent, key.altitude_m)))
        for kind, fn, args in jobs:
            done = key.speeds_key in self._speeds if kind == "speeds" else key in self._solved[kind]
            if done or (kind, key) in self._failed:
                continue
            future = self._pool.submit(fn, *args)
            if self.on_solved is not None:
                future.add_done_callback(lambda _f: self.on_solved())  # type: ignore[misc]
            self._future = (future, kind, key, now)
            return

    def _no_trim(self, motion: str, key: CitationKey) -> str | None:
        """Why `motion` has no set at `key`: its solve found no trim set there, or (until a solve at
        `key` itself finds one) at another condition with the same loss: a loss without a trim set
        does not get another loss's sets while the flight condition drifts."""
        if (motion, key) in self._failed:
            return self._failed[(motion, key)]
        if key in self._solved[motion]:
            return None
        loss = key.tail_loss_percent
        same = [why for (m, k), why in self._failed.items() if m == motion and k.tail_loss_percent == loss]
        return same[-1] if same else None

    # -- per frame
    def update(self, mach: float, altitude_m: float, tail_loss_percent: float, now: float) -> CitationView:
        """The sets for the current condition (module docstring); submits what is missing."""
        key = CitationKey.of(mach, altitude_m, tail_loss_percent)
        self._supervise_pool(now)
        self._collect(now)
        if self.exact:
            self._submit_next(now, key)
        sets: dict[str, SafeSets | None] = {}
        other = False
        empty = [why for why in (self._no_trim(m, key) for m in MOTIONS) if why is not None]
        for motion in MOTIONS:
            if self._no_trim(motion, key) is not None:
                sets[motion] = None
                continue
            chosen = self._solved[motion].get(key) or self._database_sets(motion, key)
            if chosen is None and motion in self._latest:
                chosen, other = self._latest[motion][1], True
            sets[motion] = chosen
        shown = [s for s in sets.values() if s is not None]
        if shown and not other:
            self._matched_at = now
        source = None
        if shown:
            source = "database" if any(s.source == "database" for s in shown) else "exact"
        problem = empty[0] if empty else None
        self._view = CitationView(
            longitudinal=sets["longitudinal"],
            lateral=sets["lateral"],
            speeds=self._speeds.get(key.speeds_key),
            source=source,
            other_configuration=other,
            age_s=None if self._matched_at is None else now - self._matched_at,
            problem=problem,
        )
        return self._view
