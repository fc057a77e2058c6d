"""Plain-numpy march of the solver's scheme (`SolverSettings(backend="numpy")`), n-dimensional.

The same discretisation as the fused kernel (solver.py docstring): ENO2 / WENO5 one-sided
derivatives, the Lax-Friedrichs numerical Hamiltonian, the tube clamp min(H, 0) and Shu-Osher
TVD-RK, on whole arrays instead of one loop nest. It is the in-process baseline of bench/reach.py
and the cross-check of the fused kernel in the tests. The Hamiltonian comes from its `array_value`
when it has one (the value function written for whole arrays: nothing is compiled, which is what
the server's first coarse envelopes need on a fresh machine), else from the generated module's
`hamiltonian_field`, since the value function is a scalar numba one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from core.hj import derivatives
from core.hj.derivatives import GHOST_LAYERS
from core.hj.grid import Grid
from core.hj.kernels import compiled_kernels

if TYPE_CHECKING:
    from core.hj.solver import Hamiltonian, SolverSettings

G = GHOST_LAYERS


def extrapolate_away_from_zero(padded: np.ndarray, axis: int) -> None:
    """Fill the G ghost layers of `axis` in place: a positive edge value grows outward, a
    negative one keeps decreasing (hj_reachability's `extrapolate_away_from_zero`)."""
    v = np.moveaxis(padded, axis, 0)
    n = v.shape[0]
    for edge, inner, step in ((G, G + 1, -1), (n - 1 - G, n - 2 - G, 1)):
        slope = np.sign(v[edge]) * np.abs(v[edge] - v[inner])
        for k in range(1, G + 1):
            v[edge + step * k] = v[edge] + k * slope


def one_sided(padded: np.ndarray, axis: int, scheme: str, inv_dx: float):
    """(p-, p+) on the interior along `axis` from a padded array, whole-array numpy."""
    n = padded.shape[axis]
    interior = [slice(G, s - G) for s in padded.shape]

    def shifted(offset):
        index = list(interior)
        index[axis] = slice(G + offset, n - G + offset)
        return padded[tuple(index)]

    T = padded.dtype.type
    if scheme == "weno5":
        um3, um2, um1, u0, up1, up2, up3 = (shifted(o) for o in range(-3, 4))
        return derivatives.weno5(um3, um2, um1, u0, up1, up2, up3, inv_dx, T)
    um2, um1, u0, up1, up2 = (shifted(o) for o in range(-2, 3))
    return derivatives.eno2(um2, um1, u0, up1, up2, inv_dx, T)


def rk_weights(order: int):
    """Shu-Osher TVD-RK as (w_base, w_stage) per stage: u_new = w_base u_n + w_stage (u + dt L(u))."""
    return {1: ((0.0, 1.0),), 2: ((0.0, 1.0), (0.5, 0.5)), 3: ((0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0))}[order]


def hamiltonian_field(grid: Grid, hamiltonian: Hamiltonian, dtype, parallel: bool):
    """(p, time_sign, prm, fields, out) -> None: H at every node, from `array_value` when the
    Hamiltonian has one (nothing compiled), else the generated kernel's `hamiltonian_field`;
    `fields` is the (k, *shape) array of `Hamiltonian.fields_on`."""
    array_value = hamiltonian.array_value
    if array_value is None:
        kernel = compiled_kernels(hamiltonian.value, grid.ndim, parallel).hamiltonian_field
        coords = [a.astype(dtype) for a in grid.axes]
        return lambda p, time_sign, prm, fields, out: kernel(
            *coords, *p, time_sign, prm, *((fields,) if len(fields) else ()), out
        )
    states = [s.astype(dtype) for s in grid.states()]

    def field(p, time_sign, prm, fields, out):
        out[...] = array_value(*states, *p, time_sign, prm, *fields)

    return field


def march(
    grid: Grid,
    hamiltonian: Hamiltonian,
    target: np.ndarray,
    alphas: np.ndarray,
    interval: float,
    time_sign: float,
    settings: SolverSettings,
    out: np.ndarray,
    max_dt: float,
) -> int:
    """Fill out[1..] with the value every `interval` of time-to-go, in equal steps of at most
    `max_dt` (the CFL step, solver.time_step); returns the number of steps."""
    sub = max(1, int(np.ceil(interval / max_dt - 1e-9)))
    dt = interval / sub
    dtype = target.dtype
    inv_dx = (1.0 / grid.spacing).astype(dtype)
    prm = np.asarray(hamiltonian.params, dtype=dtype)
    fields = hamiltonian.fields_on(grid, dtype)
    h_of = hamiltonian_field(grid, hamiltonian, dtype, settings.parallel)
    h_field = np.empty(grid.shape, dtype=dtype)

    def padded_of(values):
        p = np.pad(values, G)
        for axis in range(grid.ndim):
            extrapolate_away_from_zero(p, axis)
        return p

    def rate(values):
        p = padded_of(values)
        pairs = [one_sided(p, axis, settings.scheme, inv_dx[axis]) for axis in range(grid.ndim)]
        h_of([0.5 * (m + q) for m, q in pairs], dtype.type(time_sign), prm, fields, h_field)
        numerical = h_field + sum(0.5 * alphas[k] * (q - m) for k, (m, q) in enumerate(pairs))
        return np.minimum(numerical, 0.0) if settings.tube else numerical

    weights = rk_weights(settings.order)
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
