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
and the RK combination) is one fused `prange` pass over N-d indexed arrays; the time loop runs
inside compiled code as well. A jitted function passed as an argument or captured in a
closure defeats numba's on-disk cache (the dispatcher's type carries a per-process id), so the kernel
for a given Hamiltonian is *generated as a small module file* that imports that Hamiltonian by name
and is compiled with `cache=True`. The file embeds a hash of the Hamiltonian's module, the derivative
module and this template, so editing any of them rewrites the file and numba recompiles; otherwise a
new process loads machine code from the cache and never waits for a compile (`warm_up`). The
dynamics live in their own module (e.g. core.rcam.hamiltonian); this one only sees the scalar function.

A plain-numpy implementation of the identical scheme (`backend="numpy"`, n-dimensional) serves as
the in-process baseline of bench/reach.py and as a cross-check of the fused kernel in the tests.
"""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import re
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.hj import band, derivatives
from core.hj.derivatives import GHOST_LAYERS, SCHEMES
from core.hj.grid import Grid

# numba's OpenMP pool spins while it waits at the end of every parallel stage. On the shared
# 2-core machine, with other processes running, that made a 101 x 101 pair take a median 7 s
# instead of 0.45 s (bench/reach.py timings, Dec 2026); passive waiting keeps it
# graceful. Only a default: an OMP_WAIT_POLICY set by the user wins. Read by libgomp when numba
# starts its pool, i.e. at the first parallel solve, after this import.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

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
            raise ValueError(f"Hamiltonian: value takes {k} per-node fields but fields is "
                             f"{'missing' if self.fields is None else 'given'}")
        if k == 0:
            return np.empty((0,) + grid.shape, dtype=dtype)
        f = np.asarray(self.fields(grid.states()), dtype=dtype)
        if f.shape != (k,) + grid.shape:
            raise ValueError(f"Hamiltonian.fields: shape {f.shape}, expected {(k,) + grid.shape}")
        return np.ascontiguousarray(f)


def value_extras(value: Callable, ndim: int) -> int:
    """Number of per-node field arguments of a value function (those after `params`)."""
    names = list(inspect.signature(getattr(value, "py_func", value)).parameters)
    if len(names) < 2 * ndim + 2:
        raise ValueError(f"Hamiltonian.value: takes {len(names)} arguments; a {ndim}-D one takes at least "
                         f"{2 * ndim + 2} (x.., p.., time_sign, params)")
    return len(names) - (2 * ndim + 2)


@dataclass(frozen=True)
class SolverSettings:
    scheme: str = "weno5"          # "weno5" | "eno2"
    order: int = 3                 # TVD-RK order: 1 (Euler), 2, 3
    cfl: float = 0.75              # hj_reachability default; WENO5 + RK3 also holds at 1.2 (tests)
    n_outputs: int = 10            # value snapshots at k * horizon / n_outputs, k = 1..n_outputs
    tube: bool = True              # target absorbing (reachable tube) or set at exactly the horizon
    dtype: str = "float32"
    backend: str = "numba"         # "numba" (fused kernel) | "numpy" (reference baseline)
    parallel: bool = True          # numba: rows of a stage over all cores; False: one thread per solve
    band_cells: int = 0            # narrow band half-width in cells (band.py), 0: every cell every step.
                                   # The tube's sign is kept, its value away from the front is not.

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
    times: np.ndarray               # (n_outputs + 1,) time-to-go, times[0] = 0
    values: np.ndarray = field(repr=False)   # (n_outputs + 1, *grid.shape)
    dt: float
    steps: int
    solve_s: float

    @property
    def final(self) -> np.ndarray:
        return self.values[-1]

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


def solve(grid: Grid, hamiltonian: Hamiltonian, target_values: np.ndarray, horizon: float,
          direction: str = "backward", settings: SolverSettings = SolverSettings()) -> ReachTube:
    """Reachable tube (or set) of the target {target_values <= 0} over `horizon` seconds."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction: {direction!r} not in {sorted(DIRECTIONS)}")
    if not horizon > 0:
        raise ValueError(f"horizon: {horizon} must be > 0")
    if target_values.shape != grid.shape:
        raise ValueError(f"target_values: shape {target_values.shape} does not match the grid {grid.shape}")
    if hamiltonian.ndim != grid.ndim:
        raise ValueError(f"hamiltonian.ndim {hamiltonian.ndim} != grid.ndim {grid.ndim}")
    dtype = np.dtype(settings.dtype)
    t0 = time.perf_counter()
    alphas = np.ascontiguousarray(hamiltonian.dissipation(grid.states()), dtype=dtype)
    interval = horizon / settings.n_outputs
    values = np.empty((settings.n_outputs + 1,) + grid.shape, dtype=dtype)
    args = (grid, hamiltonian, np.asarray(target_values, dtype=dtype), alphas, interval,
            DIRECTIONS[direction], settings, values)
    steps = (_march_numba if settings.backend == "numba" else _march_numpy)(*args)
    return ReachTube(grid=grid, times=np.linspace(0.0, horizon, settings.n_outputs + 1), values=values,
                     dt=horizon / steps, steps=steps, solve_s=time.perf_counter() - t0)


def solve_concurrently(jobs, settings: SolverSettings = SolverSettings()) -> list[ReachTube]:
    """Several independent `solve(*job, settings=...)` calls, one single-threaded kernel per core.

    Backward and forward tubes are independent, so running them side by side costs one thread
    start per solve instead of one parallel launch per Runge-Kutta stage; on the 2-core machine
    that is faster than two `solve` calls with parallel=True (bench/reach.py), and it is what
    core.rcam.envelope uses for the forward/backward pair."""
    from concurrent.futures import ThreadPoolExecutor
    from dataclasses import replace
    serial = replace(settings, parallel=False)
    with ThreadPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        return list(pool.map(lambda job: solve(*job, settings=serial), jobs))


# ----------------------------------------------------------------------------- numpy reference

def extrapolate_away_from_zero(padded: np.ndarray, axis: int) -> None:
    """Fill the G ghost layers of `axis` in place (see module docstring)."""
    v = np.moveaxis(padded, axis, 0)
    n = v.shape[0]
    for edge, inner, step in ((G, G + 1, -1), (n - 1 - G, n - 2 - G, 1)):
        slope = np.sign(v[edge]) * np.abs(v[edge] - v[inner])
        for k in range(1, G + 1):
            v[edge + step * k] = v[edge] + k * slope


def _one_sided(padded: np.ndarray, axis: int, scheme: str, inv_dx: float):
    """(p-, p+) on the interior along `axis` from a padded array, whole-array numpy."""
    n = padded.shape[axis]
    interior = [slice(G, s - G) for s in padded.shape]

    def shifted(offset):
        index = list(interior)
        index[axis] = slice(G + offset, n - G + offset)
        return padded[tuple(index)]

    if scheme == "weno5":
        return derivatives.weno5(*(shifted(o) for o in range(-3, 4)), inv_dx, padded.dtype.type)
    return derivatives.eno2(*(shifted(o) for o in range(-2, 3)), inv_dx, padded.dtype.type)


def _numpy_hamiltonian_field(grid: Grid, hamiltonian: Hamiltonian, dtype, parallel: bool):
    """(p, time_sign, prm, fields, out) -> None: H at every node, from `array_value` when the
    Hamiltonian has one (nothing compiled), else the generated kernel's `hamiltonian_field`;
    `fields` is the (k, *shape) array of `Hamiltonian.fields_on`."""
    array_value = hamiltonian.array_value
    if array_value is None:
        kernel = compiled_kernels(hamiltonian.value, grid.ndim, parallel).hamiltonian_field
        coords = [a.astype(dtype) for a in grid.axes]
        return lambda p, time_sign, prm, fields, out: kernel(*coords, *p, time_sign, prm,
                                                              *((fields,) if len(fields) else ()), out)
    states = [s.astype(dtype) for s in grid.states()]

    def field(p, time_sign, prm, fields, out):
        out[...] = array_value(*states, *p, time_sign, prm, *fields)
    return field


def _march_numpy(grid, hamiltonian, target, alphas, interval, time_sign, settings, out) -> int:
    sub = max(1, int(np.ceil(interval / time_step(grid, alphas, settings.cfl) - 1e-9)))
    dt = interval / sub
    dtype = target.dtype
    inv_dx = (1.0 / grid.spacing).astype(dtype)
    prm = np.asarray(hamiltonian.params, dtype=dtype)
    fields = hamiltonian.fields_on(grid, dtype)
    hamiltonian_field = _numpy_hamiltonian_field(grid, hamiltonian, dtype, settings.parallel)
    h_field = np.empty(grid.shape, dtype=dtype)

    def padded_of(values):
        p = np.pad(values, G)
        for axis in range(grid.ndim):
            extrapolate_away_from_zero(p, axis)
        return p

    def rate(values):
        p = padded_of(values)
        pairs = [_one_sided(p, axis, settings.scheme, inv_dx[axis]) for axis in range(grid.ndim)]
        hamiltonian_field([0.5 * (m + q) for m, q in pairs], dtype.type(time_sign), prm, fields, h_field)
        numerical = h_field + sum(0.5 * alphas[k] * (q - m) for k, (m, q) in enumerate(pairs))
        return np.minimum(numerical, 0.0) if settings.tube else numerical

    weights = _rk_weights(settings.order)
    v = target.copy()
    out[0] = v
    for k in range(settings.n_outputs):
        for _ in range(sub):
            base, stage = v, v
            for wa, wb in weights:
                stage = wa * base + wb * (stage + dt * rate(stage))
            v = stage.astype(dtype)
        out[k + 1] = v
    return sub * settings.n_outputs


def _rk_weights(order: int):
    """Shu-Osher TVD-RK as (w_base, w_stage) per stage: u_new = w_base u_n + w_stage (u + dt L(u))."""
    return {1: ((0.0, 1.0),),
            2: ((0.0, 1.0), (0.5, 0.5)),
            3: ((0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0))}[order]


# ----------------------------------------------------------------------------- fused numba kernel

def _march_numba(grid, hamiltonian, target, alphas, interval, time_sign, settings, out) -> int:
    kernels = compiled_kernels(hamiltonian.value, grid.ndim, settings.parallel)
    dtype = target.dtype
    interior = tuple(slice(G, -G) for _ in range(grid.ndim))
    padded = np.zeros(tuple(s + 2 * G for s in grid.shape), dtype=dtype)
    padded[interior] = target
    rate = np.zeros(padded.shape)            # CFL rate sum_i a_i / dx_i per node, 0 in the ghosts
    rate[interior] = cfl_rate(grid, alphas)
    # dissipation bounds and per-node fields in one (n + k, *shape) array (fewer kernel arguments)
    node = np.concatenate([alphas, hamiltonian.fields_on(grid, dtype)])
    every = band.rebuild_every(settings.band_cells, settings.cfl, G) if settings.band_cells else 0
    march = getattr(kernels, f"march_{settings.scheme}")
    return int(march(padded, *[a.astype(dtype) for a in grid.axes], (1.0 / grid.spacing).astype(dtype),
                     node, np.asarray(hamiltonian.params, dtype=dtype), dtype.type(time_sign), rate,
                     float(settings.cfl), float(interval), settings.order, settings.tube, settings.band_cells,
                     every, out))


STAGE_TEMPLATE = '''@nb.njit(parallel=PARALLEL, fastmath=FASTMATH, cache=True, nogil=True, error_model="numpy")
def stage_{scheme}(src, base, dst, wa, wb, dt, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans):
    T = src.dtype.type
    half = T(0.5)
{sizes}
{body}
'''

MARCH_TEMPLATE = '''@nb.njit(cache=True, nogil=True)
def march_{scheme}(v, {coords}, inv_dx, node, prm, time_sign, rate, cfl, interval, order, tube, width, every, out):
    # every stage writes a buffer it does not read: a stage whose output aliases an input
    # (u_new = w_base u_n + ..., written over u_n) fails LLVM's run-time overlap check and runs
    # the scalar loop instead of the vectorised one. The step's result lands in `a`; swap.
    # Band (width > 0): frozen cells hold the same value in w, a and b, so any stage may read
    # them; before a rebuild a and b get w's values, so cells leaving the band stay consistent
    # (a whole-array copy: outside the band they hold w's values already, and a plain copy is
    # cheaper than walking the band's spans, 0.13 -> 0.01 ms on the 206^2 lateral grid).
    # every constant a T = the value's type: a float64 literal would widen float32 stages
    T = v.dtype.type
    zero, one = T(0), T(1)
    # tube: the Hamiltonian is capped at zero, so the value never increases (absorbing target)
    cap = T(0) if tube else T(np.inf)
    w = v.copy()
    a = v.copy()
    b = v.copy()
    fill_ghosts(w)
    lines = {lines_of}
    n_last = v.shape[{last}]
    spans = np.zeros((lines, 2 * max_spans(n_last - {two_g})), dtype=np.int64)
    nspans = np.zeros(lines, dtype=np.int64)
    full_spans(n_last - {two_g}, spans, nspans)
    mask = np.zeros(v.shape, dtype=np.bool_)
    scratch = np.zeros(v.shape, dtype=np.bool_)
    top = rate.max()
    since = every
    steps = 0
    out[0] = w[{interior}]
    for k in range(out.shape[0] - 1):
        left = interval
        while left > 0:
            if width > 0 and since >= every:
                copy_all(w, a)
                copy_all(w, b)
                top = rebuild_band(w, mask, scratch, rate, width, spans, nspans)
                since = 0
            n = max(1, int(np.ceil(left / (cfl / top) - 1e-9))) if top > 0 else 1
            m = n if width == 0 else min(n, every - since)
            dt = left / n
            dt_t = T(dt)
            for s in range(m):
                if order == 1:
                    stage_{scheme}(w, w, a, zero, one, dt_t, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans)
                elif order == 2:
                    stage_{scheme}(w, w, b, zero, one, dt_t, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans)
                    fill_ghosts(b)
                    stage_{scheme}(b, w, a, T(0.5), T(0.5), dt_t, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans)
                else:
                    stage_{scheme}(w, w, a, zero, one, dt_t, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans)
                    fill_ghosts(a)
                    stage_{scheme}(a, w, b, T(0.75), T(0.25), dt_t, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans)
                    fill_ghosts(b)
                    stage_{scheme}(b, w, a, T(1.0 / 3.0), T(2.0 / 3.0), dt_t, {coords}, inv_dx, node, prm, time_sign, cap, spans, nspans)
                fill_ghosts(a)
                w, a = a, w
            steps += m
            since += m
            left = 0.0 if m == n else left - m * dt
        out[k + 1] = w[{interior}]
    return steps
'''


def _kernel_source(module: str, name: str, ndim: int, parallel: bool, n_fields: int) -> str:
    """Source of the generated kernel module for one Hamiltonian and dimension; the value function
    takes n_fields per-node fields after params."""
    ax = range(ndim)
    at = ", ".join(f"i{k}" for k in ax)            # node index (interior)
    padded_at = ", ".join(f"I{k}" for k in ax)     # the same node in the padded arrays
    extra = "".join(f", node[{ndim + j}, {at}]" for j in range(n_fields))
    coords = ", ".join(f"c{k}" for k in ax)

    def stencil(axis, offsets, fn):
        # N-d indexing: with flat indices p + o * W (bench: 3x slower per cell) numba cannot tell
        # the index is non-negative and wraps it at every load, which stops LLVM vectorising
        vals = [f"src[{', '.join(f'I{k}' if k != axis or o == 0 else f'I{k} {chr(45) if o < 0 else chr(43)} {abs(o)}' for k in ax)}]"
                for o in offsets]
        return f"{fn}({', '.join(vals)}, inv_dx_{axis}, T)"

    def loops():
        # outer axes over every node; the last axis over the band's spans of the line (band.py).
        # lo = max(., 0) lets LLVM prove the indices non-negative, so the loads are not wrapped
        # and the span loop vectorises like a plain range(n) (bench: same ns per cell).
        out, indent = [], "    "
        last = ndim - 1
        line = "0"
        for k in range(last):
            loop = "nb.prange" if k == 0 and parallel else "range"
            out.append(f"{indent}for i{k} in {loop}(n{k}):")
            indent += "    "
            out.append(f"{indent}I{k} = i{k} + {G}")
            out.append(f"{indent}x{k} = c{k}[i{k}]")
            line = f"I{k}" if k == 0 else f"({line}) * src.shape[{k}] + I{k}"
        out.append(f"{indent}line = {line}")
        out.append(f"{indent}for r in range(nspans[line]):")
        out.append(f"{indent}    lo = max(spans[line, 2 * r], 0)")
        out.append(f"{indent}    for j in range(spans[line, 2 * r + 1] - lo):")
        indent += "        "
        out.append(f"{indent}i{last} = lo + j")
        out.append(f"{indent}I{last} = i{last} + {G}")
        out.append(f"{indent}x{last} = c{last}[i{last}]")
        return out, indent

    xs = ", ".join(f"x{k}" for k in ax)
    ps = ", ".join(f"half * (m{k} + q{k})" for k in ax)
    diss = " + ".join(f"node[{k}, {at}] * (q{k} - m{k})" for k in ax)
    strides = "\n".join(f"    inv_dx_{k} = inv_dx[{k}]" for k in ax)
    stages = {}
    for scheme, offsets, fn in (("weno5", range(-3, 4), "weno5_nb"), ("eno2", range(-2, 3), "eno2_nb")):
        lines, indent = loops()
        body = [f"{indent}m{k}, q{k} = {stencil(k, offsets, fn)}" for k in ax]
        tail = [f"{indent}h = hamiltonian({xs}, {ps}, time_sign, prm{extra}) + half * ({diss})",
                f"{indent}h = h if h < cap else cap",
                f"{indent}dst[{padded_at}] = wa * base[{padded_at}] + wb * (src[{padded_at}] + dt * h)"]
        stages[scheme] = "\n".join([strides] + lines + body + tail)
    sizes = "\n".join(f"    n{k} = src.shape[{k}] - {2 * G}" for k in ax)
    field_loops = "\n".join([f"    n{k} = out.shape[{k}]" for k in ax]
                            + ["    " * (k + 1) + f"for i{k} in range(n{k}):" for k in ax])
    field_extra = "".join(f", fields[{j}, {at}]" for j in range(n_fields))
    field_call = (f"hamiltonian({', '.join(f'c{k}[i{k}]' for k in ax)}, "
                  f"{', '.join(f'p{k}[{at}]' for k in ax)}, time_sign, prm{field_extra})")
    def view3(name, k):
        # `name` as (before, axis k, after): one compiled loop nest serves every dimension
        before = "*".join(["1"] + [f"{name}.shape[{j}]" for j in range(k)])
        after = "*".join(["1"] + [f"{name}.shape[{j}]" for j in range(k + 1, ndim)])
        return f"{name}.reshape(({before}, {name}.shape[{k}], {after}))"

    fill = "\n".join(f"    _fill_axis({view3('v', k)})" for k in ax)
    lines_of = "*".join(["1"] + [f"v.shape[{j}]" for j in range(ndim - 1)])
    band = "\n".join([f"    mark_sign_changes({view3('v', k)}, {view3('mask', k)})" for k in ax]
                     + [f"    dilate_axis({view3('mask', k)}, width, {view3('scratch', k)})" for k in ax[:-1]])
    interior = ", ".join(f"{G}:-{G}" for _ in ax)
    # one stage and one march per scheme: numba compiles only the scheme a solve uses (a first
    # solve on a new machine, empty caches: 27 s instead of 31 s for the V-gamma WENO5 kernel)
    stage_defs = "\n\n".join(STAGE_TEMPLATE.format(scheme=sc, coords=coords, sizes=sizes, body=stages[sc])
                              for sc in SCHEMES)
    march_defs = "\n\n".join(MARCH_TEMPLATE.format(scheme=sc, coords=coords, G=G, interior=interior,
                                                    lines_of=lines_of, last=ndim - 1, two_g=2 * G)
                              for sc in SCHEMES)
    return f'''"""Generated by core/hj/solver.py for {module}.{name} ({ndim}-D); do not edit."""
import numba as nb
import numpy as np

from core.hj.band import copy_all, dilate_axis, full_spans, line_spans, mark_sign_changes, max_spans
from core.hj.derivatives import eno2_nb, weno5_nb
from {module} import {name} as hamiltonian

PARALLEL = {parallel}
# fast math with FMA contraction but without reassociation and approximate reciprocals: with
# those the vector loop and its scalar remainder round differently, so in float32 a node's value
# depended on where the row's vector loop began (Dask-built Citation databases differed from
# serial ones by an ulp; tests/test_envelope_db_dask.py). Measured cost: none (101^2 pair 73 ms).
FASTMATH = {{"nnan", "ninf", "nsz", "contract"}}

{stage_defs}

@nb.njit(fastmath=True, cache=True, nogil=True)
def _fill_axis(v):
    # v viewed as (before, axis, after); extrapolation away from zero, {G} ghost layers per side
    n = v.shape[1]
    for a in range(v.shape[0]):
        for b in range(v.shape[2]):
            for edge, inner, step in (({G}, {G + 1}, -1), (n - 1 - {G}, n - 2 - {G}, 1)):
                e = v[a, edge, b]
                slope = np.sign(e) * abs(e - v[a, inner, b])
                for k in range(1, {G + 1}):
                    v[a, edge + step * k, b] = e + k * slope


@nb.njit(cache=True, nogil=True)
def fill_ghosts(v):
{fill}


@nb.njit(cache=True, nogil=True)
def rebuild_band(v, mask, scratch, rate, width, spans, nspans):
    # cells within `width` of a sign change (box: every axis but the last dilated here, the last
    # one by line_spans) -> aligned spans; returns the band's CFL rate
    mask.fill(False)
{band}
    lines = {lines_of}
    return line_spans(mask.reshape((lines, v.shape[{ndim - 1}])), rate.reshape((lines, v.shape[{ndim - 1}])),
                      {G}, width, spans, nspans)


{march_defs}

@nb.njit(cache=True)
def hamiltonian_field({coords}, {', '.join(f'p{k}' for k in ax)}, time_sign, prm, {"fields, " if n_fields else ""}out):
{field_loops}
{"    " * (ndim + 1)}out[{at}] = {field_call}
'''


def kernel_dir() -> Path:
    """Where generated kernel modules and numba's cache of them live (env SFE_KERNEL_DIR)."""
    return Path(os.environ.get("SFE_KERNEL_DIR", Path.home() / ".cache" / "sfe" / "hj_kernels"))


STALE_KERNEL_AGE_S = 7 * 24 * 3600


def prune_stale_kernels(directory: Path, prefix: str, keep: str, max_age_s: float = STALE_KERNEL_AGE_S) -> list[str]:
    """Delete the other versions of one kernel (same Hamiltonian, dimension and threading, another
    source hash, or the unhashed name of older releases) unused for `max_age_s`, with numba's
    cache files of them; returns the module names removed. Every edit of the numerics writes a new
    version, so without this the directory only grows (124 MB after a few weeks of development).
    A version loaded within the age limit is kept: another checkout sharing the directory may use it."""
    pattern = re.compile(re.escape(prefix) + r"(_[0-9a-f]{12})?\.py")
    removed = []
    now = time.time()
    for path in directory.glob(f"{prefix}*.py"):
        if path.stem == keep or not pattern.fullmatch(path.name):
            continue
        try:
            if now - path.stat().st_mtime < max_age_s:
                continue
            for cached in (directory / "__pycache__").glob(f"{path.stem}.*"):
                cached.unlink(missing_ok=True)
            path.unlink(missing_ok=True)
        except OSError:              # a concurrent prune or a read-only directory: nothing to undo
            continue
        removed.append(path.stem)
    return removed


_LOADED: dict = {}
_LOADING = threading.Lock()      # threads of solve_concurrently may ask for the same kernel at once


def compiled_kernels(value: Callable, ndim: int, parallel: bool = True):
    """The generated kernel module for a jitted scalar Hamiltonian (written and imported once).

    parallel=True splits every stage over the rows of axis 0 (numba prange, all cores);
    parallel=False gives a single-threaded kernel that releases the GIL, for running independent
    solves side by side in threads (`solve_concurrently`)."""
    py = getattr(value, "py_func", value)
    key = (py.__module__, py.__qualname__, ndim, parallel)
    with _LOADING:
        if key not in _LOADED:
            _LOADED[key] = _load_kernels(py, ndim, parallel)
    return _LOADED[key]


def _load_kernels(py, ndim: int, parallel: bool):
    if "<locals>" in py.__qualname__ or py.__module__ == "__main__":
        raise ValueError("Hamiltonian.value must be a module-level function of an importable module")
    digest = hashlib.sha256()
    for path in (inspect.getsourcefile(py), derivatives.__file__, band.__file__, __file__):
        digest.update(Path(path).read_bytes())
    source = (_kernel_source(py.__module__, py.__qualname__, ndim, parallel, value_extras(py, ndim))
              + f"# inputs sha256 {digest.hexdigest()}\n")
    # the source's hash in the name: checkouts of different versions sharing the kernel directory
    # never replace each other's module (and force numba to recompile) while one is running
    prefix = f"sfe_hj_{py.__module__.replace('.', '_')}_{py.__qualname__}_{ndim}d_{'par' if parallel else 'ser'}"
    name = f"{prefix}_{hashlib.sha256(source.encode()).hexdigest()[:12]}"
    path = kernel_dir() / f"{name}.py"
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists():           # the name carries the source's hash: an existing file is this source
        tmp = path.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)        # atomic: a concurrent process never imports half a file
    os.utime(path)                   # last use, for `prune_stale_kernels` in other checkouts
    prune_stale_kernels(path.parent, prefix, keep=name)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
