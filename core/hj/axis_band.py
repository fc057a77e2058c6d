"""Narrow band whose width follows the front's speed along each axis, for 3-D (any-D) tubes.

The solver's band (band.py) is a box of the same half-width on every axis, sized for the total CFL
number: between rebuilds the front may move `cfl` cells along any axis. On the Citation
alpha-theta-q grid (core/citation/reach.py) the speeds differ by an order of magnitude per axis:
per step the front moves up to dt max a_k / dx_k cells along axis k, about 1.1 cells along q,
0.36 along alpha and 0.06 along theta at CFL 1.2 (the pitch acceleration of the elevator sets the
step). A box wide enough along q is 2-10 times wider than needed along the other two axes, and the
band's volume is its width along the front's normal: most cells it updates are never reached.

Here the half-width along axis k is w_k = stencil + ceil(period * c_k) + margin, with
c_k = cfl A_k / sum_j A_j (A_k = max a_k / dx_k) the cells the front moves per step along k at the
step cfl / sum_j A_j, so that a rebuild every `period` steps keeps the front and its stencil inside
the band (the same argument as band.py, per axis). The band's own step dt = cfl / top, with
top its largest rate, can be larger than the grid's; each rebuild then takes
every = min_k floor((w_k - stencil) / (dt A_k)) steps, never fewer than 1, so the guarantee holds
for every step.

The march is the solver's (kernels/templates.py MARCH), driven from Python: each Runge-Kutta stage
is one call of the generated kernel's `stage_<scheme>` over the band's spans (nogil, so the forward
and backward solves run side by side), and the rebuild composes band.py's marking, a dilation per
axis with that axis's width, and the span builder with the last axis's width.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba as nb
import numpy as np

from core.hj import band
from core.hj.derivatives import GHOST_LAYERS
from core.hj.grid import Grid
from core.hj.kernels import compiled_kernels
from core.hj.numpy_reference import rk_weights
from core.hj.solver import DIRECTIONS, Hamiltonian, ReachTube, SolveJob, SolverSettings, cfl_rate

G = GHOST_LAYERS
# a far field at one time: padded values before and after it, and the weight of the second
FarValues = tuple[np.ndarray, np.ndarray, float]


@dataclass(frozen=True)
class AxisBand:
    """period: steps between band rebuilds at the grid's step; margin: cells added to every axis's
    half-width beyond what the front's speed needs (a buffer against stale values at the band's
    edge, which the stencil of the cells near it reads)."""

    period: int = 3
    margin: int = 1

    def __post_init__(self):
        if self.period < 1:
            raise ValueError(f"AxisBand.period: {self.period} must be >= 1")
        if self.margin < 0:
            raise ValueError(f"AxisBand.margin: {self.margin} must be >= 0")

    def widths(self, axis_rates: np.ndarray, cfl: float) -> tuple[int, ...]:
        """Half-width per axis from A_k = max a_k / dx_k (module docstring)."""
        cells_per_step = cfl * axis_rates / axis_rates.sum() if axis_rates.sum() > 0 else axis_rates
        return tuple(G + int(math.ceil(self.period * c)) + self.margin for c in cells_per_step)


def rebuild_every(widths: Sequence[int], axis_rates: np.ndarray, dt: float) -> int:
    """Steps until the front (dt A_k cells per step along axis k) and its stencil may leave the band."""
    steps = [(w - G) / (dt * a) for w, a in zip(widths, axis_rates, strict=True) if a > 0]
    return max(1, int(math.floor(min(steps)))) if steps else 1 << 30


@nb.njit(cache=True, nogil=True)
def blend_outside(v, lo, hi, r, spans, nspans, out):
    """out := v on the band's cells, lo + r (hi - lo) on the others (all: (lines, padded last
    axis) views of padded arrays)."""
    r = out.dtype.type(r)
    for line in range(out.shape[0]):
        for i in range(out.shape[1]):
            out[line, i] = lo[line, i] + r * (hi[line, i] - lo[line, i])
        for s in range(nspans[line]):
            for i in range(spans[line, 2 * s] + G, spans[line, 2 * s + 1] + G):
                out[line, i] = v[line, i]


def _view3(a: np.ndarray, k: int) -> np.ndarray:
    """`a` as (before, axis k, after), the form band.py's functions take."""
    return a.reshape(int(np.prod(a.shape[:k])), a.shape[k], int(np.prod(a.shape[k + 1 :])))


@dataclass
class _Band:
    """Band state of one march: the spans the stage kernels walk, the work arrays of a rebuild."""

    widths: tuple[int, ...]
    rate: np.ndarray  # padded CFL rate per node, 0 in the ghosts
    spans: np.ndarray
    nspans: np.ndarray
    mask: np.ndarray
    scratch: np.ndarray

    @classmethod
    def empty(cls, widths, rate: np.ndarray) -> _Band:
        lines = int(np.prod(rate.shape[:-1]))
        n_last = rate.shape[-1] - 2 * G
        return cls(
            widths,
            rate,
            np.zeros((lines, 2 * band.max_spans(n_last)), dtype=np.int64),
            np.zeros(lines, dtype=np.int64),
            np.zeros(rate.shape, dtype=np.bool_),
            np.zeros(rate.shape, dtype=np.bool_),
        )

    def outside_from(self, far: FarValues, v: np.ndarray, out: np.ndarray) -> None:
        """out := v on the band's cells, the far field elsewhere (padded arrays)."""
        lo, hi, r = far
        lines = self.spans.shape[0]
        blend_outside(
            v.reshape(lines, -1),
            lo.reshape(lines, -1),
            hi.reshape(lines, -1),
            r,
            self.spans,
            self.nspans,
            out.reshape(lines, -1),
        )

    def rebuild(self, v: np.ndarray) -> float:
        """Cells within widths[k] along each axis k of a sign change of v -> spans; returns the
        band's largest CFL rate."""
        ndim = v.ndim
        self.mask.fill(False)
        for k in range(ndim):
            band.mark_sign_changes(_view3(v, k), _view3(self.mask, k))
        for k in range(ndim - 1):
            band.dilate_axis(_view3(self.mask, k), self.widths[k], _view3(self.scratch, k))
        lines = self.spans.shape[0]
        return float(
            band.line_spans(
                self.mask.reshape(lines, -1),
                self.rate.reshape(lines, -1),
                G,
                self.widths[-1],
                self.spans,
                self.nspans,
            )
        )


def solve(
    grid: Grid,
    hamiltonian: Hamiltonian,
    target_values: np.ndarray,
    horizon: float,
    direction: str = "backward",
    settings: SolverSettings = SolverSettings(),
    axis_band: AxisBand = AxisBand(),
    far_field: Callable[[float], FarValues] | None = None,
) -> ReachTube:
    """`core.hj.solver.solve` with the axis-scaled band (settings.band_cells is not used).

    far_field(t): values at time-to-go t as (lo, hi, r), two padded arrays and the weight of hi
    (e.g. a coarse solve's snapshots, refine.py); at each rebuild the frozen cells take
    lo + r (hi - lo) instead of keeping the values they had when the band left
    them, so the stencils at the band's edge read a value function that has moved on."""
    if direction not in DIRECTIONS:
        raise ValueError(f"direction: {direction!r} not in {sorted(DIRECTIONS)}")
    if target_values.shape != grid.shape or hamiltonian.ndim != grid.ndim:
        raise ValueError("target_values and the Hamiltonian must match the grid")
    t0 = time.perf_counter()
    dtype = np.dtype(settings.dtype)
    T = dtype.type
    alphas = np.ascontiguousarray(hamiltonian.dissipation(grid.states()), dtype=dtype)
    kernels = compiled_kernels(hamiltonian.value, grid.ndim, parallel=False)
    stage = getattr(kernels, f"stage_{settings.scheme}")
    interior = tuple(slice(G, -G) for _ in range(grid.ndim))
    w = np.zeros(tuple(s + 2 * G for s in grid.shape), dtype=dtype)
    w[interior] = target_values
    kernels.fill_ghosts(w)
    a, b = w.copy(), w.copy()
    rate = np.zeros(w.shape)
    rate[interior] = cfl_rate(grid, alphas)
    axis_rates = np.array([(alphas[k] / grid.spacing[k]).max() for k in range(grid.ndim)])
    state = _Band.empty(axis_band.widths(axis_rates, settings.cfl), rate)
    args = (
        *[x.astype(dtype) for x in grid.axes],
        (1.0 / grid.spacing).astype(dtype),
        np.concatenate([alphas, hamiltonian.fields_on(grid, dtype)]),
        np.asarray(hamiltonian.params, dtype=dtype),
        T(DIRECTIONS[direction]),
        T(0) if settings.tube else T(np.inf),
        state.spans,
        state.nspans,
    )
    weights = [(T(p), T(q)) for p, q in rk_weights(settings.order)]
    interval = horizon / settings.n_outputs
    out = np.empty((settings.n_outputs + 1,) + grid.shape, dtype=dtype)
    out[0] = w[interior]
    steps, since, every, top = 0, 0, 0, 0.0
    for k in range(settings.n_outputs):
        left = interval
        while left > 0:
            if since >= every:
                if far_field is not None and steps > 0:
                    state.outside_from(far_field(k * interval + (interval - left)), w, a)
                    kernels.fill_ghosts(a)
                    w, a = a, w
                # frozen cells hold w's value in every buffer, so any stage may read them
                band.copy_all(w, a)
                band.copy_all(w, b)
                top = state.rebuild(w)
                every = rebuild_every(state.widths, axis_rates, settings.cfl / top) if top > 0 else 1 << 30
                since = 0
            n = max(1, int(np.ceil(left / (settings.cfl / top) - 1e-9))) if top > 0 else 1
            m = min(n, every - since)
            dt = T(left / n)
            for _ in range(m):
                src = w
                for s, (wa, wb) in enumerate(weights):
                    dst = a if s % 2 == 0 else b  # a stage never writes the buffer it reads
                    stage(src, w, dst, wa, wb, dt, *args)
                    kernels.fill_ghosts(dst)
                    src = dst
                if src is b:  # order 2 ends in b
                    a, b = b, a
                w, a = a, w
            steps += m
            since += m
            left = 0.0 if m == n else left - m * float(dt)
        out[k + 1] = w[interior]
    return ReachTube(
        grid=grid,
        times=np.linspace(0.0, horizon, settings.n_outputs + 1),
        values=out,
        dt=horizon / steps,
        steps=steps,
        solve_s=time.perf_counter() - t0,
    )


def solve_concurrently(
    jobs: Sequence[SolveJob],
    settings: SolverSettings = SolverSettings(),
    axis_band: AxisBand = AxisBand(),
    far_fields: Sequence[Callable[[float], FarValues] | None] | None = None,
) -> list[ReachTube]:
    """Independent `solve` calls side by side, one thread each (as `core.hj.solver.solve_concurrently`),
    job i with far_fields[i]."""
    fars = list(far_fields) if far_fields is not None else [None] * len(jobs)

    def run(i: int) -> ReachTube:
        grid, hamiltonian, target, horizon, direction = jobs[i]
        return solve(grid, hamiltonian, target, horizon, direction, settings, axis_band, fars[i])

    with ThreadPoolExecutor(max_workers=min(len(jobs), os.cpu_count() or 1)) as pool:
        return list(pool.map(run, range(len(jobs))))
