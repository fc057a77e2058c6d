"""Bayesian identification of the reduced model's coefficients from sensor data (seed 000 Sec. 2.1.2,
eq. 11-18; closed forms of literature section 1.3).

Three linear-Gaussian measurement processes, all linear in the unknowns:

* state process (eq. 15), midpoint Euler on x = (V, gamma):
      x(k+1) - x(k) - h f0(x~, u~) = h G(x~, u~) c + tau,   tau ~ N(0, h S^-1)
  f0, G of eq. 9 (core.rcam.vgamma) with the thrust kept at its exact projection (T cos(alpha) cos(beta)
  along the path, T sin(alpha) normal to it): T and alpha are known inputs, so this costs nothing and
  removes eq. 3-4's small-angle bias (about 1 % of CL) without touching the linearity in c.
* accelerometer process: forces from the specific forces (eq. 11), the aerodynamic X force being
  m A_x - T (eq. 12 prints T - X_tot; with X_tot = m A_x including thrust the physical aerodynamic
  force is X_tot - T), rotated to the aerodynamic frame (eq. 13, with the standard order R_z(beta) R_y(alpha):
  eq. 13 prints R_y(alpha) R_z(beta), identical at beta = 0) -> x_a = [C_D, C_L] = A c + tau_a.
* moment process: C_m from eq. 14 with qdot from the gyro, regressed on eq. 10's
  M = [1, alpha, q c/V, delta_e, i_h, T / (qbar d_eng^2)] -> m, scalar precision S_m.

Rows are summed over blocks of `block_s` (default 0.05 s): the same processes aggregated over the
block (the state noise covariance scales with the block duration, the others with the sample count).
Summing keeps the information but divides the errors-in-variables bias that regressor noise
(alpha, V) causes by the number of samples per block; the qdot of the moment process telescopes to
(q_end - q_start) / duration, so gyro noise is not amplified by differentiation.

The accelerometer precision S_a is diagonal by default (`accel_precision="full"` gives the paper's
full matrix): the lift row's residual holds the tail/pitch-rate term the reduced model lacks, which
is deterministic, not noise; through the CD-CL noise correlation (common airspeed and alpha noise) a
full S_a lets it leak into the drag estimates (measured on 50 seeds: 2-sigma coverage of the drag
coefficients 86 % full, 93 % on 600 noise draws diagonal).

Each block contributes sufficient statistics (sums of H^T H, H^T y, y y^T per output pair); the
MAP (eq. 18) is found by block-coordinate ascent over the coefficients and the noise precisions
with conjugate priors (Gaussian on c and m, Wishart on S and S_a, Gamma = 1-D Wishart on S_m),
every step an exact maximiser; the posterior covariance is Lambda^-1 and the log model evidence
the closed form of literature 1.3 at the estimated precisions. OnlineIdentifier keeps running sums
of the statistics over a sliding window of blocks, so an update costs a few block-coordinate
iterations of 5x5 / 6x6 solves, whatever the window length.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from core.rcam.parameters import FORCE_COEFFICIENTS, MOMENT_COEFFICIENTS, RcamParameters
from core.atmosphere import density_fast
from core.sensors import SAMPLE_FIELDS, SensorSample
from core.rcam.vgamma import drift, regressor, vgamma_model

_F = {name: i for i, name in enumerate(SAMPLE_FIELDS)}
# fields each process reads (a NaN in any of them drops the block)
_NEEDED = np.array([_F[f] for f in ("t_s", "tas_mps", "alpha_rad", "beta_rad", "ax_mps2", "ay_mps2", "az_mps2",
                                    "p_radps", "q_radps", "r_radps", "phi_rad", "gamma_rad", "altitude_m",
                                    "thrust_N", "elevator_rad", "i_h_rad")])


@dataclass(frozen=True)
class IdentificationPrior:
    """Conjugate priors. Coefficients: Gaussian around the nominal database (rcam.toml) with a 1-sigma
    of `relative_sigma` times the magnitude (at least `min_sigma`: Table 1's Cm0 = -0.015 is not the
    RCAM value, literature 3.5, so a small coefficient must not get a tight prior); noise precisions:
    Wishart with nu0 = d + 1 and W0^-1 = `w0_inv` I (the vague limit: the updates become N R^-1)."""
    relative_sigma: float = 1.0
    min_sigma: float = 1.0
    w0_inv: float = 1e-12

    def gaussian(self, mean: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sigma = np.maximum(self.relative_sigma * np.abs(mean), self.min_sigma)
        return np.asarray(mean, dtype=float), np.diag(1.0 / sigma**2)


@dataclass(frozen=True)
class ProcessStats:
    """Sufficient statistics of one process over a set of blocks (each row pre-divided by its scale s)."""
    HtH: np.ndarray      # (d, d, P, P): sum_k H_k[i]^T H_k[j] / s_k
    Hty: np.ndarray      # (d, d, P):    sum_k H_k[i]^T y_k[j] / s_k
    yy: np.ndarray       # (d, d):       sum_k y_k[i] y_k[j] / s_k
    n: int               # number of blocks
    sum_log_s: float     # sum_k log s_k

    @property
    def d(self) -> int:
        return self.yy.shape[0]


@dataclass(frozen=True)
class MapSolution:
    theta: np.ndarray
    cov: np.ndarray
    precisions: list[np.ndarray]
    log_evidence: float
    iterations: int
    converged: bool


@dataclass(frozen=True)
class IdentificationResult:
    c: np.ndarray            # (5,) [CD0, CDa, CDa2, CL0, CLa]
    c_cov: np.ndarray        # (5, 5) posterior covariance
    m: np.ndarray            # (6,) [Cm0, Cma, Cmq, Cmde, Cm_ih, Cm_T]
    m_cov: np.ndarray        # (6, 6)
    log_evidence: float      # force model (state + accelerometer processes)
    m_log_evidence: float    # moment model
    n_samples: int           # sensor samples in the window
    converged: bool          # both MAP iterations converged and the window holds enough data
    S: np.ndarray = field(repr=False)    # state-process precision (2x2)
    S_a: np.ndarray = field(repr=False)  # accelerometer precision (2x2)
    S_m: float = 0.0
    window_s: float = 0.0    # time span of the data used

    @property
    def c_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.c_cov))

    @property
    def m_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.m_cov))

    def as_dict(self) -> dict:
        """The `sfe/identify/v1` payload (docs/INTERFACES.md)."""
        return {
            "schema": "sfe/identify/v1",
            "c": dict(zip(FORCE_COEFFICIENTS, map(float, self.c))),
            "c_sigma": dict(zip(FORCE_COEFFICIENTS, map(float, self.c_sigma))),
            "m": dict(zip(MOMENT_COEFFICIENTS, map(float, self.m))),
            "m_sigma": dict(zip(MOMENT_COEFFICIENTS, map(float, self.m_sigma))),
            "log_evidence": float(self.log_evidence),
            "m_log_evidence": float(self.m_log_evidence),
            "n_samples": int(self.n_samples),
            "window_s": float(self.window_s),
            "converged": bool(self.converged),
        }


# ---------------------------------------------------------------------------------------------
# rows of the three processes
# ---------------------------------------------------------------------------------------------

def _column(a: np.ndarray, name: str) -> np.ndarray:
    return a[..., _F[name]]


def _midpoint(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a[1:] + a[:-1])


def _density(altitude_m: np.ndarray) -> np.ndarray:
    """ISA density; NaN altitudes (dropped blocks) give NaN and are discarded with their block."""
    return density_fast(altitude_m)


def accelerometer_rows(params: RcamParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x_a = [C_D, C_L] from eq. 11-13 and A = d x_a / d c, per sample. Shapes (n, 2), (n, 2, 5)."""
    V, alpha, beta = _column(s, "tas_mps"), _column(s, "alpha_rad"), _column(s, "beta_rad")
    qS = 0.5 * _density(_column(s, "altitude_m")) * V**2 * params.S
    CX = (params.mass * _column(s, "ax_mps2") - _column(s, "thrust_N")) / qS
    CY = params.mass * _column(s, "ay_mps2") / qS
    CZ = params.mass * _column(s, "az_mps2") / qS
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    CD = -(ca * cb * CX + sb * CY + sa * cb * CZ)
    CL = sa * CX - ca * CZ
    one, zero = np.ones_like(alpha), np.zeros_like(alpha)
    A = np.stack([np.stack([one, alpha, alpha**2, zero, zero], -1),
                  np.stack([zero, zero, zero, one, alpha], -1)], 1)
    return np.stack([CD, CL], -1), A


def state_rows(params: RcamParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint-Euler rows of eq. 15 for consecutive samples: y (n-1, 2), H = h G (n-1, 2, 5), h (n-1,)."""
    h = np.diff(_column(s, "t_s"))
    V, gamma = _column(s, "tas_mps"), _column(s, "gamma_rad")
    Vm, gm = _midpoint(V), _midpoint(gamma)
    am, bm, pm = (_midpoint(_column(s, n)) for n in ("alpha_rad", "beta_rad", "phi_rad"))
    Tm, rho = _midpoint(_column(s, "thrust_N")), _density(_midpoint(_column(s, "altitude_m")))
    model = replace(vgamma_model(params), rho=rho)
    f0 = drift(model, Vm, gm, Tm, pm, bm)
    # exact thrust projection (see module docstring)
    f0 = f0 + np.stack([Tm * (np.cos(am) * np.cos(bm) - 1.0) / params.mass,
                        Tm * np.sin(am) * np.cos(pm) / (params.mass * Vm)])
    G = regressor(model, Vm, am, pm)                          # (2, 5, n-1)
    y = np.stack([np.diff(V), np.diff(gamma)], -1) - h[:, None] * f0.T
    return y, h[:, None, None] * np.moveaxis(G, -1, 0), h


def moment_rows(params: RcamParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C_m of eq. 14 between consecutive samples and eq. 10's regressors: (n-1, 1), (n-1, 1, 6)."""
    h = np.diff(_column(s, "t_s"))
    J = params.inertia
    Ixx, Iyy, Izz, Ixz = J[0, 0], J[1, 1], J[2, 2], -J[0, 2]
    q = _column(s, "q_radps")
    qdot = np.diff(q) / h
    pm, qm, rm, Vm, am, dem, ihm, Tm = (_midpoint(_column(s, n)) for n in (
        "p_radps", "q_radps", "r_radps", "tas_mps", "alpha_rad", "elevator_rad", "i_h_rad", "thrust_N"))
    qbar = 0.5 * _density(_midpoint(_column(s, "altitude_m"))) * Vm**2
    Cm = (qdot * Iyy + pm * rm * (Ixx - Izz) + (pm**2 - rm**2) * Ixz) / (qbar * params.S * params.chord)
    M = np.stack([np.ones_like(Vm), am, qm * params.chord / Vm, dem, ihm, Tm / (qbar * params.d_eng**2)], -1)
    return Cm[:, None], M[:, None, :]


def _stats(y: np.ndarray, H: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per-block sufficient statistics from block-summed rows y (B, d), H (B, d, P), scale (B,)."""
    w = 1.0 / scale
    HtH = np.einsum("b,bip,bjq->bijpq", w, H, H)
    Hty = np.einsum("b,bip,bj->bijp", w, H, y)
    yy = np.einsum("b,bi,bj->bij", w, y, y)
    return HtH, Hty, yy, np.log(scale)


@dataclass(frozen=True)
class BlockStats:
    """Sufficient statistics of consecutive blocks for the three processes (leading axis: block)."""
    t_end: np.ndarray
    n_samples: np.ndarray
    state: tuple
    accel: tuple
    moment: tuple


def block_stats(params: RcamParameters, s: np.ndarray, per_block: int) -> BlockStats:
    """Rows of all processes for samples s (n, len(SAMPLE_FIELDS)), summed over blocks of `per_block`
    consecutive pairs. s[0] is the sample before the first block (it starts the first pair).
    Blocks with a non-finite needed value or a non-increasing time are dropped."""
    n_pairs = s.shape[0] - 1
    nb = n_pairs // per_block
    if nb == 0:
        empty = np.zeros(0)
        return BlockStats(empty, empty.astype(int), (), (), ())
    s = s[: nb * per_block + 1]
    bad = ~np.isfinite(s[:, _NEEDED]).all(axis=1)
    bad_pair = bad[1:] | bad[:-1] | ~(np.diff(s[:, _F["t_s"]]) > 0.0)
    ok = ~bad_pair.reshape(nb, per_block).any(axis=1)

    def summed(a):
        return a.reshape(nb, per_block, *a.shape[1:]).sum(axis=1)[ok]

    with np.errstate(all="ignore"):      # non-finite rows only reach blocks that are dropped
        ys, Hs, h = state_rows(params, s)
        ya, A = accelerometer_rows(params, s[1:])
        ym, M = moment_rows(params, s)
    count = np.full(int(ok.sum()), float(per_block))
    t_end = s[per_block::per_block, _F["t_s"]][ok]
    return BlockStats(t_end=t_end, n_samples=count.astype(int),
                      state=_stats(summed(ys), summed(Hs), summed(h)),
                      accel=_stats(summed(ya), summed(A), count),
                      moment=_stats(summed(ym), summed(M), count))


def process_stats(parts: tuple) -> ProcessStats:
    """Sum per-block statistics (HtH, Hty, yy, log s) over their blocks."""
    HtH, Hty, yy, logs = parts
    return ProcessStats(HtH=HtH.sum(0), Hty=Hty.sum(0), yy=yy.sum(0), n=HtH.shape[0], sum_log_s=float(logs.sum()))


# ---------------------------------------------------------------------------------------------
# MAP by block-coordinate ascent, posterior covariance, evidence
# ---------------------------------------------------------------------------------------------

def _weighted(st: ProcessStats, S: np.ndarray, free: np.ndarray):
    HtH = np.einsum("ij,ijpq->pq", S, st.HtH)[np.ix_(free, free)]
    Hty = np.einsum("ij,ijp->p", S, st.Hty)[free]
    return HtH, Hty


def _residual_scatter(st: ProcessStats, theta: np.ndarray) -> np.ndarray:
    """R = sum_k r_k r_k^T / s_k with r = y - H theta, from the sufficient statistics."""
    cross = np.einsum("p,ijp->ij", theta, st.Hty)
    R = st.yy - cross - cross.T + np.einsum("p,ijpq,q->ij", theta, st.HtH, theta)
    return 0.5 * (R + R.T)


def _precision_mode(st: ProcessStats, R: np.ndarray, w0_inv: float, diagonal: bool) -> np.ndarray:
    """Exact maximiser over the precision: the Wishart mode (nu0 = d + 1) (nu0 + N - d - 1)(W0^-1 + R)^-1,
    or for a diagonal precision the Gamma modes N / (w0_inv + R_ii)."""
    if diagonal:
        return np.diag(st.n / (w0_inv + np.diag(R)))
    return st.n * np.linalg.inv(w0_inv * np.eye(st.d) + R)


def map_estimate(processes: list[ProcessStats], mean0: np.ndarray, Lambda0: np.ndarray,
                 free: np.ndarray | None = None, w0_inv: float = 1e-12, diagonal=None,
                 max_iter: int = 200, tol: float = 1e-10) -> MapSolution:
    """Maximise p(theta, S_1..S_P | data) (eq. 18) by exact block updates (literature 1.3).

    Coefficients outside `free` are held at zero (model-structure selection). `diagonal[k]` restricts
    process k's precision to a diagonal matrix (independent Gamma priors, literature 1.3)."""
    P = mean0.size
    free = np.ones(P, bool) if free is None else np.asarray(free, bool)
    m0, L0 = mean0[free], Lambda0[np.ix_(free, free)]
    # initial precisions: each output normalised by its own scatter (a first ordinary least squares)
    S = [np.diag(1.0 / np.maximum(np.diag(st.yy) / max(st.n, 1), 1e-300)) for st in processes]
    theta = np.zeros(P)
    converged, it = False, 0
    for it in range(1, max_iter + 1):
        Lam, eta = L0.copy(), L0 @ m0
        for st, Sk in zip(processes, S):
            a, b = _weighted(st, Sk, free)
            Lam += a
            eta += b
        new = np.zeros(P)
        new[free] = np.linalg.solve(Lam, eta)
        S = [_precision_mode(st, _residual_scatter(st, new), w0_inv, diag)
             for st, diag in zip(processes, diagonal or [False] * len(processes))]
        step = np.max(np.abs(new - theta) / (np.abs(new) + 1e-12))
        theta = new
        if step < tol:
            converged = True
            break
    theta, cov, log_ev = gaussian_posterior(processes, S, mean0, Lambda0, free)
    return MapSolution(theta=theta, cov=cov, precisions=S, log_evidence=log_ev,
                       iterations=it, converged=converged)


def gaussian_posterior(processes: list[ProcessStats], S: list[np.ndarray], mean0: np.ndarray,
                       Lambda0: np.ndarray, free: np.ndarray | None = None):
    """Posterior mean, covariance Lambda^-1 and log evidence log p(data | S, model) of the
    coefficients at fixed noise precisions (literature 1.3, completing the square)."""
    P = mean0.size
    free = np.ones(P, bool) if free is None else np.asarray(free, bool)
    m0, L0 = mean0[free], Lambda0[np.ix_(free, free)]
    Lam, eta = L0.copy(), L0 @ m0
    quad, logdet_noise, n_out = 0.0, 0.0, 0
    for st, Sk in zip(processes, S):
        a, b = _weighted(st, Sk, free)
        Lam += a
        eta += b
        quad += float(np.einsum("ij,ij->", Sk, st.yy))
        logdet_noise += st.n * np.linalg.slogdet(Sk)[1] - st.d * st.sum_log_s
        n_out += st.n * st.d
    cov_free = np.linalg.inv(Lam)
    theta = np.zeros(P)
    theta[free] = cov_free @ eta
    cov = np.zeros((P, P))
    cov[np.ix_(free, free)] = cov_free
    log_ev = (-0.5 * n_out * math.log(2 * math.pi) + 0.5 * logdet_noise
              + 0.5 * np.linalg.slogdet(L0)[1] - 0.5 * np.linalg.slogdet(Lam)[1]
              - 0.5 * (quad + m0 @ L0 @ m0 - eta @ cov_free @ eta))
    return theta, cov, float(log_ev)


def log_posterior(processes: list[ProcessStats], theta: np.ndarray, S: list[np.ndarray],
                  mean0: np.ndarray, Lambda0: np.ndarray, w0_inv: float = 1e-12) -> float:
    """The log of eq. 17 up to a constant (literature 1.3): the objective the block updates ascend.
    Wishart priors with nu0 = d + 1, so the log|S| factor carries N / 2."""
    r = theta - mean0
    out = -0.5 * r @ Lambda0 @ r
    for st, Sk in zip(processes, S):
        R = _residual_scatter(st, theta)
        out += (-0.5 * np.einsum("ij,ij->", Sk, R) + 0.5 * st.n * np.linalg.slogdet(Sk)[1]
                - 0.5 * w0_inv * np.trace(Sk))
    return float(out)


# ---------------------------------------------------------------------------------------------
# batch and on-line front ends
# ---------------------------------------------------------------------------------------------

class OnlineIdentifier:
    """Sliding-window identification of c and m from a stream of sensor samples."""

    def __init__(self, params: RcamParameters, window_s: float = 30.0, block_s: float = 0.05,
                 prior: IdentificationPrior = IdentificationPrior(), min_window_s: float = 5.0,
                 c_free=None, rate_hz: float = 100.0, accel_precision: str = "diagonal"):
        if accel_precision not in ("diagonal", "full"):
            raise ValueError(f"accel_precision = {accel_precision!r} (allowed: 'diagonal', 'full')")
        self.accel_diagonal = accel_precision == "diagonal"
        if not 1.0 <= window_s <= 86400.0:
            raise ValueError(f"window_s = {window_s:g} is outside the allowed range [1, 86400] s")
        if not 0.0 < block_s <= min(window_s, 5.0):
            raise ValueError(f"block_s = {block_s:g} must lie in (0, min(window_s, 5)] s")
        self.params, self.window_s, self.prior = params, window_s, prior
        self.min_window_s = min_window_s
        self.per_block = max(1, int(round(block_s * rate_hz)))
        self.c_free = None if c_free is None else np.asarray(c_free, bool)
        self._c0, self._Lc = prior.gaussian(params.c)
        self._m0, self._Lm = prior.gaussian(params.m)
        self.reset()

    def add(self, sample: SensorSample | np.ndarray) -> None:
        """Queue one sample; complete blocks are turned into statistics in batches of ~0.5 s
        (vectorised) and at every update()."""
        row = sample.as_array() if isinstance(sample, SensorSample) else np.asarray(sample, dtype=float)
        self._pending.append(row)
        if len(self._pending) > 10 * self.per_block:
            self._flush()

    def add_many(self, samples: np.ndarray) -> None:
        """Add samples (n, len(SAMPLE_FIELDS)) in one vectorised pass (same blocks as repeated add)."""
        self._pending.extend(np.asarray(samples, dtype=float).reshape(-1, len(SAMPLE_FIELDS)))
        self._flush()

    def _flush(self) -> None:
        nb = (len(self._pending) - 1) // self.per_block
        if nb <= 0:
            return
        rows = np.array(self._pending[: nb * self.per_block + 1])
        self._push(block_stats(self.params, rows, self.per_block))
        self._pending = self._pending[nb * self.per_block:]

    def _push(self, b: BlockStats) -> None:
        """Append blocks and drop those older than the window, keeping running sums of the sufficient
        statistics (re-summed from scratch every 1000 blocks so rounding cannot accumulate)."""
        for k in range(b.t_end.size):
            block = (b.t_end[k], b.n_samples[k], tuple(x[k] for x in b.state),
                     tuple(x[k] for x in b.accel), tuple(x[k] for x in b.moment))
            self._blocks.append(block)
            self._accumulate(block, +1.0)
            self._pushes += 1
        if b.t_end.size:
            self._t_last = float(b.t_end[-1])
        while self._blocks and self._blocks[0][0] <= self._t_last - self.window_s + 1e-9:
            self._accumulate(self._blocks.popleft(), -1.0)
        if self._pushes >= 1000:
            self._resum()

    def _accumulate(self, block, sign: float) -> None:
        if self._sums is None:
            self._sums = [[np.zeros_like(a) for a in block[j]] for j in (2, 3, 4)]
            self._n = 0
        for acc, parts in zip(self._sums, block[2:]):
            for a, x in zip(acc, parts):
                a += sign * x
        self._n += int(sign)

    def _resum(self) -> None:
        self._sums, self._pushes = None, 0
        for block in self._blocks:
            self._accumulate(block, +1.0)

    def reset(self) -> None:
        self._pending, self._blocks, self._t_last = [], deque(), -math.inf
        self._sums, self._n, self._pushes = None, 0, 0

    def update(self) -> IdentificationResult:
        """MAP, covariance and evidence over the current window."""
        self._flush()
        if len(self._blocks) < 3:
            raise ValueError(f"too few samples for identification: {len(self._blocks)} blocks of "
                             f"{self.per_block} samples in the window (need at least 3)")
        blocks = self._blocks
        state, accel, moment = (ProcessStats(HtH=a[0], Hty=a[1], yy=a[2], n=self._n, sum_log_s=float(a[3]))
                                for a in self._sums)
        w0 = self.prior.w0_inv
        force = map_estimate([state, accel], self._c0, self._Lc, free=self.c_free, w0_inv=w0,
                             diagonal=[False, self.accel_diagonal])
        mom = map_estimate([moment], self._m0, self._Lm, w0_inv=w0)
        span = blocks[-1][0] - blocks[0][0] + (blocks[1][0] - blocks[0][0])
        return IdentificationResult(
            c=force.theta, c_cov=force.cov, m=mom.theta, m_cov=mom.cov,
            log_evidence=force.log_evidence, m_log_evidence=mom.log_evidence,
            n_samples=int(sum(b[1] for b in blocks)),
            converged=force.converged and mom.converged and span >= self.min_window_s,
            S=force.precisions[0], S_a=force.precisions[1], S_m=float(mom.precisions[0][0, 0]),
            window_s=float(span))


def truth_fit(alpha: np.ndarray, CL: np.ndarray, CD: np.ndarray) -> np.ndarray:
    """The effective coefficients: the noise-free least-squares fit of the reduced model (eq. 6-7)
    to the truth's own CL, CD at its own alpha (what identification converges to without noise)."""
    alpha = np.asarray(alpha, dtype=float)
    one = np.ones_like(alpha)
    cd = np.linalg.lstsq(np.stack([one, alpha, alpha**2], 1), CD, rcond=None)[0]
    cl = np.linalg.lstsq(np.stack([one, alpha], 1), CL, rcond=None)[0]
    return np.concatenate([cd, cl])


def identify_samples(params: RcamParameters, samples: np.ndarray, block_s: float = 0.05,
                     prior: IdentificationPrior = IdentificationPrior(), c_free=None,
                     accel_precision: str = "diagonal") -> IdentificationResult:
    """Identification over all of `samples` (n, len(SAMPLE_FIELDS)), e.g. a whole sensor log."""
    samples = np.asarray(samples, dtype=float)
    t = samples[:, _F["t_s"]]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    if not dt > 0.0:
        raise ValueError("sample times must increase")
    ident = OnlineIdentifier(params, window_s=max(1.0, t[-1] - t[0] + 10.0 * dt), block_s=block_s,
                             prior=prior, min_window_s=0.0, c_free=c_free, rate_hz=1.0 / dt,
                             accel_precision=accel_precision)
    ident.add_many(samples)
    return ident.update()
