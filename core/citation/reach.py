"""Citation II reachable sets with the real control surfaces (seed 001 Sec. V.B and VI.B).

Longitudinal, 3-D, x = (alpha, theta, q) at fixed V (eq. 18, 22-24, Table 3): flap and elevator are
the inputs, thrust holds Vdot = 0. Lateral, 2-D, x = (beta, r) on the p = phi = 0 plane at the
longitudinal trim (eq. 25, 28-30, Table 6): the rudder is the input, the aileron holds pdot = 0 and
thrust holds Vdot = 0. Both reduced systems are exactly control-affine (core/citation/dynamics.py:
`longitudinal_affine`, `lateral_affine`),

    xdot = f0(x) + B u,   u in the box [u_lo, u_hi],

with a state-dependent drift f0 and a *constant* gain B (V, alpha_trim and theta_trim are fixed,
the thrust and aileron that hold V and p do not depend on the inputs). So the Hamiltonian of eq. 23
for the generic solver (core/hj, hj_reachability conventions: target {l <= 0}, reach = there exists
an input) is

    H(x, p) = min_u (s p) . (f0(x) + B u) = s p . f0(x) + sum_j min(c_j u_lo_j, c_j u_hi_j),
    c_j = s p . B[:, j],

the bang-bang law of eq. 24 / eq. 30 (s = time_sign, -1 for the forward set). The drift is not
re-derived here: `dynamics.py` evaluates it once on the grid nodes and the solver hands its
components to the compiled Hamiltonian as per-node fields (core/hj/solver.py `Hamiltonian.fields`),
loaded beside the dissipation bounds. That keeps a single copy of the flight physics and replaces
the trigonometry of every stage by n loads.

The dissipation bounds a_i(x) = max over the input-box vertices of |f0_i(x) + B_i u| are exact,
because each rate is affine in u.

The target is the trim set thickened to |q| <= 0.01 rad/s (|r| <= 0.01 rad/s): either its bounding
box, l of eq. 22 / eq. 28 literally ("box"), or the trim grid's own mask on the reach grid ("trim").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from core.citation.dynamics import lateral_affine, lateral_target, longitudinal_affine, longitudinal_target
from core.citation.model import CitationModel
from core.citation.trim import lateral_trim_set, longitudinal_trim_envelope, trim_grid
from core.hj import refine, sets
from core.hj.grid import Grid
from core.hj.solver import Hamiltonian, ReachTube, SolverSettings, solve_concurrently

DEG = np.pi / 180.0
# Table 3: alpha [-20, 20] deg x theta [-45, 45] deg x q [-45.8, 45.8] deg/s, 100^3 nodes, T = 1 s
LONGITUDINAL_DOMAIN = ((-20 * DEG, -45 * DEG, -45.8 * DEG), (20 * DEG, 45 * DEG, 45.8 * DEG))
LONGITUDINAL_SHAPE = (100, 100, 100)
LONGITUDINAL_AXES = ("alpha", "theta", "q")
LONGITUDINAL_UNITS = ("rad", "rad", "rad/s")
# Table 6: beta [-60, 60] deg x r [-57.3, 57.3] deg/s, 200^2 nodes, T = 1 s
LATERAL_DOMAIN = ((-60 * DEG, -57.3 * DEG), (60 * DEG, 57.3 * DEG))
LATERAL_SHAPE = (200, 200)
LATERAL_AXES = ("beta", "r")
LATERAL_UNITS = ("rad", "rad/s")
RATE_THICKNESS = 0.01  # rad/s: |q| <= 0.01 (Sec. V.B), |r| <= 0.01 (Sec. VI.B)
MOTIONS = ("longitudinal", "lateral")
TARGETS = ("box", "trim")

# Parameter vector of the compiled Hamiltonians: per input j, (u_lo_j, u_hi_j, B_0j .. B_(n-1)j)


def affine_params(gain: np.ndarray, u_lo, u_hi) -> np.ndarray:
    """Parameter vector of `affine_value_2d/3d`: the input box and the gain B (n, m), input by input."""
    n, m = gain.shape
    return np.array([v for j in range(m) for v in (u_lo[j], u_hi[j], *gain[:, j])], dtype=float)


@nb.njit(fastmath=True, cache=True, inline="always")
def _bang_bang(c, prm, blk):
    """min over u in [u_lo, u_hi] of c u for the input whose block starts at prm[blk] (eq. 24 / 30)."""
    at_lo, at_hi = c * prm[blk], c * prm[blk + 1]
    return at_lo if at_lo < at_hi else at_hi


# Written so that LLVM vectorises the stage kernel's innermost loop (a loop over the inputs kept
# it scalar): the inputs are spelled out instead of looped over, and the minimum is a
# select, since two calls of the builtin `min` in the loop body also kept it scalar (probed on the
# generated 3-D stage: the assembly had scalar divisions only).
@nb.njit(fastmath=True, cache=True, inline="always")
def affine_value_3d(x0, x1, x2, p0, p1, p2, time_sign, prm, f0, f1, f2):
    """min_u (time_sign p) . (f0(x) + B u) for the drift (f0, f1, f2) at the node, a constant gain
    and two inputs (module docstring)."""
    q0 = time_sign * p0
    q1 = time_sign * p1
    q2 = time_sign * p2
    c_flap = q0 * prm[2] + q1 * prm[3] + q2 * prm[4]
    c_elevator = q0 * prm[7] + q1 * prm[8] + q2 * prm[9]
    return q0 * f0 + q1 * f1 + q2 * f2 + _bang_bang(c_flap, prm, 0) + _bang_bang(c_elevator, prm, 5)


@nb.njit(fastmath=True, cache=True, inline="always")
def affine_value_2d(x0, x1, p0, p1, time_sign, prm, f0, f1):
    """2-D, one-input twin of `affine_value_3d` (the solver calls H with a fixed number of arguments)."""
    q0 = time_sign * p0
    q1 = time_sign * p1
    return q0 * f0 + q1 * f1 + _bang_bang(q0 * prm[2] + q1 * prm[3], prm, 0)


def affine_dissipation(drift: np.ndarray, gain: np.ndarray, u_lo, u_hi) -> np.ndarray:
    """a_i(x) = max over the vertices of the input box of |f0_i(x) + B_i u| (exact for affine rates)."""
    m = gain.shape[1]
    out = np.zeros_like(drift)
    for vertex in np.ndindex(*(2,) * m):
        u = np.array([(u_lo, u_hi)[v][j] for j, v in enumerate(vertex)])
        out = np.maximum(out, np.abs(drift + (gain @ u).reshape((-1,) + (1,) * (drift.ndim - 1))))
    return out


def _constant_gain(gain: np.ndarray, n_state: int, n_inputs: int) -> np.ndarray:
    """(n, m) gain from a node-wise gain field; the reduction makes it constant (checked)."""
    g = gain.reshape(n_state, n_inputs, -1)
    spread = np.ptp(g, axis=-1)
    if np.any(spread > 1e-9 * max(1.0, np.abs(g).max())):
        raise ValueError("the input gain varies over the grid; the tabulated-affine Hamiltonian needs it constant")
    return g[..., 0]


@dataclass(frozen=True)
class ReducedSystem:
    """xdot = drift + gain @ u on a grid, u in [u_lo, u_hi]; what the Hamiltonian and Monte Carlo need."""

    motion: str
    grid: Grid
    drift: np.ndarray = field(repr=False)  # (n, *shape)
    gain: np.ndarray  # (n, m)
    u_lo: np.ndarray
    u_hi: np.ndarray
    inputs: tuple[str, ...]

    def hamiltonian(self) -> Hamiltonian:
        prm = affine_params(self.gain, self.u_lo, self.u_hi)
        value = affine_value_3d if self.grid.ndim == 3 else affine_value_2d
        if self.gain.shape[1] != (2 if self.grid.ndim == 3 else 1):
            raise ValueError(
                f"{self.motion}: the compiled Hamiltonians take 2 inputs in 3-D, 1 in 2-D; got {self.gain.shape[1]}"
            )
        alphas = affine_dissipation(self.drift, self.gain, self.u_lo, self.u_hi)
        return Hamiltonian(value, prm, lambda states: alphas, ndim=self.grid.ndim, fields=lambda states: self.drift)


def longitudinal_grid(shape=LONGITUDINAL_SHAPE) -> Grid:
    return Grid(LONGITUDINAL_DOMAIN[0], LONGITUDINAL_DOMAIN[1], tuple(shape))


def lateral_grid(shape=LATERAL_SHAPE) -> Grid:
    return Grid(LATERAL_DOMAIN[0], LATERAL_DOMAIN[1], tuple(shape))


def longitudinal_system(model: CitationModel, grid: Grid) -> ReducedSystem:
    """Eq. 18 at fixed V with thrust holding V: inputs (flap, elevator) of Table 2."""
    if grid.ndim != 3:
        raise ValueError("longitudinal_system: needs a 3-D (alpha, theta, q) grid")
    drift, gain = longitudinal_affine(model, *grid.states())
    b = model.params.bounds
    return ReducedSystem(
        "longitudinal",
        grid,
        drift,
        _constant_gain(gain, 3, 2),
        np.array([b.flap_min, b.elevator_min]),
        np.array([b.flap_max, b.elevator_max]),
        ("flap", "elevator"),
    )


def lateral_system(model: CitationModel, grid: Grid, alpha: float, theta: float) -> ReducedSystem:
    """Eq. 25 on p = phi = 0 at (alpha, theta): input rudder of Table 5, aileron holds pdot = 0."""
    if grid.ndim != 2:
        raise ValueError("lateral_system: needs a 2-D (beta, r) grid")
    beta, r = grid.states()
    drift, gain = lateral_affine(model, alpha, theta, beta, r)
    b = model.params.bounds
    return ReducedSystem(
        "lateral",
        grid,
        drift,
        _constant_gain(gain, 2, 1),
        np.array([b.rudder_min]),
        np.array([b.rudder_max]),
        ("rudder",),
    )


def _trim_mask_on(grid_axes, trim_axes, trimmed: np.ndarray) -> np.ndarray:
    """Nearest trim-grid flag at each reach-grid node (False outside the trim grid's range).

    `trimmed` is indexed like `trim_axes` (one array per reach axis, same order)."""
    index, inside = [], np.ones([a.size for a in grid_axes], dtype=bool)
    mesh = np.meshgrid(*grid_axes, indexing="ij")
    for x, t in zip(mesh, trim_axes):
        step = t[1] - t[0]
        k = np.rint((x - t[0]) / step).astype(int)
        inside &= (k >= 0) & (k < t.size)
        index.append(np.clip(k, 0, t.size - 1))
    return inside & trimmed[tuple(index)]


@dataclass(frozen=True)
class TrimTarget:
    box: tuple  # ((lo, hi), ...) per reach axis, the bounding box of the trim set
    values: np.ndarray = field(repr=False)  # l(x) on the reach grid, negative inside
    trim_points: int  # trimmed points on the trim grid
    alpha_trim: float  # the representative trim point (Table 4 analogue)
    theta_trim: float


def trim_axes(model: CitationModel, refinement: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The (alpha, theta) trim grid of Table 2, its resolutions divided by `refinement`."""
    b, s = model.params.bounds, model.params.trim
    if refinement < 1:
        raise ValueError(f"trim refinement {refinement} must be a whole number >= 1")
    return (
        trim_grid(b.alpha_min, b.alpha_max, s.alpha_res / refinement),
        trim_grid(b.theta_min, b.theta_max, s.theta_res / refinement),
    )


def _trim_envelope(model: CitationModel, refinement: int):
    return longitudinal_trim_envelope(model, *trim_axes(model, refinement))


def longitudinal_trim_target(
    model: CitationModel, grid: Grid, kind: str = "box", trim_refinement: int = 1
) -> TrimTarget:
    """Trim set of Sec. V.A thickened to |q| <= 0.01 rad/s (eq. 22), on Table 2's trim grid or one
    `trim_refinement` times finer."""
    if kind not in TARGETS:
        raise ValueError(f"target: {kind!r} not in {list(TARGETS)}")
    trim = _trim_envelope(model, trim_refinement)
    rep = trim.representative()
    if rep is None:
        raise ValueError(
            f"no longitudinal trim point at Mach {model.condition.mach:g}, "
            f"{model.condition.altitude_m:g} m, {model.tail_loss_percent:g} % tail loss"
        )
    A, TH = np.meshgrid(trim.alpha, trim.theta)
    a, t = A[trim.trimmed], TH[trim.trimmed]
    box = ((float(a.min()), float(a.max())), (float(t.min()), float(t.max())), (-RATE_THICKNESS, RATE_THICKNESS))
    alpha, theta, q = grid.states()
    if kind == "box":
        values = -longitudinal_target(alpha, theta, q, box)
    else:
        mask2d = _trim_mask_on(grid.axes[:2], (trim.alpha, trim.theta), trim.trimmed.T)
        mask = mask2d[:, :, None] & (np.abs(grid.axes[2]) <= RATE_THICKNESS)[None, None, :]
        values = sets.from_mask(grid, mask)
    return TrimTarget(box=box, values=values, trim_points=trim.count, alpha_trim=rep[0], theta_trim=rep[1])


def lateral_trim_target(model: CitationModel, grid: Grid, trim_refinement: int = 1) -> TrimTarget:
    """Sideslip trim set of Sec. VI.A at the longitudinal trim (on Table 2's grid or one
    `trim_refinement` times finer), thickened to |r| <= 0.01 rad/s (eq. 28). The trim set is an
    interval of beta, so its box and its mask coincide."""
    trim = _trim_envelope(model, trim_refinement)
    rep = trim.representative()
    if rep is None:
        raise ValueError(
            f"no longitudinal trim point (needed for the lateral set) at Mach {model.condition.mach:g}, "
            f"{model.condition.altitude_m:g} m, {model.tail_loss_percent:g} % tail loss"
        )
    lat = lateral_trim_set(model, *rep)
    beta_range = lat.beta_range()
    if beta_range is None:
        raise ValueError(
            f"no lateral trim point at Mach {model.condition.mach:g}, {model.condition.altitude_m:g} m, "
            f"{model.tail_loss_percent:g} % tail loss"
        )
    box = (beta_range, (-RATE_THICKNESS, RATE_THICKNESS))
    beta, r = grid.states()
    return TrimTarget(
        box=box, values=-lateral_target(beta, r, box), trim_points=lat.count, alpha_trim=rep[0], theta_trim=rep[1]
    )


@dataclass
class Envelopes:
    """Forward and backward reachable tubes of one case."""

    motion: str
    system: ReducedSystem
    target: TrimTarget
    forward: ReachTube
    backward: ReachTube

    @property
    def grid(self) -> Grid:
        return self.system.grid

    @property
    def axes(self) -> tuple[str, ...]:
        return LONGITUDINAL_AXES if self.motion == "longitudinal" else LATERAL_AXES

    @property
    def units(self) -> tuple[str, ...]:
        return LONGITUDINAL_UNITS if self.motion == "longitudinal" else LATERAL_UNITS


def percent_inside(values: np.ndarray) -> float:
    """Size metric of Figs. 19 and 29: % of grid nodes inside the set {v <= 0}."""
    return float(100.0 * np.count_nonzero(values <= 0.0) / values.size)


def reduced_case(model: CitationModel, motion: str, shape=None, target: str = "box", trim_refinement: int = 1):
    """(system, target) of one motion on its Table 3 / Table 6 domain (`shape` overrides the node
    count, `trim_refinement` divides the trim grid's resolutions)."""
    if motion not in MOTIONS:
        raise ValueError(f"motion: {motion!r} not in {list(MOTIONS)}")
    if motion == "longitudinal":
        grid = longitudinal_grid(shape or LONGITUDINAL_SHAPE)
        tgt = longitudinal_trim_target(model, grid, target, trim_refinement)
        return longitudinal_system(model, grid), tgt
    grid = lateral_grid(shape or LATERAL_SHAPE)
    tgt = lateral_trim_target(model, grid, trim_refinement)
    return lateral_system(model, grid, tgt.alpha_trim, tgt.theta_trim), tgt


def envelopes(
    model: CitationModel,
    motion: str,
    shape=None,
    horizon: float = 1.0,
    n_outputs: int = 4,
    settings: SolverSettings | None = None,
    target: str = "box",
    two_level: refine.TwoLevel | None = None,
    trim_refinement: int = 1,
) -> Envelopes:
    """Forward and backward reachable tubes of the trim set over `horizon` s (Sec. V.B / VI.B).

    two_level: solve coarse-to-fine instead (core/hj/refine.py: a coarse every-cell solve gives the
    far field of a fine band narrower than settings.band_cells). trim_refinement: the target's trim
    grid that many times finer than Table 2's."""
    system, tgt = reduced_case(model, motion, shape, target, trim_refinement)
    s = settings or SolverSettings()
    s = SolverSettings(**{**s.__dict__, "n_outputs": n_outputs})
    ham = system.hamiltonian()
    if two_level is not None:
        coarse, coarse_tgt = reduced_case(
            model, motion, two_level.coarse_grid(system.grid).shape, target, trim_refinement
        )
        forward, backward = refine.solve_pair(
            (system.grid, ham, tgt.values),
            (coarse.grid, coarse.hamiltonian(), coarse_tgt.values),
            horizon,
            s,
            two_level,
        )
        return Envelopes(motion, system, tgt, forward, backward)
    # side by side, one single-threaded kernel each: no parallel launch per Runge-Kutta stage
    # (hj.solver.solve_concurrently; bench/citation_reach.py times both ways)
    forward, backward = solve_concurrently(
        [(system.grid, ham, tgt.values, horizon, d) for d in ("forward", "backward")], s
    )
    return Envelopes(motion, system, tgt, forward, backward)


# ----------------------------------------------------------------------------- Monte Carlo (Fig. 20)


def _in_box(x, box) -> np.ndarray:
    return np.all([(x[k] >= lo) & (x[k] <= hi) for k, (lo, hi) in enumerate(box)], axis=0)


def monte_carlo_longitudinal(
    model: CitationModel,
    start,
    box,
    horizon: float = 1.0,
    n_histories: int = 2000,
    switch_s: float = 0.1,
    step_s: float = 0.005,
    seed: int = 0,
):
    """Sampled (flap, elevator) histories from one start state, as in Fig. 20: the inputs jump to new
    random values every `switch_s` (half the draws at a bound, where the optimal inputs of eq. 24
    live, half uniform inside), thrust holds V (clipped to its bounds), eq. 18 integrated with RK4.

    Returns (reached (n,) bool, first hit time (n,) s or inf, the inputs of each history
    (n, n_switches, 2)). A history reaches the target when its state enters `box` (alpha, theta, q)
    at a step, or q changes sign within a step with alpha and theta inside the box, since the box
    is only 2 x 0.01 rad/s thick in q."""
    from core.citation.dynamics import clipped_thrust, longitudinal_rates, thrust_for_constant_speed

    rng = np.random.default_rng(seed)
    b = model.params.bounds
    lo, hi = np.array([b.flap_min, b.elevator_min]), np.array([b.flap_max, b.elevator_max])
    n_sw = int(np.ceil(horizon / switch_s - 1e-9))
    bang = rng.random((n_histories, n_sw, 2)) < 0.5
    inputs = np.where(
        bang,
        np.where(rng.random((n_histories, n_sw, 2)) < 0.5, lo, hi),
        lo + (hi - lo) * rng.random((n_histories, n_sw, 2)),
    )

    def rates(x, u):
        T = clipped_thrust(model, thrust_for_constant_speed(model, x[0], x[1]))
        _, ad, qd, td = longitudinal_rates(model, x[0], x[1], x[2], T, u[:, 0], u[:, 1])
        return np.stack([ad, td, qd])

    x = np.repeat(np.asarray(start, dtype=float)[:, None], n_histories, axis=1)
    hit_t = np.where(_in_box(x, box), 0.0, np.inf)
    steps = int(round(horizon / step_s))
    for k in range(steps):
        u = inputs[:, min(int(k * step_s / switch_s + 1e-9), n_sw - 1)]
        k1 = rates(x, u)
        k2 = rates(x + 0.5 * step_s * k1, u)
        k3 = rates(x + 0.5 * step_s * k2, u)
        k4 = rates(x + step_s * k3, u)
        new = x + step_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        crossed = (np.sign(new[2]) != np.sign(x[2])) & _in_box(new[:2], box[:2]) & _in_box(x[:2], box[:2])
        hit = (_in_box(new, box) | crossed) & np.isinf(hit_t)
        hit_t[hit] = (k + 1) * step_s
        x = new
    return np.isfinite(hit_t), hit_t, inputs
