"""Hamilton-Jacobi level-set solver for reachable tubes; it knows nothing about aircraft.

Problem (hj_reachability conventions, literature 6.1). A target K = {x : l(x) <= 0}. The backward
reachable tube over horizon T is the zero sub-level set of v(x, T), where, in time-to-go tau,

    dv/dtau = min(H(x, grad v), 0),   v(x, 0) = l(x),   H(x, p) = min_u max_d p . f(x, u, d).

The `min(., 0)` makes the target absorbing (a tube, not a set at exactly T): v never increases, so a
state that has reached K is kept. The forward tube is the backward tube of the time-reversed system
dx/dt = -f (literature 2.3), i.e. H_reverse(x, p) = min_u max_d (-p) . f; the Hamiltonian receives a
`time_sign` (+1 / -1) and forms that itself, because min/max roles cannot be recovered from H alone.

Discretisation (Osher & Fedkiw ch. 3, 5; Mitchell's ToolboxLS; hj_reachability):
* upwind one-sided derivatives p-, p+ per axis, ENO2 or WENO5 (`derivatives.py`);
* Lax-Friedrichs numerical Hamiltonian H(x, (p- + p+)/2) + sum_i a_i(x) (p+_i - p-_i)/2, where
  a_i(x) >= max_{u,d} |f_i(x, u, d)| are the dissipation bounds the Hamiltonian supplies per node
  (local in x, global in p: the same as hj_reachability's "global" LF);
* TVD Runge-Kutta of order 1, 2 or 3 (Shu-Osher), fixed step dt = CFL / max_x sum_i a_i/dx_i,
  the bound being time invariant because the dynamics are; with a narrow band (`band_cells`,
  band.py) only the cells near the front are updated and the max runs over them alone;
* boundary: three ghost layers filled by extrapolation *away from zero* (hj_reachability's
  `extrapolate_away_from_zero`): a positive edge value grows outward, so the domain edge never
  looks like a target and no reachability is invented there; a negative one keeps decreasing, so a
  set touching the edge is not cut either.

How the solver stays generic yet fast. The Hamiltonian is a numba-jitted *scalar* function
`value(x_0..x_{n-1}, p_0..p_{n-1}, time_sign, params) -> float` plus a numpy function for the
dissipation bounds (`Hamiltonian` below). Whatever depends on x alone (a tabulated drift, sin or
cos of a state) need not be recomputed in every Runge-Kutta stage: a value function may take more
arguments after `params`, per-node fields f_0..f_{k-1} that `Hamiltonian.fields` evaluates once per
solve and the kernel loads at the node (stored beside the dissipation bounds in one array). The
whole Runge-Kutta stage (both one-sided derivatives on every axis, H, dissipation, the tube clamp
and the RK combination) is one fused `prange` pass over N-d indexed arrays, and the time loop runs
inside compiled code as well: a module generated for the Hamiltonian (kernels/templates.py) and
cached on disk by the hash of its source (kernels/cache.py), so a new process loads machine code
instead of compiling; single-threaded time loops (`solve_concurrently`, the envelope's path) come
from an extension compiled ahead of time from that module (kernels/aot.py), which a new process
imports without setting up numba at all, so its first solve costs what a warm one does. The
dynamics live in their own module (e.g. core.rcam.hamiltonian); this one only sees the scalar
function.

A plain-numpy implementation of the identical scheme (`backend="numpy"`, numpy_reference.py)
serves as the in-process baseline of bench/reach.py and as a cross-check of the fused kernel.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property, partial

import numpy as np

from core.hj import band, numpy_reference
from core.hj.derivatives import GHOST_LAYERS, SCHEMES
from core.hj.grid import Grid
from core.hj.kernels import aot, compiled_kernels
from core.hj.kernels.cache import kernel_name
from core.hj.kernels.templates import value_extras

G = GHOST_LAYERS
DIRECTIONS = {"backward": 1.0, "forward": -1.0}


@dataclass(frozen=True)
class Hamiltonian:
    """What the solver needs from a dynamics model.

    value: numba-jitted scalar function (x_0, .., x_{n-1}, p_0, .., p_{n-1}, time_sign, params) ->
        min_u max_d (time_sign * p) . f(x, u, d). Must be a module-level function (the generated
        kernel imports it by module and name).
    params: 1-D float array passed through to `value`.
    dissipation: (states tuple of n arrays) -> array (n, *shape) of bounds a_i(x) >= |f_i(x, u, d)|
        over all u and d.
    fields: (states tuple) -> array (k, *shape) of per-node fields, evaluated once per solve and
        handed to `value` as its k arguments after `params` (module docstring); None when k = 0.
    array_value: optional, `value` evaluated elementwise on whole arrays (same arguments, arrays
        of the grid's shape); the numpy backend uses it and then compiles nothing.
    """

    value: Callable
    params: np.ndarray
    dissipation: Callable
    ndim: int = 2
    fields: Callable | None = None
    array_value: Callable | None = None

    def fields_on(self, grid: Grid, dtype) -> np.ndarray:
        """(k, *grid.shape) C-contiguous fields for the kernel; k = 0 without `fields`."""
        k = value_extras(self.value, grid.ndim)
        if (self.fields is None) != (k == 0):
            raise ValueError(
                f"Hamiltonian: value takes {k} per-node fields but fields is "
                f"{'missing' if self.fields is None else 'given'}"
            )
        if self.fields is None:
            return np.empty((0,) + grid.shape, dtype=dtype)
        f = np.asarray(self.fields(grid.states()), dtype=dtype)
        if f.shape != (k,) + grid.shape:
            raise ValueError(f"Hamiltonian.fields: shape {f.shape}, expected {(k,) + grid.shape}")
        return np.ascontiguousarray(f)


@dataclass(frozen=True)
class SolverSettings:
    scheme: str = "weno5"  # "weno5" | "eno2"
    order: int = 3  # TVD-RK order: 1 (Euler), 2, 3
    cfl: float = 0.75  # hj_reachability default; WENO5 + RK3 also holds at 1.2 (tests)
    n_outputs: int = 10  # value snapshots at k * horizon / n_outputs, k = 1..n_outputs
    tube: bool = True  # target absorbing (reachable tube) or set at exactly the horizon
    dtype: str = "float32"
    backend: str = "numba"  # "numba" (fused kernel) | "numpy" (reference baseline)
    parallel: bool = True  # numba: rows of a stage over all cores; False: one thread per solve
    band_cells: int = 0  # narrow band half-width in cells (band.py), 0: every cell every step.
    # The tube's sign is kept, its value away from the front is not.
    ahead_of_time: bool = True  # numba, parallel=False: the time loop from an extension compiled
    # ahead of time (kernels/aot.py: a new process loads it without numba's set-up); False: numba's
    # JIT from its on-disk cache. The same code either way. prange kernels (parallel) are JIT only.

    def __post_init__(self):
        if self.scheme not in SCHEMES:
            raise ValueError(f"SolverSettings.scheme: {self.scheme!r} not in {sorted(SCHEMES)}")
        if self.order not in (1, 2, 3):
            raise ValueError(f"SolverSettings.order: {self.order} not in [1, 2, 3]")
        if not 0.0 < self.cfl <= 2.0:
            raise ValueError(f"SolverSettings.cfl: {self.cfl} outside (0, 2]")
        if self.n_outputs < 1:
            raise ValueError(f"SolverSettings.n_outputs: {self.n_outputs} must be >= 1")
        if self.dtype not in ("float32", "float64"):
            raise ValueError(f"SolverSettings.dtype: {self.dtype!r} not in ['float32', 'float64']")
        if self.backend not in ("numba", "numpy"):
            raise ValueError(f"SolverSettings.backend: {self.backend!r} not in ['numba', 'numpy']")
        if self.band_cells != 0 and not G + 1 < self.band_cells <= 64:
            raise ValueError(f"SolverSettings.band_cells: {self.band_cells} must be 0 (off) or in [{G + 2}, 64]")
        if self.band_cells and self.backend != "numba":
            raise ValueError("SolverSettings.band_cells: the narrow band needs backend='numba'")


@dataclass
class ReachTube:
    """Value snapshots v(x, tau_k); the tube up to tau_k is {values[k] <= 0}."""

    grid: Grid
    times: np.ndarray  # (n_outputs + 1,) time-to-go, times[0] = 0
    values: np.ndarray = field(repr=False)  # (n_outputs + 1, *grid.shape)
    dt: float
    steps: int
    solve_s: float

    @property
    def final(self) -> np.ndarray:
        return self.values[-1]

    @cached_property
    def gradients(self) -> np.ndarray:
        """Each snapshot's gradient field (n_outputs + 1, ndim, *grid.shape), made once per tube: a
        feedback law (core.rcam.hamiltonian.min_time_feedback) reads it at every step."""
        return np.stack([self.grid.gradient_fields(v) for v in self.values])

    def value_at(self, horizon: float) -> np.ndarray:
        """Snapshot at the largest output time <= horizon."""
        k = int(np.searchsorted(self.times, horizon + 1e-9, side="right") - 1)
        return self.values[max(k, 0)]


def cfl_rate(grid: Grid, alphas: np.ndarray) -> np.ndarray:
    """sum_i a_i(x) / dx_i per node: the step at x may be at most cfl / rate(x)."""
    return np.tensordot(1.0 / grid.spacing, alphas, axes=1)


def time_step(grid: Grid, alphas: np.ndarray, cfl: float) -> float:
    """CFL-limited step of the whole grid: cfl / max_x rate(x)."""
    rate = cfl_rate(grid, alphas).max()
    return float(cfl / rate) if rate > 0 else np.inf


def solve(
    grid: Grid,
    hamiltonian: Hamiltonian,
    target_values: np.ndarray,
    horizon: float,
    direction: str = "backward",
    settings: SolverSettings = SolverSettings(),
) -> ReachTube:
    """Reachable tube (or set) of the target {target_values <= 0} over `horizon` seconds."""
    t0 = time.perf_counter()
    return _prepared(grid, hamiltonian, target_values, horizon, direction, settings, {}).run(t0)


# solve's positional arguments: grid, hamiltonian, target values, horizon, direction
SolveJob = tuple[Grid, Hamiltonian, np.ndarray, float, str]


def solve_concurrently(jobs: Sequence[SolveJob], settings: SolverSettings = SolverSettings()) -> list[ReachTube]:
    """Several independent `solve(*job, settings=...)` calls, one single-threaded kernel per core.

    Backward and forward tubes are independent, so running them side by side costs one thread
    start per solve instead of one parallel launch per Runge-Kutta stage; on the 2-core machine
    that is faster than two `solve` calls with parallel=True (bench/reach.py), and it is what
    core.rcam.envelope uses for the forward/backward pair. Every array a kernel reads is made here,
    before the threads start, and once for jobs of the same grid and Hamiltonian (the dissipation
    bounds, per-node fields and CFL rates do not depend on the direction): made in the threads,
    the second one's numpy work waited for the GIL until the first one's kernel began (3 ms of the
    101 x 101 pair's 28). Each tube's solve_s counts from the start of this call."""
    from concurrent.futures import ThreadPoolExecutor
    from dataclasses import replace

    t0 = time.perf_counter()
    serial = replace(settings, parallel=False)
    shared: dict = {}
    runs = [_prepared(*job, settings=serial, shared=shared) for job in jobs]
    with ThreadPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        return list(pool.map(lambda r: r.run(t0), runs))


@dataclass
class _Run:
    """One solve with everything its march reads already made: run() is the march alone."""

    grid: Grid
    horizon: float
    march: Callable[[], int]  # fills values[1..], returns the number of steps
    values: np.ndarray

    def run(self, t0: float) -> ReachTube:
        steps = int(self.march())
        return ReachTube(
            grid=self.grid,
            times=np.linspace(0.0, self.horizon, self.values.shape[0]),
            values=self.values,
            dt=self.horizon / steps,
            steps=steps,
            solve_s=time.perf_counter() - t0,
        )


def _prepared(grid, hamiltonian, target_values, horizon, direction, settings, shared: dict) -> _Run:
    """The checked arguments of a solve as a _Run; `shared` keeps the direction-free arrays of each
    grid, Hamiltonian and settings for the jobs after the first."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction: {direction!r} not in {sorted(DIRECTIONS)}")
    if not horizon > 0:
        raise ValueError(f"horizon: {horizon} must be > 0")
    if target_values.shape != grid.shape:
        raise ValueError(f"target_values: shape {target_values.shape} does not match the grid {grid.shape}")
    if hamiltonian.ndim != grid.ndim:
        raise ValueError(f"hamiltonian.ndim {hamiltonian.ndim} != grid.ndim {grid.ndim}")
    dtype = np.dtype(settings.dtype)
    key = (grid, id(hamiltonian), settings)
    if key not in shared:
        shared[key] = _direction_free(grid, hamiltonian, settings)
    alphas, kernel_args = shared[key]
    interval = horizon / settings.n_outputs
    values = np.empty((settings.n_outputs + 1,) + grid.shape, dtype=dtype)
    target = np.asarray(target_values, dtype=dtype)
    time_sign = DIRECTIONS[direction]
    march: Callable[[], int]
    if settings.backend == "numpy":
        max_dt = time_step(grid, alphas, settings.cfl)
        march = partial(
            numpy_reference.march, grid, hamiltonian, target, alphas, interval, time_sign, settings, values, max_dt
        )
    else:
        march = _numba_march(grid, hamiltonian, target, kernel_args, interval, time_sign, settings, values)
    return _Run(grid, horizon, march, values)


def _direction_free(grid: Grid, hamiltonian: Hamiltonian, settings: SolverSettings):
    """(dissipation bounds, the fused kernel's arguments that do not depend on the direction or
    the target: coordinates, 1 / dx, bounds and per-node fields in one (n + k, *shape) array,
    parameters, padded CFL rate (0 in the ghosts)); the kernel's are None for the numpy backend."""
    dtype = np.dtype(settings.dtype)
    alphas = np.ascontiguousarray(hamiltonian.dissipation(grid.states()), dtype=dtype)
    if settings.backend == "numpy":
        return alphas, None
    interior = tuple(slice(G, -G) for _ in range(grid.ndim))
    rate = np.zeros(tuple(s + 2 * G for s in grid.shape))
    rate[interior] = cfl_rate(grid, alphas)
    kernel_args = (
        [a.astype(dtype) for a in grid.axes],
        (1.0 / grid.spacing).astype(dtype),
        np.concatenate([alphas, hamiltonian.fields_on(grid, dtype)]),
        np.asarray(hamiltonian.params, dtype=dtype),
        rate,
    )
    return alphas, kernel_args


def _numba_march(grid, hamiltonian, target, kernel_args, interval, time_sign, settings, out) -> Callable[[], int]:
    """The fused kernel's time loop (kernels/templates.py MARCH) with its arguments bound."""
    dtype = target.dtype
    coords, inv_dx, node, prm, rate = kernel_args
    padded = np.zeros(rate.shape, dtype=dtype)
    padded[tuple(slice(G, -G) for _ in range(grid.ndim))] = target
    every = band.rebuild_every(settings.band_cells, settings.cfl, G) if settings.band_cells else 0
    entry = f"march_{settings.scheme}"
    args = (
        padded,
        *coords,
        inv_dx,
        node,
        prm,
        dtype.type(time_sign),
        rate,
        float(settings.cfl),
        float(interval),
        settings.order,
        settings.tube,
        settings.band_cells,
        every,
        out,
    )
    kernels = partial(compiled_kernels, hamiltonian.value, grid.ndim, settings.parallel)
    if settings.ahead_of_time and not settings.parallel:
        name = kernel_name(hamiltonian.value, grid.ndim, settings.parallel)
        return partial(aot.compiled_entry(name, entry, args, kernels), *args)
    return partial(getattr(kernels(), entry), *args)
