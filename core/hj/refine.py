"""Coarse-to-fine reachable tubes: a coarse every-cell solve supplies the far field of a fine
narrow-band solve (axis_band.py).

A narrow band freezes the cells it leaves at the value they had then; the stencils of the cells
at the band's edge read those stale values, and on thin sets (the Citation target is one q-cell
thick) a narrow band loses accuracy through them (core/citation/reach.py, bench/citation_reach.py:
IoU with the every-cell solve 0.98 at a (5, 5, 7)-cell band against 0.995 at the 16-cell box). The
same scheme on a grid with half the nodes per axis costs about a tenth of the fine every-cell
solve (1/8 of the cells, half the steps at the same CFL number) and its value function, interpolated, is
within a fraction of a fine cell of the fine one away from the front. Written into the frozen cells
at every rebuild, it lets the fine band stay narrow: the coarse solve says where the value
function went, the fine band says where its zero level set is.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from core.hj import axis_band
from core.hj.derivatives import GHOST_LAYERS as G
from core.hj.grid import Grid
from core.hj.numpy_reference import extrapolate_away_from_zero
from core.hj.solver import Hamiltonian, ReachTube, SolverSettings
from core.hj.solver import solve_concurrently as solve_every_cell


def prolongation(coarse: np.ndarray, fine: np.ndarray) -> np.ndarray:
    """(len(fine), len(coarse)) weights of linear interpolation from the coarse nodes of one axis."""
    step = coarse[1] - coarse[0]
    x = np.clip((fine - coarse[0]) / step, 0.0, coarse.size - 1.0)
    i0 = np.minimum(np.floor(x).astype(int), coarse.size - 2)
    r = x - i0
    w = np.zeros((fine.size, coarse.size))
    w[np.arange(fine.size), i0] = 1.0 - r
    w[np.arange(fine.size), i0 + 1] = r
    return w


def prolong(values: np.ndarray, weights: list[np.ndarray]) -> np.ndarray:
    """Multilinear interpolation of a coarse node field onto the fine nodes, one axis at a time."""
    out = values
    for k, w in enumerate(weights):
        out = np.moveaxis(np.tensordot(w, out, axes=(1, k)), 0, k)
    return out


@dataclass
class CoarseFarField:
    """far_field(t) of axis_band.solve from a coarse tube: its snapshots before and after t,
    interpolated onto the fine grid and padded like the fine solve's arrays (cached: consecutive
    rebuilds fall between the same two), and the linear weight of the later one."""

    tube: ReachTube
    weights: list[np.ndarray]
    dtype: np.dtype
    _cache: dict = field(default_factory=dict)

    def snapshot(self, k: int) -> np.ndarray:
        if k not in self._cache:
            for old in [j for j in self._cache if j < k - 1]:
                del self._cache[old]
            fine = prolong(self.tube.values[k].astype(float), self.weights)
            padded = np.zeros(tuple(n + 2 * G for n in fine.shape))
            padded[tuple(slice(G, -G) for _ in fine.shape)] = fine
            for axis in range(fine.ndim):
                extrapolate_away_from_zero(padded, axis)
            self._cache[k] = padded.astype(self.dtype)
        return self._cache[k]

    def __call__(self, t: float) -> axis_band.FarValues:
        times = self.tube.times
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2))
        r = float(np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0))
        return self.snapshot(k), self.snapshot(k + 1), r


@dataclass(frozen=True)
class TwoLevel:
    """coarse_factor: the coarse grid has (n - 1) / factor + 1 nodes per axis (rounded up to odd
    so that a centred target stays a node); coarse_outputs: snapshots of the coarse tube per
    horizon, the far field's time resolution."""

    band: axis_band.AxisBand = axis_band.AxisBand()
    coarse_factor: float = 2.0
    coarse_outputs: int = 20

    def coarse_grid(self, grid: Grid) -> Grid:
        shape = []
        for n in grid.shape:
            m = int(np.ceil((n - 1) / self.coarse_factor)) + 1
            shape.append(max(m + (m % 2 == 0), 7))
        return Grid(grid.lo, grid.hi, tuple(shape))


# grid, Hamiltonian on that grid, target values on that grid
Problem = tuple[Grid, Hamiltonian, np.ndarray]


def solve_pair(
    fine: Problem,
    coarse: Problem,
    horizon: float,
    settings: SolverSettings = SolverSettings(),
    two_level: TwoLevel = TwoLevel(),
) -> tuple[ReachTube, ReachTube]:
    """(forward, backward) tubes on the fine grid: both coarse every-cell solves side by side, then
    both fine band solves side by side with the coarse far fields. `coarse` is the same problem on
    `two_level.coarse_grid(fine grid)` (or any coarser grid over the same domain)."""
    directions = ("forward", "backward")
    coarse_settings = replace(settings, band_cells=0, n_outputs=two_level.coarse_outputs)
    tubes = solve_every_cell([(*coarse, horizon, d) for d in directions], coarse_settings)
    weights = [prolongation(c, f) for c, f in zip(coarse[0].axes, fine[0].axes, strict=True)]
    far = [CoarseFarField(t, weights, np.dtype(settings.dtype)) for t in tubes]
    forward, backward = axis_band.solve_concurrently(
        [(*fine, horizon, d) for d in directions], settings, two_level.band, far
    )
    return forward, backward
