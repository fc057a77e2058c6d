"""MAP of eq. 18 by block-coordinate ascent, the Gaussian posterior and the log model evidence
(literature 1.3), over the sufficient statistics of core.identification.processes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.identification.processes import ProcessStats
from core.rcam.parameters import IDENTIFIED_LIFT_INDICES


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
class MapSolution:
    theta: np.ndarray
    cov: np.ndarray
    precisions: list[np.ndarray]
    log_evidence: float
    iterations: int
    converged: bool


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


def map_estimate(
    processes: list[ProcessStats],
    mean0: np.ndarray,
    Lambda0: np.ndarray,
    free: np.ndarray | None = None,
    w0_inv: float = 1e-12,
    diagonal=None,
    max_iter: int = 200,
    tol: float = 1e-10,
) -> MapSolution:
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
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported after the loop)
        Lam, eta = L0.copy(), L0 @ m0
        for st, Sk in zip(processes, S):
            a, b = _weighted(st, Sk, free)
            Lam += a
            eta += b
        new = np.zeros(P)
        new[free] = np.linalg.solve(Lam, eta)
        S = [
            _precision_mode(st, _residual_scatter(st, new), w0_inv, diag)
            for st, diag in zip(processes, diagonal or [False] * len(processes))
        ]
        step = np.max(np.abs(new - theta) / (np.abs(new) + 1e-12))
        theta = new
        if step < tol:
            converged = True
            break
    theta, cov, log_ev = gaussian_posterior(processes, S, mean0, Lambda0, free)
    return MapSolution(theta=theta, cov=cov, precisions=S, log_evidence=log_ev, iterations=it, converged=converged)


def gaussian_posterior(
    processes: list[ProcessStats],
    S: list[np.ndarray],
    mean0: np.ndarray,
    Lambda0: np.ndarray,
    free: np.ndarray | None = None,
):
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
    log_ev = (
        -0.5 * n_out * math.log(2 * math.pi)
        + 0.5 * logdet_noise
        + 0.5 * np.linalg.slogdet(L0)[1]
        - 0.5 * np.linalg.slogdet(Lam)[1]
        - 0.5 * (quad + m0 @ L0 @ m0 - eta @ cov_free @ eta)
    )
    return theta, cov, float(log_ev)


def log_posterior(
    processes: list[ProcessStats],
    theta: np.ndarray,
    S: list[np.ndarray],
    mean0: np.ndarray,
    Lambda0: np.ndarray,
    w0_inv: float = 1e-12,
) -> float:
    """The log of eq. 17 up to a constant (literature 1.3): the objective the block updates ascend.
    Wishart priors with nu0 = d + 1, so the log|S| factor carries N / 2."""
    r = theta - mean0
    out = -0.5 * r @ Lambda0 @ r
    for st, Sk in zip(processes, S):
        R = _residual_scatter(st, theta)
        out += -0.5 * np.einsum("ij,ij->", Sk, R) + 0.5 * st.n * np.linalg.slogdet(Sk)[1] - 0.5 * w0_inv * np.trace(Sk)
    return float(out)


def structure_disagreements(
    processes: list[ProcessStats],
    S: list[np.ndarray],
    theta: np.ndarray,
    cov: np.ndarray,
    mean0: np.ndarray,
    Lambda0: np.ndarray,
    free: np.ndarray | None = None,
) -> list[np.ndarray]:
    """The processes' disagreement (model-structure error): per process k, d_k d_k^T - (C_k - C) over
    the free coefficients.

    The processes see the same coefficients through different physics (eq. 11-13 the forces
    directly, eq. 15 through the V-gamma dynamics). If the reduced model were the truth, the
    estimate theta_k from process k alone would differ from the joint theta only by noise,
    d_k = theta - theta_k ~ N(0, C_k - C) (C_k its covariance, C the joint one: the joint estimate is
    the efficient one), so each is zero in expectation; an unmodelled term (the RCAM's tail and
    pitch-rate lift, another aircraft's non-polynomial polar or elevator lift) makes them converge
    to different coefficients, and Lambda^-1 alone then shrinks around a point none of them
    supports. `widened_covariance` adds their positive parts to the posterior covariance: unchanged
    while the processes agree within their noise, and otherwise wide enough to hold each
    single-process estimate."""
    free = np.ones(theta.size, bool) if free is None else np.asarray(free, bool)
    C = cov[np.ix_(free, free)]
    out = []
    for st, Sk in zip(processes, S):
        theta_k, cov_k, _ = gaussian_posterior([st], [Sk], mean0, Lambda0, free)
        d = (theta - theta_k)[free]
        out.append(np.outer(d, d) - (cov_k[np.ix_(free, free)] - C))
    return out


def widened_covariance(cov: np.ndarray, disagreements: list[np.ndarray], free: np.ndarray | None = None) -> np.ndarray:
    """cov + sum_k [disagreement_k]_+ (positive eigen-part) on the free coefficients."""
    free = np.ones(cov.shape[0], bool) if free is None else np.asarray(free, bool)
    widened = cov[np.ix_(free, free)].copy()
    for M in disagreements:
        w, V = np.linalg.eigh(0.5 * (M + M.T))
        widened += (V * np.maximum(w, 0.0)) @ V.T
    out = cov.copy()
    out[np.ix_(free, free)] = widened
    return out


@dataclass(frozen=True)
class CarriedGroup:
    """Coefficients of theta carried together across a change, and the sigma multiplier of their step."""

    indices: tuple[int, ...]
    inflation: float

    def __post_init__(self):
        if self.inflation < 1.0 or not self.indices:
            raise ValueError(f"inflation = {self.inflation:g} must be >= 1 and indices {self.indices} non-empty")


@dataclass(frozen=True)
class CarriedPrior:
    """The prior of a window restarted at a confirmed change (core.identification.change): for each
    group of coefficients in `groups`, the posterior before the change after one random-walk step
    (Bayesian forgetting), instead of the broad aircraft prior. The step's covariance is
    inflation^2 C_g (any coefficient may have moved by a few of its sigmas) plus scale_sigma^2 g g^T
    (the group scaled by one factor: an airframe change as seed 000 Sec. 4.1 models it, every drag
    and every lift coefficient scaled).

    Both polars are carried, the lift with the tail's terms (icing scales the tail's lift too). The
    drag polar (CD0, CDa, CDa2): its level is set by the new data within a second, its shape (CDa, CDa2) only by alpha excursions (the excitation's period is 30 s), so a
    restart from the aircraft prior, or a loosely carried one, leaves the high-speed limit 3-7 kt too
    conservative for seconds (bench/impairment.py). The lift polar (CL0, CLa): after a step the new
    data fix both within a second, but after a ramp the aircraft flies nearly one alpha, the data fix
    CL there and not the split between CL0 and CLa; from the aircraft prior that split wandered by
    20 % of CLa (the low-speed limit 5-9 kt off for 15 s after an icing ramp); carried, the scale
    direction takes the change and the split starts from the old aircraft's."""

    groups: tuple[CarriedGroup, ...] = (
        # drag x 3: x 10 left the robust high-speed limit 3-4 kt below its settled value for 5 s
        # after an icing step (its drag sigma 0.012 against 0.005, bench/impairment.py)
        CarriedGroup((0, 1, 2), 5.0),
        # lift x 10: at x 3 and x 5 the split stayed closer to the old one than the new aircraft's
        # own fit over the short window after a ramp (2 sigma reached 3.5-4.0 s after its end,
        # tests/core/test_ident_change.py; 0.5-1.5 s at x 10)
        CarriedGroup(IDENTIFIED_LIFT_INDICES, 10.0),
    )
    scale_sigma: float = 0.3

    def __post_init__(self):
        if self.scale_sigma < 0.0:
            raise ValueError(f"scale_sigma = {self.scale_sigma:g} must be >= 0")

    def step(self, theta: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean, precision) of the carried prior from the posterior (theta, cov): zero precision
        outside the groups (nothing carried there)."""
        theta = np.asarray(theta, dtype=float)
        precision = np.zeros((theta.size, theta.size))
        for group in self.groups:
            g = list(group.indices)
            step = group.inflation**2 * np.asarray(cov, dtype=float)[np.ix_(g, g)]
            precision[np.ix_(g, g)] = np.linalg.inv(step + self.scale_sigma**2 * np.outer(theta[g], theta[g]))
        return theta.copy(), precision


def with_carried_prior(
    theta: np.ndarray,
    cov: np.ndarray,
    mean0: np.ndarray,
    Lambda0: np.ndarray,
    carried: tuple[np.ndarray, np.ndarray],
    free: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Add the carried prior (mean m, precision P: CarriedPrior.step) to a Gaussian posterior
    (theta, cov) under the aircraft prior (mean0, Lambda0). The data's information is what the
    posterior holds beyond its prior, J = cov^-1 - Lambda0, h = cov^-1 theta - Lambda0 mean0 (with cov
    the structure-widened covariance, so the widening lowers the data's information only, never the
    carried prior's), clipped to its positive part (a widening larger than the aircraft prior leaves a
    direction without data information, not a negative one). The result is
    (J + P + Lambda0)^-1 (h + P m + Lambda0 mean0): the aircraft prior still holds for the changed
    aircraft, and the result is never broader than under it alone."""
    n = theta.size
    free = np.ones(n, bool) if free is None else np.asarray(free, bool)
    ix = np.ix_(free, free)
    info = np.linalg.inv(cov[ix])
    w, V = np.linalg.eigh(0.5 * (info - Lambda0[ix] + (info - Lambda0[ix]).T))
    J = (V * np.maximum(w, 0.0)) @ V.T
    h = info @ theta[free] - Lambda0[ix] @ mean0[free]
    Jh = J @ np.linalg.lstsq(J, h, rcond=None)[0]  # h on J's support: a clipped direction takes its part
    P = carried[1][ix]
    cov_free = np.linalg.inv(J + P + Lambda0[ix])
    out_theta, out_cov = np.zeros(n), np.zeros((n, n))
    out_theta[free] = cov_free @ (Jh + P @ carried[0][free] + Lambda0[ix] @ mean0[free])
    out_cov[ix] = cov_free
    return out_theta, out_cov
