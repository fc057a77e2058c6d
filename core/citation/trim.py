"""Trim sets of the damaged Citation II (seed 001 Sec. V.A and VI.A).

Longitudinal (eq. 18-21, Table 2): on the (alpha, theta) grid at fixed V and q = 0, the cost of
eq. 19 is minimised over the controls. Every state derivative of eq. 18 is affine in (T, flap,
elevator), so eq. 19 is a bounded linear least-squares problem per grid point, solved exactly and
for the whole grid at once (core/citation/box_lsq.py) instead of the paper's fminsearch per point.
* nominal / partial loss (W_V > 0): T solves Vdot = 0 (clipped to its bounds), (flap, elevator)
  minimise W_alpha alphadot^2 + W_q qdot^2; trimmed where eq. 20 holds (1e-4).
* pseudo-trim (100 % loss, W_V = 0): Vdot is not in the cost, so T joins the minimisation with the
  flap (there is no elevator); accepted with the relaxed tolerances of eq. 21.
Lateral (eq. 25-27, Table 5): on the beta grid at p = r = phi = 0 and the trimmed alpha, theta, T
solves Vdot = 0 and (aileron, rudder) minimise W (betadot^2 + pdot^2 + rdot^2); accepted by eq. 27.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.citation.box_lsq import box_least_squares
from core.citation.dynamics import (
    clipped_thrust,
    lateral_rates,
    lateral_thrust_for_constant_speed,
    longitudinal_rates,
    thrust_for_constant_speed,
)
from core.citation.model import CitationModel


def trim_grid(lo: float, hi: float, resolution: float) -> np.ndarray:
    """lo, lo + res, ... up to hi (Table 2 / 5 grids are given by range and resolution)."""
    return lo + resolution * np.arange(int(np.floor((hi - lo) / resolution + 1e-9)) + 1)


def _affine(fun, n_controls: int, shape):
    """Columns of an affine map u -> fun(u) (stacked residuals (k, *shape)): returns r0 (N, k), G (N, k, n)."""
    zero = [np.zeros(shape)] * n_controls
    r0 = fun(*zero)
    cols = []
    for j in range(n_controls):
        u = list(zero)
        u[j] = np.ones(shape)
        cols.append(fun(*u) - r0)
    k = r0.shape[0]
    return r0.reshape(k, -1).T, np.stack([c.reshape(k, -1).T for c in cols], axis=-1)


@dataclass(frozen=True)
class LongitudinalTrim:
    alpha: np.ndarray  # (na,) rad
    theta: np.ndarray  # (nt,) rad
    trimmed: np.ndarray  # (nt, na) bool; rows theta, columns alpha
    thrust: np.ndarray  # (nt, na) N
    flap: np.ndarray  # rad
    elevator: np.ndarray  # rad
    Vdot: np.ndarray  # m/s^2 at the minimising controls
    alphadot: np.ndarray
    qdot: np.ndarray
    pseudo: bool  # eq. 21 tolerances and W_V = 0

    @property
    def count(self) -> int:
        return int(self.trimmed.sum())

    def representative(self) -> tuple[float, float] | None:
        """The trimmed grid point nearest (in grid steps) to the centroid of the trimmed set: how we
        pick one (alpha, theta) pair per flight condition, as Table 4 does."""
        if not self.trimmed.any():
            return None
        it, ia = np.nonzero(self.trimmed)
        ca, ct = ia.mean(), it.mean()
        k = np.argmin((ia - ca) ** 2 + (it - ct) ** 2)
        return float(self.alpha[ia[k]]), float(self.theta[it[k]])

    def centroid(self) -> tuple[float, float] | None:
        if not self.trimmed.any():
            return None
        A, T = np.meshgrid(self.alpha, self.theta)
        return float(A[self.trimmed].mean()), float(T[self.trimmed].mean())


def longitudinal_trim_envelope(
    model: CitationModel, alpha=None, theta=None, pseudo: bool | None = None, paired: bool = False
) -> LongitudinalTrim:
    """Trim envelope on the (alpha, theta) grid (default: Table 2 ranges and resolutions). `pseudo`
    defaults to True for the 100 % loss aircraft (eq. 21), False otherwise (eq. 20). `paired`: the
    points (alpha[i], theta[i]) only, as one row (trimmed of shape (1, n)), not the grid."""
    b, s = model.params.bounds, model.params.trim
    alpha = trim_grid(b.alpha_min, b.alpha_max, s.alpha_res) if alpha is None else np.asarray(alpha, dtype=float)
    theta = trim_grid(b.theta_min, b.theta_max, s.theta_res) if theta is None else np.asarray(theta, dtype=float)
    pseudo = model.mass.total_loss if pseudo is None else pseudo
    A, TH = (alpha[None, :], theta[None, :]) if paired else np.meshgrid(alpha, theta)
    shape = A.shape
    w_a, w_q = np.sqrt(s.W_alpha), np.sqrt(s.W_q)
    zero = np.zeros(shape)

    if pseudo:  # W_V = 0: thrust is a free variable of the minimisation

        def residuals(T, flap, elevator):
            _, ad, qd, _ = longitudinal_rates(model, A, TH, zero, T, flap, elevator)
            return np.stack([w_a * ad, w_q * qd])

        r0, G = _affine(residuals, 3, shape)
        lo = [b.thrust_min, b.flap_min, b.elevator_min]
        hi = [b.thrust_max, b.flap_max, b.elevator_max]
        u, _ = box_least_squares(G, -r0, lo, hi)
        T, flap, elev = (u[:, j].reshape(shape) for j in range(3))
        tol = (s.pseudo_tol_Vdot, s.pseudo_tol_alphadot, s.pseudo_tol_qdot, s.pseudo_tol_thetadot)
    else:  # thrust holds V (eq. 18 first row), flap and elevator minimise eq. 19
        T = clipped_thrust(model, thrust_for_constant_speed(model, A, TH))

        def residuals(flap, elevator):
            _, ad, qd, _ = longitudinal_rates(model, A, TH, zero, T, flap, elevator)
            return np.stack([w_a * ad, w_q * qd])

        r0, G = _affine(residuals, 2, shape)
        u, _ = box_least_squares(G, -r0, [b.flap_min, b.elevator_min], [b.flap_max, b.elevator_max])
        flap, elev = (u[:, j].reshape(shape) for j in range(2))
        tol = (s.tol_Vdot, s.tol_alphadot, s.tol_qdot, s.tol_thetadot)

    Vd, ad, qd, td = longitudinal_rates(model, A, TH, zero, T, flap, elev)
    trimmed = (np.abs(Vd) <= tol[0]) & (np.abs(ad) <= tol[1]) & (np.abs(qd) <= tol[2]) & (np.abs(td) <= tol[3])
    return LongitudinalTrim(
        alpha=alpha,
        theta=theta,
        trimmed=trimmed,
        thrust=T,
        flap=flap,
        elevator=elev,
        Vdot=Vd,
        alphadot=ad,
        qdot=qd,
        pseudo=bool(pseudo),
    )


@dataclass(frozen=True)
class LateralTrim:
    alpha: float
    theta: float
    beta: np.ndarray  # (nb,) rad
    trimmed: np.ndarray  # (nb,) bool
    thrust: np.ndarray
    aileron: np.ndarray
    rudder: np.ndarray
    Vdot: np.ndarray
    betadot: np.ndarray
    pdot: np.ndarray
    rdot: np.ndarray

    @property
    def count(self) -> int:
        return int(self.trimmed.sum())

    def beta_range(self) -> tuple[float, float] | None:
        if not self.trimmed.any():
            return None
        return float(self.beta[self.trimmed].min()), float(self.beta[self.trimmed].max())


def lateral_trim_set(model: CitationModel, alpha: float, theta: float, beta=None) -> LateralTrim:
    """Sideslip trim set at p = r = phi = 0 and the given (trimmed) alpha, theta (default grid: Table 5)."""
    b, s = model.params.bounds, model.params.trim
    beta = trim_grid(b.beta_min, b.beta_max, s.beta_res) if beta is None else np.asarray(beta, dtype=float)
    zero = np.zeros_like(beta)
    a, th = zero + alpha, zero + theta
    T = clipped_thrust(model, lateral_thrust_for_constant_speed(model, a, th, beta))
    w = np.sqrt(s.W_lateral)

    def residuals(aileron, rudder):
        _, bd, pd, rd, _ = lateral_rates(model, a, th, beta, zero, zero, zero, T, aileron, rudder)
        return np.stack([w * bd, w * pd, w * rd])

    r0, G = _affine(residuals, 2, beta.shape)
    u, _ = box_least_squares(G, -r0, [b.aileron_min, b.rudder_min], [b.aileron_max, b.rudder_max])
    da, dr = u[:, 0], u[:, 1]
    Vd, bd, pd, rd, phid = lateral_rates(model, a, th, beta, zero, zero, zero, T, da, dr)
    trimmed = (
        (np.abs(Vd) <= s.lat_tol_Vdot)
        & (np.abs(bd) <= s.lat_tol_betadot)
        & (np.abs(pd) <= s.lat_tol_pdot)
        & (np.abs(rd) <= s.lat_tol_rdot)
        & (np.abs(phid) <= s.lat_tol_phidot)
    )
    return LateralTrim(
        alpha=float(alpha),
        theta=float(theta),
        beta=beta,
        trimmed=trimmed,
        thrust=T,
        aileron=da,
        rudder=dr,
        Vdot=Vd,
        betadot=bd,
        pdot=pd,
        rdot=rd,
    )
