"""The envelope database of seed 001 (Fig. 1, Tables 7-8): build offline, interpolate on-line.

Build. A database is a list of cases, each solved by a *case function* (any picklable callable
`case -> CaseResult`) and kept in an `EnvelopeStore`. `build` runs the pending cases through Dask:
a `dask.distributed.LocalCluster` by default, an existing cluster by its scheduler address, or
in-process ("serial"). A case whose function raises ValueError (e.g. no trim set to start from) is
reported as failed and stored as nothing. Cases already complete in the store are skipped, so an interrupted build
resumes where it stopped; results are written by the client as they arrive (one writer, no locks),
and a tqdm bar shows progress. The solver is deterministic cell by cell, so a database built on a
cluster equals the serial one bit for bit (tests/test_envelope_db_build.py).

Citation cases. `CitationCase` = motion (longitudinal alpha-theta-q / lateral beta-r), Mach, ISA
altitude, vertical-tail loss, with the grid and solver settings; `paper_cases` gives the lattice of
the paper: flight conditions Mach 0.2/0.3/0.4 at sea level and Mach 0.4 at 0/5000/10000 m, tail
loss 0/25/50/75/100 %, one solve per case up to the longest horizon with snapshots every 0.25 s, so
the horizons 0.5-1.5 s all come from one tube (the tube is monotone in the horizon).

Interpolation. A query (Mach, altitude, loss, horizon) becomes a weighted sum over stored cases.
Per axis the weights are those of a polynomial in that coordinate (`polynomial_weights`):
* "local": through the degree + 1 nearest nodes (Lagrange; exact at every node);
* "fit": least squares over all nodes of the axis, the regression the paper uses for Tables 7-8.
Linear (degree 1) in Mach and altitude, quadratic (degree 2, the paper's model) or linear in loss.
The paper's flight conditions form an "L" (a Mach line at sea level, an altitude line at Mach 0.4),
so the flight-condition weights are w_Mach(M) on the sea-level line + w_alt(h) on the Mach 0.4 line
- (the corner), a plane through the L that reduces to plain 1-D interpolation on either line.
The same weights apply to the value functions (cell by cell, then {v <= 0}) and to the stored size
metric (% of grid nodes inside), so both interpolations of the paper come from one place. Value
functions are interpolated as the stored signed distances of the sets by default (the solver's
tube values are frozen inside the set and are no distance); source="value" uses the raw values.
Between stored horizons the value is linear in the horizon.
"""
from __future__ import annotations

import logging
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Iterable, Sequence

import numba as nb
import numpy as np

from core.envdb.store import FIELDS, CaseResult, EnvelopeStore, case_id
from core.runtime_env import configure_process

DIRECTIONS = ("forward", "backward")
SEA_LEVEL_MACHS = (0.2, 0.3, 0.4)
MACH_04_ALTITUDES_M = (0.0, 5000.0, 10000.0)
TAIL_LOSSES_PERCENT = (0.0, 25.0, 50.0, 75.0, 100.0)
LATERAL_TAIL_LOSSES_PERCENT = (0.0, 25.0, 50.0, 75.0)    # Fig. 29(d): no rudder, no lateral set at 100 %
REFERENCE_MACH = 0.4        # corner of the paper's "L" of flight conditions
REFERENCE_ALTITUDE_M = 0.0
HORIZON_STEP_S = 0.25
MAX_HORIZON_S = 1.5


# ----------------------------------------------------------------------------- generic build

@dataclass
class BuildReport:
    computed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)     # case id -> why (e.g. no trim set to start from)
    wall_s: float = 0.0
    scheduler: str = ""


def _run_case(case_function: Callable, case, threads: int) -> CaseResult:
    """Worker side: pin numba's thread count (no oversubscription of the cores), then solve."""
    if threads:
        nb.set_num_threads(max(1, min(threads, nb.config.NUMBA_NUM_THREADS)))
    result = case_function(case)
    if result.coords != case.coords:
        raise ValueError(f"case function returned coords {result.coords}, expected {case.coords}")
    return result.with_distances()


def build(store: EnvelopeStore, cases: Sequence, case_function: Callable, scheduler: str = "local",
          n_workers: int = 2, threads_per_case: int = 1, progress: bool = True) -> BuildReport:
    """Solve every case not yet complete in `store` (module docstring). `scheduler`: "local" (a
    LocalCluster of `n_workers` processes), "serial" (this process), or a scheduler address."""
    t0 = time.perf_counter()
    report = BuildReport(scheduler=scheduler)
    pending = []
    for case in cases:
        (report.skipped if store.has(case_id(case.coords)) else pending).append(case)
    report.skipped = [case_id(c.coords) for c in report.skipped]
    from tqdm import tqdm
    bar = tqdm(total=len(pending), desc=f"envelope cases ({len(report.skipped)} already stored)",
               unit="case", file=sys.stderr, disable=not progress)
    try:
        if scheduler == "serial":
            for case in pending:
                try:
                    report.computed.append(store.write(_run_case(case_function, case, 0)))
                except ValueError as err:
                    report.failed[case_id(case.coords)] = str(err)
                bar.update(1)
        elif pending:
            _build_distributed(store, pending, case_function, scheduler, n_workers, threads_per_case,
                               report, bar)
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - t0
    return report


def _build_distributed(store, pending, case_function, scheduler, n_workers, threads, report, bar):
    from dask.distributed import Client, LocalCluster, as_completed
    if scheduler == "local":
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler)
    try:
        # the workers of a cluster started elsewhere did not inherit this process's numba / OpenMP
        # settings (core/runtime_env.py); a LocalCluster's did, and there this changes nothing
        client.run(configure_process)
        futures = [client.submit(_run_case, case_function, case, threads, pure=False, key=f"case-{case_id(case.coords)}")
                   for case in pending]
        by_key = {f.key: c for f, c in zip(futures, pending)}
        for future in as_completed(futures):
            err = future.exception()
            if isinstance(err, ValueError):
                report.failed[case_id(by_key[future.key].coords)] = str(err)
            elif err is not None:
                raise err
            else:
                report.computed.append(store.write(future.result()))
            future.release()
            bar.update(1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------------------- Citation cases

@dataclass(frozen=True)
class CitationCase:
    motion: str                       # "longitudinal" | "lateral"
    mach: float
    altitude_m: float
    tail_loss_percent: float
    shape: tuple[int, ...] | None = None     # None: Table 3 / Table 6 node counts
    horizon_s: float = MAX_HORIZON_S
    horizon_step_s: float = HORIZON_STEP_S
    scheme: str = "weno5"
    order: int = 3
    cfl: float = 1.2
    # narrow band half-width in cells (core/hj/band.py), 0: every cell every step. 16 cells update
    # only the cells near the front (bench/citation_reach.py times both ways) with masks within
    # 0.005 IoU of the every-cell solve's own accuracy against a 598^2 reference (lateral), and at
    # IoU >= 0.995 with the every-cell masks (both motions, every output). 8 cells fail early on the
    # thin lateral backward set (IoU 0.83 at 0.25 s): stale values at the band's edge flip the sign
    # of the almost flat value function ahead of its tips.
    band_cells: int = 16
    target: str = "box"

    @property
    def coords(self) -> dict:
        return {"motion": self.motion, "mach": float(self.mach), "altitude_m": float(self.altitude_m),
                "tail_loss_percent": float(self.tail_loss_percent)}

    def solver_settings(self) -> "SolverSettings":
        from core.hj.solver import SolverSettings
        return SolverSettings(scheme=self.scheme, order=self.order, cfl=self.cfl, band_cells=self.band_cells,
                              n_outputs=self.n_outputs)

    @property
    def n_outputs(self) -> int:
        n = self.horizon_s / self.horizon_step_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError(f"horizon_s {self.horizon_s:g} is not a multiple of horizon_step_s {self.horizon_step_s:g}")
        return int(round(n))


def paper_flight_conditions() -> list[tuple[float, float]]:
    """(Mach, altitude) of seed 001 Sec. V-VI: Mach 0.2-0.4 at sea level, Mach 0.4 at 0-10000 m."""
    fcs = [(m, REFERENCE_ALTITUDE_M) for m in SEA_LEVEL_MACHS]
    return fcs + [(REFERENCE_MACH, h) for h in MACH_04_ALTITUDES_M if h != REFERENCE_ALTITUDE_M]


def paper_cases(motion: str, losses: Iterable[float] | None = None,
                flight_conditions: Iterable[tuple[float, float]] | None = None, **settings) -> list[CitationCase]:
    """Every flight condition x every tail loss (default: 0-100 % longitudinal, 0-75 % lateral)."""
    fcs = paper_flight_conditions() if flight_conditions is None else list(flight_conditions)
    if losses is None:
        losses = TAIL_LOSSES_PERCENT if motion == "longitudinal" else LATERAL_TAIL_LOSSES_PERCENT
    return [CitationCase(motion, m, h, loss, **settings) for (m, h) in fcs for loss in losses]


def solve_citation_case(case: CitationCase) -> CaseResult:
    """Case function of the Citation database: forward and backward tubes of one case."""
    from core.citation.model import citation_model
    from core.citation.reach import envelopes
    model = citation_model(case.tail_loss_percent, case.mach, case.altitude_m)
    settings = case.solver_settings()
    t0 = time.perf_counter()
    env = envelopes(model, case.motion, case.shape, case.horizon_s, case.n_outputs, settings, case.target)
    solve_s = time.perf_counter() - t0
    solver = {k: v for k, v in asdict(settings).items() if k != "n_outputs"}
    solver.update({"n_outputs": case.n_outputs, "dt_s": env.forward.dt, "steps": env.forward.steps})
    metadata = {
        "aircraft": "citation", "V_mps": model.condition.V, "rho_kgpm3": model.condition.rho,
        "target": case.target, "trim_box": [list(b) for b in env.target.box],
        "trim_points": env.target.trim_points,
        "alpha_trim_rad": env.target.alpha_trim, "theta_trim_rad": env.target.theta_trim,
        "inputs": list(env.system.inputs), "input_lo": env.system.u_lo.tolist(), "input_hi": env.system.u_hi.tolist(),
        "mass_kg": float(model.mass.mass), "derivatives": model.derivatives.as_dict(),
    }
    return CaseResult(coords=case.coords, grid=env.grid, axes=env.axes, units=env.units,
                      horizons_s=env.forward.times, target=env.target.values,
                      forward=env.forward.values, backward=env.backward.values,
                      solver=solver, metadata=metadata, solve_s=solve_s)


# ----------------------------------------------------------------------------- interpolation

def polynomial_weights(nodes, x: float, degree: int, mode: str = "local") -> np.ndarray:
    """Weights w with sum_i w_i y_i = p(x) for the polynomial p of `degree` in the node coordinate:
    "local" interpolates the degree + 1 nearest nodes, "fit" is the least-squares fit over all."""
    nodes = np.asarray(nodes, dtype=float)
    if mode not in ("local", "fit"):
        raise ValueError(f"interpolation mode {mode!r} not in ['local', 'fit']")
    if degree < 0 or nodes.size < degree + 1:
        raise ValueError(f"degree {degree} needs at least {degree + 1} nodes, have {nodes.size}")
    w = np.zeros(nodes.size)
    exact = np.flatnonzero(np.isclose(nodes, x, rtol=0.0, atol=1e-9 * max(1.0, np.abs(nodes).max())))
    if mode == "local" and exact.size:
        w[exact[0]] = 1.0
        return w
    scale = max(np.ptp(nodes), 1e-12)
    if mode == "local":
        use = np.sort(np.argsort(np.abs(nodes - x), kind="stable")[: degree + 1])
    else:
        use = np.arange(nodes.size)
    z = (nodes[use] - nodes.mean()) / scale
    zx = (x - nodes.mean()) / scale
    V = np.vander(z, degree + 1, increasing=True)
    w[use] = np.vander(np.array([zx]), degree + 1, increasing=True)[0] @ np.linalg.pinv(V)
    return w


@dataclass(frozen=True)
class Method:
    """How a query interpolates: polynomial degree per axis and local vs least-squares fit."""
    damage_degree: int = 2
    flight_degree: int = 1
    mode: str = "local"


def _check_range(name: str, value: float, nodes, unit: str) -> None:
    lo, hi = float(np.min(nodes)), float(np.max(nodes))
    if not lo - 1e-9 <= value <= hi + 1e-9:
        raise ValueError(f"{name} {value:g} is outside the database range [{lo:g}, {hi:g}] {unit}")


class EnvelopeDatabase:
    """On-line side: interpolated value functions and size metrics of one motion (module docstring).

    Arrays are read from the store on first use and kept in memory (lazy, per case snapshot)."""

    def __init__(self, store: EnvelopeStore | str, motion: str):
        self.store = store if isinstance(store, EnvelopeStore) else EnvelopeStore(store, mode="r")
        self.motion = motion
        self.cases = {}
        for stored in self.store.cases():
            c = stored.coords
            if c.get("motion") == motion:
                self.cases[(c["mach"], c["altitude_m"], c["tail_loss_percent"])] = stored
        if not self.cases:
            raise ValueError(f"the store {self.store.path} holds no complete {motion} case")
        first = next(iter(self.cases.values()))
        self.grid = first.grid
        self.horizons_s = first.horizons_s
        self.axes = tuple(first.attrs["grid"]["axes"])
        self.units = tuple(first.attrs["grid"]["units"])
        for key, stored in self.cases.items():
            if stored.grid != self.grid or not np.allclose(stored.horizons_s, self.horizons_s):
                raise ValueError(f"case {stored.case_id}: grid or horizons differ from the rest of the database")
        self._cache: dict = {}

    # -- the lattice
    @property
    def flight_conditions(self) -> list[tuple[float, float]]:
        return sorted({(m, h) for (m, h, _) in self.cases})

    def losses_at(self, mach: float, altitude_m: float) -> list[float]:
        return sorted(d for (m, h, d) in self.cases if (m, h) == (mach, altitude_m))

    def _flight_weights(self, mach: float, altitude_m: float, method: Method) -> dict:
        fcs = self.flight_conditions
        if (mach, altitude_m) in fcs:
            return {(mach, altitude_m): 1.0}
        ref = (REFERENCE_MACH, REFERENCE_ALTITUDE_M)
        machs = sorted(m for (m, h) in fcs if h == ref[1])
        alts = sorted(h for (m, h) in fcs if m == ref[0])
        if ref not in fcs:
            raise ValueError(f"the database lacks the reference condition Mach {ref[0]:g} at {ref[1]:g} m")
        _check_range("mach", mach, machs, "")
        _check_range("altitude_m", altitude_m, alts, "m")
        out: dict = {}
        if altitude_m != ref[1] or mach == ref[0]:
            # on the Mach 0.4 line only the altitude line counts (also under a least-squares fit)
            for h, w in zip(alts, polynomial_weights(alts, altitude_m, min(method.flight_degree, len(alts) - 1),
                                                     method.mode)):
                out[(ref[0], h)] = out.get((ref[0], h), 0.0) + w
        if mach != ref[0]:
            for m, w in zip(machs, polynomial_weights(machs, mach, min(method.flight_degree, len(machs) - 1),
                                                      method.mode)):
                out[(m, ref[1])] = out.get((m, ref[1]), 0.0) + w
        if mach != ref[0] and altitude_m != ref[1]:
            out[ref] = out.get(ref, 0.0) - 1.0      # the plane through the "L"
        return {k: w for k, w in out.items() if abs(w) > 1e-12}

    def weights(self, mach: float, altitude_m: float, tail_loss_percent: float,
                method: Method = Method()) -> dict:
        """{(mach, altitude_m, loss): weight} of a query; raises if it leaves the database."""
        out: dict = {}
        for (m, h), wf in self._flight_weights(mach, altitude_m, method).items():
            losses = self.losses_at(m, h)
            _check_range("tail_loss_percent", tail_loss_percent, losses, "%")
            deg = min(method.damage_degree, len(losses) - 1)
            for d, wd in zip(losses, polynomial_weights(losses, tail_loss_percent, deg, method.mode)):
                if abs(wd) > 1e-12:
                    out[(m, h, d)] = out.get((m, h, d), 0.0) + wf * wd
        return out

    def _horizon_weights(self, horizon_s: float) -> list[tuple[int, float]]:
        _check_range("horizon_s", horizon_s, self.horizons_s, "s")
        k = int(np.searchsorted(self.horizons_s, horizon_s, side="right") - 1)
        k = min(k, len(self.horizons_s) - 1)
        if np.isclose(self.horizons_s[k], horizon_s) or k == len(self.horizons_s) - 1:
            return [(k, 1.0)]
        f = (horizon_s - self.horizons_s[k]) / (self.horizons_s[k + 1] - self.horizons_s[k])
        return [(k, 1.0 - f), (k + 1, f)]

    def snapshot(self, key, direction: str, k: int) -> np.ndarray:
        """One stored field (read from the store once, then cached); `direction` is a store field name."""
        if direction not in FIELDS:
            raise ValueError(f"field {direction!r} not in {list(FIELDS)}")
        ck = (key, direction, k)
        if ck not in self._cache:
            arr = self.cases[key].array(direction)
            self._cache[ck] = np.ascontiguousarray(arr[...] if direction == "target" else arr[k])
        return self._cache[ck]

    def value(self, direction: str, mach: float, altitude_m: float, tail_loss_percent: float,
              horizon_s: float = 1.0, method: Method = Method(), source: str = "distance") -> np.ndarray:
        """Interpolated field on the database grid; the set is {v <= 0}. `source`: "distance" (the
        stored signed distances of the sets, default) or "value" (the solver's value functions)."""
        if source not in ("distance", "value"):
            raise ValueError(f"source {source!r} not in ['distance', 'value']")
        if direction in DIRECTIONS and source == "distance":
            direction = f"{direction}_distance"
        terms = []
        for key, w in self.weights(mach, altitude_m, tail_loss_percent, method).items():
            if direction == "target":
                terms.append((self.snapshot(key, "target", 0), w))
            else:
                terms += [(self.snapshot(key, direction, k), w * wh) for k, wh in self._horizon_weights(horizon_s)]
        return weighted_sum([a for a, _ in terms], np.array([w for _, w in terms], dtype=np.float32))

    def percent_inside(self, direction: str, mach: float, altitude_m: float, tail_loss_percent: float,
                       horizon_s: float = 1.0, method: Method = Method()) -> float:
        """Interpolated size metric (% grid nodes inside), from the stored metrics alone."""
        total = 0.0
        for key, w in self.weights(mach, altitude_m, tail_loss_percent, method).items():
            metric = self.cases[key].percent_inside(direction)
            total += w * sum(wh * metric[k] for k, wh in self._horizon_weights(horizon_s))
        return float(total)

    def value_at(self, direction: str, points, mach: float, altitude_m: float, tail_loss_percent: float,
                 horizon_s: float = 1.0, method: Method = Method(), source: str = "distance") -> np.ndarray:
        """Interpolated field at state points of shape (ndim, ...): multilinear in the state,
        weighted over cases as `value`; NaN outside the grid."""
        if source not in ("distance", "value"):
            raise ValueError(f"source {source!r} not in ['distance', 'value']")
        if source == "distance":
            direction = f"{direction}_distance"
        pts = np.asarray(points, dtype=float)
        total = np.zeros(pts.shape[1:])
        for key, w in self.weights(mach, altitude_m, tail_loss_percent, method).items():
            for k, wh in self._horizon_weights(horizon_s):
                total = total + w * wh * self.grid.interpolate(self.snapshot(key, direction, k), pts)
        return total


@nb.njit(fastmath=True, cache=True)
def _axpy(out, a, w):
    # one serial pass per stored field: memory bound, and immune to the thread wake-up latency of
    # a parallel region on a busy machine
    for i in range(out.size):
        out[i] += w * a[i]


def weighted_sum(arrays: list[np.ndarray], weights: np.ndarray) -> np.ndarray:
    """sum_j w_j a_j without temporaries (a query must stay within milliseconds on 100^3 grids)."""
    if len(arrays) == 1 and weights[0] == 1.0:
        return arrays[0].copy()
    out = np.zeros(arrays[0].shape, dtype=np.float32)
    flat = out.reshape(-1)
    for a, w in zip(arrays, weights):
        _axpy(flat, a.reshape(-1), np.float32(w))
    return out
