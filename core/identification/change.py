"""Detection of an abrupt change of the aerodynamics or the moments, by Bayesian model comparison on
the sufficient statistics the identification window keeps (literature 1.3).

Two hypotheses over the blocks of the current window, at the noise precisions of its MAP (eq. 18):

* M1, one aircraft: one coefficient vector over the whole window,
* M2(tau), a change at tau: one vector before tau, an independent one after, both with the prior of
  the identification (IdentificationPrior).

The data enter the model evidence (literature 1.3, completing the square) through
T(X) = -1/2 log|Lambda_X| + 1/2 eta_X^T Lambda_X^-1 eta_X with Lambda_X = Lambda_0 + sum H^T S H and
eta_X = Lambda_0 mu_0 + sum H^T S y over the blocks X; the noise terms (y^T S y, log|S|) are sums over
blocks and cancel between M1 and M2, so the log Bayes factor of a change at tau is

    log B(tau) = T(before) + T(after) - T(window) - T(no data).

It is a closed form of running sums (the "after" sums are suffix sums over the last blocks, the
"before" ones the window's sum minus them), evaluated for every candidate tau in the last
`search_s` seconds at once. With a uniform prior over the K candidates, "a change at one of them"
has the marginal Bayes factor mean_tau B(tau) (the multiple-testing penalty log K is built in) and
p(tau | change) = B(tau) / sum B. A change is declared when the marginal log B exceeds
`log_bf_threshold`; B carries its own Occam factor (a second model costs about 1/2 log N per
well-determined coefficient), so the threshold is on top of it: Jeffreys' "decisive" is
log B > log 100 = 4.6; the default 15 also absorbs the reduced model's structural residual (the
tail term, core.identification): on nominal flight the marginal log B reached 9.8 at most (10
noise seeds of 200 s, 33 minutes), where the trajectory holds alpha near its peak for 5 s
(t = 40 s) and the short "after" set sees the residual of one elevator/pitch-rate state only.

Not every detection is an airframe change: the reduced model's effective coefficients are the
projection of the truth's tail term (CL_t of the elevator and pitch rate) on [1, alpha], so when
the trim moves a lot (after icing the elevator goes from -11 to -15 deg over 15 s) they change too,
and the detector says so; the identification then follows them, which is what the envelope needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ChangeDetection:
    """Settings of the change test (per process model: force = state + accelerometer, moment)."""

    log_bf_threshold: float = 15.0  # declare a change when the marginal log B exceeds this
    # while adapting (a change was detected and the estimate has not settled) and the window is still
    # shorter than MIN_WINDOW_S (core.identification.online) the candidates span the whole window and
    # the bar is "a change as likely as none": a change just found is often still under way (icing
    # builds up over 10 s), and keeping data from before it biases the estimate. At -6 the window kept
    # restarting on the trim's drift for 15 s after an icing ramp had ended (each restart a wider
    # posterior and a 5-10 kt jump of the robust limits); once the window spans MIN_WINDOW_S the usual
    # bars apply
    adapting_log_bf_threshold: float = 0.0
    # after an alarm of the sequential test (core.identification.monitor) the data already disagree
    # with the estimate, so a change needs less evidence of its own: Jeffreys' "decisive" log 100
    screened_log_bf_threshold: float = 4.6
    start_quantile: float = 0.9  # the window restarts at this quantile of p(tau | change)
    search_s: float = 2.0  # candidate change times lie within the last search_s seconds
    min_after_s: float = 0.25  # at least this much data after a candidate tau
    min_before_s: float = 0.1  # and this much before it, inside the window

    def __post_init__(self):
        if not 0.0 < self.min_after_s < self.search_s:
            raise ValueError(f"min_after_s = {self.min_after_s:g} must lie in (0, search_s = {self.search_s:g}) s")
        if not 0.0 < self.start_quantile < 1.0:
            raise ValueError(f"start_quantile = {self.start_quantile:g} must lie in (0, 1)")
        if self.min_before_s <= 0.0:
            raise ValueError(f"min_before_s = {self.min_before_s:g} must be positive")


@dataclass(frozen=True)
class ChangePoint:
    t_s: float  # end time of the last block before the change
    log_bayes_factor: float  # marginal log B of the change (of the model with the larger one)
    model: str  # "force" or "moment"


def _evidence_terms(
    HtH: list[np.ndarray],
    Hty: list[np.ndarray],
    precisions: list[np.ndarray],
    Lambda0: np.ndarray,
    eta0: np.ndarray,
    free: np.ndarray,
) -> np.ndarray:
    """T(X) for a batch of block sets X: HtH[p] (K, d, d, P, P), Hty[p] (K, d, d, P) of process p."""
    Lam = np.broadcast_to(Lambda0, (HtH[0].shape[0],) + Lambda0.shape).copy()
    eta = np.broadcast_to(eta0, (HtH[0].shape[0],) + eta0.shape).copy()
    for A, b, S in zip(HtH, Hty, precisions):
        Lam += np.einsum("ij,kijpq->kpq", S, A)[:, free][:, :, free]
        eta += np.einsum("ij,kijp->kp", S, b)[:, free]
    logdet = np.linalg.slogdet(Lam)[1]
    return -0.5 * logdet + 0.5 * np.einsum("kp,kp->k", eta, np.linalg.solve(Lam, eta[..., None])[..., 0])


def split_log_bayes_factors(
    window: list[tuple[np.ndarray, np.ndarray]],
    after: list[tuple[np.ndarray, np.ndarray]],
    precisions: list[np.ndarray],
    mean0: np.ndarray,
    Lambda0: np.ndarray,
    free: np.ndarray | None = None,
) -> np.ndarray:
    """log B(tau) of "a change at tau" against "one model" for K candidates at once.

    window[p] = (HtH, Hty) of process p summed over the window, after[p] = (HtH (K, ...), Hty (K, ...))
    summed over the blocks after each candidate; precisions[p] the noise precision of process p."""
    P = mean0.size
    free = np.ones(P, bool) if free is None else np.asarray(free, bool)
    L0 = Lambda0[np.ix_(free, free)]
    eta0 = L0 @ mean0[free]
    whole = [(w[0][None], w[1][None]) for w in window]
    before = [(w[0][None] - a[0], w[1][None] - a[1]) for w, a in zip(window, after)]

    def terms(parts):
        return _evidence_terms([x[0] for x in parts], [x[1] for x in parts], precisions, L0, eta0, free)

    empty = -0.5 * np.linalg.slogdet(L0)[1] + 0.5 * eta0 @ mean0[free]
    return terms(before) + terms(after) - terms(whole) - empty


def locate_change(log_b: np.ndarray, quantile: float) -> tuple[float, int]:
    """(log B of "a change at one of the candidates", index of the candidate at `quantile` of the
    posterior over tau). With a uniform prior over the K candidates the marginal Bayes factor is
    mean(B(tau)) and p(tau | change) is B(tau) / sum B. The upper quantile rather than the mode is
    where the window restarts: a step gives a sharp posterior (both agree), the end of a ramp a wide
    one, and the quantile drops the ramp's last data, which would bias the new estimate."""
    top = float(np.max(log_b))
    w = np.exp(log_b - top)
    marginal = top + float(np.log(w.mean()))
    cdf = np.cumsum(w) / w.sum()
    return marginal, min(int(np.searchsorted(cdf, quantile)), log_b.size - 1)
