"""The 5 s manoeuvring envelope of seed 000 Sec. 2.3 / Fig. 9: trim, forward, backward and safe sets.

* trim: the stable, controllable trim envelope (core/rcam/trim.py, `safe_trim`), the a-priori safe set,
  here as an implicit function (`trim_margin`);
* target K: by default the largest-area rectangle inscribed in the trim envelope (Fig. 9, L10), or the
  trim envelope itself (`target="trim"`);
* backward: states from which K can be reached within the horizon (the survivable envelope);
* forward: states reachable from K within the horizon (time-reversed dynamics);
* safe = forward & backward.

Both tubes come from the generic level-set solver (core/hj) with the robust V-gamma Hamiltonian
(core/rcam/hamiltonian.py); the value functions are kept (negative inside, hj_reachability convention)
together with the intermediate-horizon snapshots that minimum-time feedback needs.

Default product grid: V in [45, 150] m/s x gamma in [-0.4, 0.4] rad (literature 6.4), 101 x 101
nodes (1.05 m/s x 0.46 deg cells), WENO5 + TVD-RK2, CFL 1.2, float32 (every constant of the
kernel, the derivatives and the Hamiltonian typed as the values, so the stage runs twice float64's
lanes per vector: masks identical to float64 on the bench grids, values within 1e-6 near the
front; tests/rcam/test_envelope_vgamma.py), 10 snapshots (every 0.5 s of a 5 s horizon).

Time stepping: the two-stage TVD-RK2 (Heun) at CFL 1.2 instead of the three-stage TVD-RK3, i.e. 2/3
of the stage updates for the same steps. Solved on every cell, its values equal those of TVD-RK3 at
CFL 0.75 to 3e-4 on the nominal and 5e-4 on the alpha_max 8 deg model (tests/rcam/
test_envelope_vgamma.py): the time-stepping error is far below the grid's, and the masks against
an 801 x 801 reference (bench/reach.py) are those of RK3. Its stability margin, measured on the
peer grid of bench/reach.py with 8- and 10-cell bands: masks unchanged up to CFL 1.6, worse from
1.8 (RK3 has its limit between 1.8 and 2.0 there).

Two ways to run the pair, the same values either way:
* side by side, one single-threaded kernel per core (hj.solver.solve_concurrently, the default):
  those kernels are compiled ahead of time (hj/kernels/aot.py), so a new process (`sfe envelope`,
  a test, a database build) solves its first pair as fast as its later ones;
* `all_cores=True`: one tube after the other, every stage split over all cores (numba's parallel
  kernel, JIT): faster in a process that has loaded that kernel (numba's set-up, 0.3-1 s, is paid
  once, by `warm_up(all_cores=True)`), i.e. the server's exact-solve worker (bench/reach.py times
  both: `concurrent` and `parallel`).

Narrow band of 9 cells (hj/band.py): only cells within 9 cells of the front are updated and the
time step follows the band's CFL bound (the max of sum_i a_i / dx_i over the band's cells only,
never more steps than the whole grid's bound). Over icing, alpha_max 8 deg, bank 30/45 deg and robust
conditions the masks differ from the full-grid solve in 0-2 cells (IoU >= 0.9994,
tests/rcam/test_envelope_vgamma.py), well inside the full solve's own error against an 801 x 801
reference (IoU 0.989 / 0.992). Away from the front the value functions are frozen (their sign is
kept, their magnitude is not). 9 cells rather than 8 since RK2: with 8, the peer's 201 x 201 masks
of bench/reach.py lay 1-2 cells further from the reference (IoU 0.9924 / 0.9957 against RK3's
0.9925 / 0.9958); 9 holds them (0.9925 / 0.9958) and 101 x 101 (0.9854 / 0.9902 against 0.9853 /
0.9901).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from core.hj import Grid, ReachTube, SolverSettings, sets, solve
from core.hj.solver import solve_concurrently
from core.rcam.hamiltonian import vgamma_hamiltonian
from core.rcam.trim import elevator_trim, trim_inputs
from core.rcam.vgamma import VGammaModel, state_jacobian

DEFAULT_V = np.linspace(45.0, 150.0, 101)
DEFAULT_GAMMA = np.linspace(-0.4, 0.4, 101)
ENVELOPE_SETTINGS = SolverSettings(scheme="weno5", order=2, cfl=1.2, n_outputs=10, dtype="float32", band_cells=9)
TARGETS = ("rectangle", "trim")
# The server's first envelope on a machine whose kernels are not compiled yet: the same scheme on the
# plain-numpy backend (core/hj/solver.py, Hamiltonian.array_value: nothing to compile) over a 31 x 31
# grid of the same extent (the RCAM's: 3.5 m/s x 1.5 deg cells), full grid (the narrow band is numba's). Labelled
# "coarse" and replaced by the exact solve once the kernels are ready.
COARSE_NODES = 31
COARSE_V = np.linspace(DEFAULT_V[0], DEFAULT_V[-1], COARSE_NODES)
COARSE_GAMMA = np.linspace(DEFAULT_GAMMA[0], DEFAULT_GAMMA[-1], COARSE_NODES)
COARSE_SETTINGS = SolverSettings(scheme="weno5", order=3, cfl=1.2, n_outputs=1, dtype="float32", backend="numpy")


@dataclass
class ManeuveringEnvelope:
    V: np.ndarray  # (N,) m/s
    gamma: np.ndarray  # (M,) rad
    target: np.ndarray  # (M, N) bool
    trim: np.ndarray  # (M, N) bool, stable trimmable
    forward: np.ndarray  # (M, N) bool
    backward: np.ndarray  # (M, N) bool
    safe: np.ndarray  # (M, N) bool
    forward_value: np.ndarray  # (M, N) float, forward = {forward_value <= 0}
    backward_value: np.ndarray  # (M, N) float, backward = {backward_value <= 0}
    horizon_s: float
    solve_s: float  # wall time of the forward + backward solves
    source: str  # "exact" | "database" | "coarse"
    target_value: np.ndarray | None = field(default=None, repr=False)  # l(x), target = {l <= 0}
    trim_value: np.ndarray | None = field(default=None, repr=False)  # trim margin, trim = {<= 0}
    forward_tube: ReachTube | None = field(default=None, repr=False)  # all snapshots (exact solves)
    backward_tube: ReachTube | None = field(default=None, repr=False)
    target_box: tuple | None = None  # ((gamma_lo, V_lo), (gamma_hi, V_hi)) of the rectangle target

    @property
    def grid(self) -> Grid:
        return Grid.from_axes(self.gamma, self.V)


def _check_axes(V, gamma):
    V = DEFAULT_V if V is None else np.asarray(V, dtype=float)
    gamma = DEFAULT_GAMMA if gamma is None else np.asarray(gamma, dtype=float)
    if V.min() <= 0:
        raise ValueError(f"V: airspeeds must be > 0 m/s, got min {V.min():g}")
    if np.abs(gamma).max() >= np.pi / 2:
        raise ValueError(f"gamma: must lie in (-pi/2, pi/2) rad, got max |gamma| {np.abs(gamma).max():g}")
    return V, gamma


def trim_margin(model: VGammaModel, V, gamma, phi: float = 0.0, beta: float = 0.0) -> np.ndarray:
    """The stable trim envelope as an implicit function: (M, N), negative inside.

    The largest normalised violation of the trim conditions of core/rcam/trim.py (thrust, alpha and
    elevator within bounds; trace < 0 and det > 0 of the 2x2 Jacobian). Its sign reproduces
    `trim_envelope(...).safe_trim` node by node, and unlike a distance transform of that mask it
    moves continuously with the aircraft condition, which the value database relies on.
    """
    VV, GG = np.meshgrid(V, gamma)
    alpha, thrust = trim_inputs(model, VV, GG, phi, beta)
    elevator = elevator_trim(model, VV, alpha, thrust)
    J11, J12, J21, J22 = state_jacobian(model, VV, GG, alpha, phi, beta)

    def outside(x, lo, hi):
        return np.maximum(lo - x, x - hi) / (hi - lo)

    eps = 1e-12
    return np.max(
        np.stack(
            [
                outside(thrust, model.T_min, model.T_max),
                outside(alpha, model.alpha_min, model.alpha_max),
                outside(elevator, model.elevator_min, model.elevator_max),
                (J11 + J22) / (np.abs(J11) + np.abs(J22) + eps),
                -(J11 * J22 - J12 * J21) / (np.abs(J11 * J22) + np.abs(J12 * J21) + eps),
            ]
        ),
        axis=0,
    )


def rectangle_in(grid: Grid, margin: np.ndarray):
    """Largest-area rectangle inside {margin <= 0} (the Fig. 9 target) as ((gamma_lo, V_lo), (gamma_hi, V_hi)).

    The largest rectangle of inside nodes, then each edge moved outward to the nearest zero crossing
    of the linearly interpolated margin along its side, so the rectangle follows the trim boundary
    to sub-cell accuracy instead of jumping a cell at a time.
    """
    rows, cols = sets.largest_rectangle(margin <= 0)
    r0, r1, c0, c1 = rows.start, rows.stop - 1, cols.start, cols.stop - 1
    (g_axis, v_axis), (dg, dv) = grid.axes, grid.spacing

    def reach(inner, outer):
        """Fraction of a cell the edge can move: the first zero crossing along the side."""
        crossing = np.where(outer > 0, inner / np.minimum(inner - outer, -1e-30), 1.0)
        return float(np.clip(crossing, 0.0, 1.0).min())

    M, N = margin.shape
    g_lo = g_axis[r0] - (dg * reach(margin[r0, c0 : c1 + 1], margin[r0 - 1, c0 : c1 + 1]) if r0 > 0 else 0.0)
    g_hi = g_axis[r1] + (dg * reach(margin[r1, c0 : c1 + 1], margin[r1 + 1, c0 : c1 + 1]) if r1 < M - 1 else 0.0)
    v_lo = v_axis[c0] - (dv * reach(margin[r0 : r1 + 1, c0], margin[r0 : r1 + 1, c0 - 1]) if c0 > 0 else 0.0)
    v_hi = v_axis[c1] + (dv * reach(margin[r0 : r1 + 1, c1], margin[r0 : r1 + 1, c1 + 1]) if c1 < N - 1 else 0.0)
    return (g_lo, v_lo), (g_hi, v_hi)


def target_function(grid: Grid, margin: np.ndarray, target: str = "rectangle"):
    """Implicit target l(x) (negative inside) from the trim margin and, for the rectangle, its corners."""
    if target not in TARGETS:
        raise ValueError(f"target: {target!r} not in {list(TARGETS)}")
    if not (margin <= 0).any():
        raise ValueError("trim envelope is empty on this grid: no stable trim point to reach")
    if target == "trim":
        return margin, None
    lo, hi = rectangle_in(grid, margin)
    return sets.rectangle(grid, lo, hi), (lo, hi)


def maneuvering_envelope(
    model: VGammaModel,
    V=None,
    gamma=None,
    phi: float = 0.0,
    beta: float = 0.0,
    horizon_s: float = 5.0,
    target: str = "rectangle",
    sigma=None,
    kappa: float = 2.0,
    settings: SolverSettings | None = None,
    all_cores: bool = False,
) -> ManeuveringEnvelope:
    """Trim, forward, backward and safe sets over `horizon_s` (robust to N(c_hat, sigma) at kappa);
    all_cores: how the pair runs (module docstring)."""
    V, gamma = _check_axes(V, gamma)
    if not 0.0 < horizon_s <= 60.0:
        raise ValueError(f"horizon_s: {horizon_s} outside (0, 60] s")
    settings = ENVELOPE_SETTINGS if settings is None else settings
    grid = Grid.from_axes(gamma, V)
    margin = trim_margin(model, V, gamma, phi, beta)
    l, box = target_function(grid, margin, target)
    hamiltonian = vgamma_hamiltonian(model, phi, beta, sigma, kappa)
    t0 = time.perf_counter()
    jobs = [(grid, hamiltonian, l, horizon_s, direction) for direction in ("backward", "forward")]
    if all_cores:
        backward, forward = (solve(*job, settings=replace(settings, parallel=True)) for job in jobs)
    else:
        backward, forward = solve_concurrently(jobs, settings)
    solve_s = time.perf_counter() - t0
    return ManeuveringEnvelope(
        V=V,
        gamma=gamma,
        target=l <= 0,
        trim=margin <= 0,
        forward=forward.final <= 0,
        backward=backward.final <= 0,
        safe=(forward.final <= 0) & (backward.final <= 0),
        forward_value=forward.final,
        backward_value=backward.final,
        horizon_s=float(horizon_s),
        solve_s=solve_s,
        source="exact",
        target_value=l,
        trim_value=margin,
        forward_tube=forward,
        backward_tube=backward,
        target_box=box,
    )


def coarse_envelope(
    model: VGammaModel,
    phi: float = 0.0,
    beta: float = 0.0,
    horizon_s: float = 5.0,
    sigma=None,
    extent: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> ManeuveringEnvelope:
    """The envelope on a COARSE_NODES^2 grid over `extent` ((V_lo, V_hi), (gamma_lo, gamma_hi): the
    exact grid's, which another aircraft's speed range sets; by default the default grid's) with
    COARSE_SETTINGS (no compilation), source "coarse", without the tubes' snapshots."""
    V, gamma = (
        (COARSE_V, COARSE_GAMMA)
        if extent is None
        else (np.linspace(*extent[0], COARSE_NODES), np.linspace(*extent[1], COARSE_NODES))
    )
    env = maneuvering_envelope(
        model, V, gamma, phi=phi, beta=beta, horizon_s=horizon_s, sigma=sigma, settings=COARSE_SETTINGS
    )
    return replace(env, source="coarse", forward_tube=None, backward_tube=None)


def warm_up(all_cores: bool = False) -> None:
    """Load (or, the first time on a machine, compile and cache) the V-gamma kernels that
    `maneuvering_envelope(..., all_cores=all_cores)` runs, so that a server never waits for numba on
    its first envelope."""
    from core.rcam.parameters import load_rcam
    from core.rcam.vgamma import vgamma_model

    model = vgamma_model(load_rcam())
    # the product grid, not a smaller one: its target rectangle is found by the compiled search
    # (core.hj.sets.largest_rectangle compiles only above 48 x 48 nodes), which must be loaded too
    for sigma in (None, np.zeros((5, 5))):  # nominal and robust kernels
        maneuvering_envelope(model, DEFAULT_V, DEFAULT_GAMMA, horizon_s=0.05, sigma=sigma, all_cores=all_cores)
