"""The Citation's tail-loss level estimated from flight data (beyond seed 001, which takes the damage
as known): a Bayesian regression of the yaw-moment equation on a window of sensor rows, and the map
of its directional derivatives to a tip loss through the damage model.

Yaw-moment equation (Euler's, body axes, the simulator's convention J_zx = J_xz):

    J_zz rdot - J_zx pdot + (J_yy - J_xx) p q + J_zx q r = qbar S b Cn,
    Cn = Cn0 + Cn_beta beta + Cn_p p_hat + Cn_r r_hat + Cn_da delta_a + Cn_dr delta_r

(eq. 17; p_hat = p b / 2V, r_hat = r b / 2V). Cn_beta and Cn_r are the derivatives whose change with
the tip loss seed 001 Fig. 11 shows (N2 of /work/shared/research/paper_numbers.md: Cn_beta falls and
changes sign near 50 %, Cn_r degrades); Cn0, Cn_p, Cn_da, Cn_dr are nuisance parameters (Cn0 takes
what the regressors miss at trim; Cn_p carries the model's Cn_p_alpha alpha at the flown alpha, and
Cn_da its Cn_da_alpha alpha).

No differentiation of the gyros. The equation is integrated over blocks of `block_s` (0.1 s): the
left side's rdot and pdot telescope to J_zz (r_end - r_start) - J_zx (p_end - p_start), the rest is
the trapezoidal sum over the block's sample pairs, and each block row is divided by the block's
integral of qbar S b dt, so it reads in Cn units with a regressor row whose first element is 1.
The surfaces enter as the simulator holds them (zero-order hold: the row after a step carries the
position flown over it); with the trapezoidal rule for them too the noise-free regression was off by
0.016 in Cn_beta, exact (1e-9 residual) with the hold. Gyro noise (0.01 deg/s per sample,
core/sensors.py) enters each block once per end, not amplified by 1/dt per sample: 5.6e-5 in Cn per
0.1 s block at Mach 0.38, 5000 m (the fitted residual: 6.1e-5), against an excited Cn of 2e-4
(75 % loss) to 7e-4 (undamaged) rms. Consecutive blocks share no sample (the pair between them is
dropped, a tenth of the data): with a shared end sample the block noises would be correlated (-1/2
between neighbours), which the white-noise posterior below does not describe.

Inertia: that of the nominal aircraft (core/citation/damage.py at 0 % loss). The fin mass lost
changes J_zz by -1.2 % at 25 %, -2.3 % at 50 %, -3.5 % at 75 % and J_zx by up to -36 % (2718 -> 1731
kg m^2); neglected, the identified Cn carries the nominal/damaged inertia ratio. Measured on the
test flights (Mach 0.38, 5000 m, same noise): identified with the damaged inertia instead, Cn_beta
moves by 0.2-0.4 of its sigma, Cn_r by +0.65-0.9 of its sigma (+0.007 to +0.016: the nominal J_zz
reads more yaw damping), the loss estimate by <= 0.45 percentage points
(tests/citation/test_citation_damage_estimate.py). Over 24 noise seeds at 50 % and 75 % the
standardised Cn_r error has mean -0.85 to -1.1 (this bias) and sd 0.77-0.92; Cn_beta's mean -0.4 to
-0.5, sd 0.66-0.76. Where the data say more than the 20 s of level flight, the bias shows: with 20
deg banks flown in the window at 50 % the loss's sigma fell to 0.6-0.8 and the estimate read 47.7-48.6
(95 % intervals up to 49 %), 49.0-49.7 with the damaged inertia. (The fix, not built: y is linear in
(J_zz, J_zx, J_yy - J_xx), so blocks can keep their statistics per inertia component and the solve
take the inertia of each candidate loss.) `DamageEstimator` keeps the block statistics per inertia
term (`block_terms`) and solves the window at the estimated loss's inertia: nominal first, then
twice at the inertia of the loss estimated (INERTIA_ITERATIONS). In the shipped scenarios (the loss
at 20 s, estimates at 40, 50, 60 s, 12 noise seeds) the 95 % interval then held the truth in 32 of 36
samples at 75 % (29 of 36 at the nominal inertia), 35 of 36 at 50 % (36), 36 of 36 at 25 %, 18 of
18 undamaged (6 seeds), and in every flight at 60 s.

Posterior: the conjugate Gaussian update of core/identification/posterior.py (`map_estimate`: the
coefficients' Gaussian posterior at the MAP noise precision, Gamma-Wishart prior in its vague
limit) on the blocks' sufficient statistics. Prior: Gaussian, independent; vague about zero for Cn0
(0.05) and for Cn_beta, Cn_r, Cn_dr (0.5), but about the model's values for the wing-body terms
Cn_p (sigma 0.02) and Cn_da (0.01), which the fin damage does not change in the model (Cn_p only by
Cn_p_alpha alpha, -0.007 to 0 at the flown alpha). Why: the bank loop answers the dihedral's roll
with aileron, so beta, p and delta_a move together (posterior correlations 0.95-0.996 of Cn_beta,
Cn_p, Cn_r, Cn_da); with a vague prior on all, Cn_beta's sigma was 0.013-0.02 (the loss's 6 points
at 75 %), with the wing-body prior 0.002-0.004.

Map to a tip loss. For losses 0..100 % (1 % steps) the model's (Cn_beta, Cn_r) at the window's Mach
(core.citation.derivatives.damaged_derivatives; the Mach-dependent fin build-up of Fig. 11's
derivatives, at the flown Mach, not Fig. 11's 0.4) are the candidates. The likelihood of loss x is
the regression's marginal likelihood with (Cn_beta, Cn_r) fixed at the model's values and the
nuisance integrated under its prior: for a Gaussian prior independent between the two groups this is
N(m(x); mu, C) / N(m(x); mu0, C0), the marginal posterior over the marginal prior (mu, C the
posterior mean and covariance of the mapped pair, mu0, C0 the prior's). Uniform prior over the grid:
the posterior, its mean, standard deviation, mode and the central 95 % interval (2.5 % and 97.5 %
quantiles of the grid's cdf). `consistent` says whether the best loss explains the estimate
(Mahalanobis chi^2 of the closest model point <= CONSISTENCY_CHI2, 99.9 % for 2 dof): a damage the
model does not describe reads inconsistent. A window that straddles a loss does not (it reads as an
aircraft in between): DamageEstimator's change monitor handles that.

Excitation: with the rudder multisine of core/citation/autopilot.py on, 20 s at Mach 0.38, 5000 m
give a loss sigma of 0.2-0.5 percentage points undamaged, 0.6 at 25 %, 1.1-1.4 at 50 %, 3.3-7.6 at
75 % (where Fig. 11's Cn_beta and Cn_r flatten: -0.028 at 75 %, -0.036 at 90 %); the 95 % interval
held the truth in 8 of 8 noise seeds at 0 and 25 %, 32 of 32 at 50 % and 30 of 32 at 75 %. In unexcited level flight
the regressors are noise and the loss's posterior stays broad (sigma 15 points, 95 % interval
13-75 %): DamageEstimator reports None until the window holds `min_data_s` of data and the loss's
sigma is at most `max_sd_percent`.

Rudder effectiveness (Cn_dr proportional to 1 - x in the damage model) is identified too, far better
than the other two (sigma 0.0008: the rudder is the excited input), and `mapped=("Cnb", "Cnr",
"Cndr")` adds it to the map: sigma 0.5 points at every loss, but the neglected inertia biases Cn_dr
by about one sigma, and its 95 % interval missed the truth in 4 of 24 seeds at 50 % and at 75 %
(0 of 32 on seeds 100-107 at 0-75 %).
Not the default, also because it is this project's modelling assumption, not a Fig. 11 result.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from core.citation.damage import mass_properties
from core.citation.derivatives import damaged_derivatives
from core.citation.model import MACH_RANGE
from core.citation.params import CitationParameters, load_citation
from core.citation.simulator import SENSOR_ROW_FIELDS, CitationSensorRow, air_density, sound_speed
from core.identification.posterior import map_estimate
from core.identification.processes import ProcessStats

COEFFICIENTS = ("Cn0", "Cnb", "Cnp", "Cnr", "Cnda", "Cndr")
MAPPED = ("Cnb", "Cnr")  # the Fig. 11 derivatives mapped to the loss
# prior: vague about zero, but for the wing-body terms Cn_p and Cn_da about the model's (module docstring)
PRIOR_SIGMA = np.array([0.05, 0.5, 0.02, 0.5, 0.01, 0.5])
MODEL_PRIOR = ("Cnp", "Cnda")
LOSS_GRID = np.arange(0.0, 101.0, 1.0)  # percent
CONSISTENCY_CHI2 = 13.8155  # chi^2(2 dof) at 99.9 %
BLOCK_S = 0.1
WINDOW_S = 20.0
MIN_DATA_S = 10.0
MAX_SD_PERCENT = 10.0
# change monitor of DamageEstimator (class docstring): CUSUM of the blocks' squared standardised
# innovations against the window's posterior, reference CUSUM_K, alarm at CUSUM_H, active once the
# window holds MONITOR_MIN_S of data
CUSUM_K = 5.0
CUSUM_H = 50.0
MONITOR_MIN_S = 1.5
# what a block reads of a sensor row
_FIELDS = ("t_s", "tas_mps", "beta_rad", "p_radps", "q_radps", "r_radps", "altitude_m", "aileron_rad", "rudder_rad")
_INDEX = [SENSOR_ROW_FIELDS.index(f) for f in _FIELDS]


@dataclass(frozen=True)
class Inertia:
    J_xx: float
    J_yy: float
    J_zz: float
    J_zx: float

    @classmethod
    def of_loss(cls, params: CitationParameters, loss_percent: float = 0.0) -> Inertia:
        """The aircraft's inertia at a tip loss (default: nominal, what the estimator assumes)."""
        m = mass_properties(params, loss_percent / 100.0)
        return cls(float(m.J_xx), float(m.J_yy), float(m.J_zz), float(m.J_zx))


def rows_array(rows: Iterable[CitationSensorRow] | np.ndarray) -> np.ndarray:
    """(n, len(_FIELDS)) array of what the regression reads, from sensor rows or from an (n,
    len(SENSOR_ROW_FIELDS)) array in CitationSensorRow's field order."""
    if isinstance(rows, np.ndarray):
        return np.asarray(rows, dtype=float)[:, _INDEX]
    return np.array([[getattr(r, f) for f in _FIELDS] for r in rows], dtype=float).reshape(-1, len(_FIELDS))


def inertia_vector(inertia: Inertia) -> np.ndarray:
    """(J_zz, J_yy - J_xx, J_zx): the block's left side is linear in them (`block_terms`)."""
    return np.array([inertia.J_zz, inertia.J_yy - inertia.J_xx, inertia.J_zx])


def block_terms(s: np.ndarray, params: CitationParameters) -> tuple[np.ndarray, np.ndarray, float] | None:
    """One block's (Y, H, duration) from its samples s (m >= 2, _FIELDS columns): the yaw-moment
    equation integrated over the block, in Cn units (module docstring), its left side split by
    inertia term, y = inertia_vector(J) @ Y; None for a block with a non-finite value or a
    non-increasing time."""
    if s.shape[0] < 2 or not np.isfinite(s).all():
        return None
    t, V, beta, p, q, r, h, da, dr = s.T
    dt = np.diff(t)
    if not (dt > 0.0).all():
        return None
    geo = params.geometry
    rho = np.array([air_density(float(v)) for v in h])
    qSb = 0.5 * rho * V * V * geo.S * geo.span
    half_b = 0.5 * geo.span / V
    reg = qSb[:, None] * np.stack([np.ones_like(V), beta, p * half_b, r * half_b], -1)
    w = 0.5 * dt
    trap = np.zeros(s.shape[0])
    trap[:-1] += w
    trap[1:] += w  # trapezoidal weights over the block's sample pairs
    qSb_mid = 0.5 * (qSb[1:] + qSb[:-1])
    # surfaces: zero-order hold, the row after a step holds the position flown over it
    surf = (dt * qSb_mid) @ np.stack([da[1:], dr[1:]], -1)
    scale = float(trap @ qSb)
    # J_zz rdot - J_zx pdot + (J_yy - J_xx) p q + J_zx q r, integrated
    Y = np.array([r[-1] - r[0], float(trap @ (p * q)), float(trap @ (q * r)) - (p[-1] - p[0])])
    return Y / scale, np.concatenate([trap @ reg, surf]) / scale, float(t[-1] - t[0])


def block_row(s: np.ndarray, params: CitationParameters, inertia: Inertia) -> tuple[float, np.ndarray, float] | None:
    """One block's (y, H, duration) at the inertia `inertia` (`block_terms`)."""
    out = block_terms(s, params)
    if out is None:
        return None
    Y, H, dur = out
    return float(inertia_vector(inertia) @ Y), H, dur


def yaw_blocks(
    rows: Iterable[CitationSensorRow] | np.ndarray,
    params: CitationParameters | None = None,
    inertia: Inertia | None = None,
    block_s: float = BLOCK_S,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Disjoint blocks of at least `block_s` over the rows: y (B,), H (B, 6), t_end (B,), duration (B,)."""
    return _blocks(rows_array(rows), params or load_citation(), inertia, block_s)


def _blocks(
    s: np.ndarray, params: CitationParameters, inertia: Inertia | None, block_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    inertia = inertia or Inertia.of_loss(params)
    ys, Hs, ts, ds = [], [], [], []
    start = 0
    for i in range(1, s.shape[0]):
        if s[i, 0] - s[start, 0] >= block_s - 1e-9:
            out = block_row(s[start : i + 1], params, inertia)
            if out is not None:
                ys.append(out[0])
                Hs.append(out[1])
                ts.append(s[i, 0])
                ds.append(out[2])
            start = i + 1
            if start >= s.shape[0]:
                break
    P = len(COEFFICIENTS)
    return np.array(ys), np.array(Hs).reshape(-1, P), np.array(ts), np.array(ds)


@lru_cache(maxsize=64)
def _model_table(mach: float, params: CitationParameters) -> np.ndarray:
    """The model's COEFFICIENTS (Cn0 = 0, Cn_p at alpha = 0) for every loss of LOSS_GRID: (101, 6)."""
    out = np.zeros((LOSS_GRID.size, len(COEFFICIENTS)))
    for i, loss in enumerate(LOSS_GRID):
        d = damaged_derivatives(params, mass_properties(params, loss / 100.0), mach)
        out[i] = (0.0, d.Cnb, d.Cnp, d.Cnr, d.Cnda, d.Cndr)
    return out


def model_coefficients(mach: float, params: CitationParameters | None = None) -> np.ndarray:
    """(101, 6) model table at `mach` (rounded to 0.01, clipped to the model's Mach range)."""
    mach = round(min(max(float(mach), MACH_RANGE[0]), MACH_RANGE[1]), 2)
    return _model_table(mach, params or load_citation())


@dataclass(frozen=True)
class LossPosterior:
    posterior: np.ndarray  # over LOSS_GRID, sums to 1
    mean_percent: float
    sd_percent: float
    map_percent: float
    interval95_percent: tuple[float, float]
    chi2: float  # Mahalanobis distance^2 of the closest model point
    consistent: bool


def loss_posterior(mu: np.ndarray, C: np.ndarray, mu0: np.ndarray, C0: np.ndarray, table: np.ndarray) -> LossPosterior:
    """Posterior over LOSS_GRID (uniform prior) from the Gaussian posterior (mu, C) of the mapped
    coefficients and their prior (mu0, C0); table: the model's mapped coefficients per loss (101, k)."""
    d = table - mu
    d0 = table - mu0
    Ci, C0i = np.linalg.inv(C), np.linalg.inv(C0)
    m2 = np.einsum("ij,jk,ik->i", d, Ci, d)
    log_lik = -0.5 * m2 + 0.5 * np.einsum("ij,jk,ik->i", d0, C0i, d0)
    w = np.exp(log_lik - log_lik.max())
    w /= w.sum()
    mean = float(w @ LOSS_GRID)
    sd = float(math.sqrt(max(float(w @ (LOSS_GRID - mean) ** 2), 0.0)))
    cdf = np.cumsum(w)
    lo = float(LOSS_GRID[int(np.searchsorted(cdf, 0.025))])
    hi = float(LOSS_GRID[min(int(np.searchsorted(cdf, 0.975)), LOSS_GRID.size - 1)])
    chi2 = float(m2.min())
    return LossPosterior(w, mean, sd, float(LOSS_GRID[int(np.argmax(w))]), (lo, hi), chi2, chi2 <= CONSISTENCY_CHI2)


@dataclass(frozen=True)
class DamageEstimate:
    t_s: float  # time of the newest row in the window
    loss_percent: float  # posterior mean
    sd_percent: float
    interval95_percent: tuple[float, float]
    map_percent: float
    consistent: bool
    chi2: float
    coefficients: dict[str, float]  # posterior means of COEFFICIENTS
    sigmas: dict[str, float]
    model_at_map: dict[str, float]  # the model's COEFFICIENTS at the most probable loss
    mapped: tuple[str, ...]
    mach: float
    n_blocks: int
    data_s: float  # seconds of data in the window
    informative: bool  # data_s >= min_data_s and sd_percent <= max_sd_percent
    noise_sd: float  # of a block's Cn (the MAP noise precision's)
    posterior: np.ndarray = field(repr=False)  # over LOSS_GRID
    cov: np.ndarray = field(repr=False)  # of COEFFICIENTS

    def as_dict(self) -> dict:
        """JSON-ready summary (the frame's `damage` object)."""
        return {
            "tail_loss_percent": round(self.loss_percent, 2),
            "sd_percent": round(self.sd_percent, 2),
            "interval95_percent": list(self.interval95_percent),
            "map_percent": self.map_percent,
            "source": "estimated",
            "consistent": self.consistent,
            "informative": self.informative,
            "Cn_beta": self.coefficients["Cnb"],
            "Cn_beta_sigma": self.sigmas["Cnb"],
            "Cn_r": self.coefficients["Cnr"],
            "Cn_r_sigma": self.sigmas["Cnr"],
            "mach": self.mach,
            "window_s": round(self.data_s, 2),
            "t_s": self.t_s,
        }


def _stats(y: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    return H.T @ H, H.T @ y, float(y @ y)


def solve(
    HtH: np.ndarray,
    Hty: np.ndarray,
    yy: float,
    n_blocks: int,
    data_s: float,
    t_s: float,
    mach: float,
    params: CitationParameters,
    mapped: Sequence[str] = MAPPED,
    min_data_s: float = MIN_DATA_S,
    max_sd_percent: float = MAX_SD_PERCENT,
) -> DamageEstimate:
    """The estimate from the window's sufficient statistics (sums over its blocks)."""
    P = len(COEFFICIENTS)
    stats = ProcessStats(
        HtH=HtH.reshape(1, 1, P, P), Hty=Hty.reshape(1, 1, P), yy=np.array([[yy]]), n=n_blocks, sum_log_s=0.0
    )
    table = model_coefficients(mach, params)
    mean0 = np.zeros(P)
    for c in MODEL_PRIOR:
        mean0[COEFFICIENTS.index(c)] = table[0, COEFFICIENTS.index(c)]
    Lambda0 = np.diag(1.0 / PRIOR_SIGMA**2)
    sol = map_estimate([stats], mean0, Lambda0)
    idx = [COEFFICIENTS.index(c) for c in mapped]
    post = loss_posterior(
        sol.theta[idx], sol.cov[np.ix_(idx, idx)], mean0[idx], np.diag(PRIOR_SIGMA[idx] ** 2), table[:, idx]
    )
    sig = np.sqrt(np.diag(sol.cov))
    i_map = int(np.argmax(post.posterior))
    return DamageEstimate(
        t_s=t_s,
        loss_percent=post.mean_percent,
        sd_percent=post.sd_percent,
        interval95_percent=post.interval95_percent,
        map_percent=post.map_percent,
        consistent=post.consistent,
        chi2=post.chi2,
        coefficients={c: float(v) for c, v in zip(COEFFICIENTS, sol.theta, strict=True)},
        sigmas={c: float(v) for c, v in zip(COEFFICIENTS, sig, strict=True)},
        model_at_map={c: float(v) for c, v in zip(COEFFICIENTS, table[i_map], strict=True)},
        mapped=tuple(mapped),
        mach=round(min(max(float(mach), MACH_RANGE[0]), MACH_RANGE[1]), 2),
        n_blocks=n_blocks,
        data_s=data_s,
        informative=data_s >= min_data_s and post.sd_percent <= max_sd_percent,
        noise_sd=float(1.0 / math.sqrt(sol.precisions[0][0, 0])),
        posterior=post.posterior,
        cov=sol.cov,
    )


def window_mach(rows: np.ndarray) -> float:
    """Mean Mach of rows in rows_array's columns (measured airspeed and baro altitude)."""
    V, h = rows[:, 1], rows[:, 6]
    ok = np.isfinite(V) & np.isfinite(h)
    return float(np.mean([v / sound_speed(float(a)) for v, a in zip(V[ok], h[ok], strict=True)]))


def estimate_damage(
    rows: Iterable[CitationSensorRow] | np.ndarray,
    params: CitationParameters | None = None,
    inertia: Inertia | None = None,
    block_s: float = BLOCK_S,
    mapped: Sequence[str] = MAPPED,
    min_data_s: float = MIN_DATA_S,
    max_sd_percent: float = MAX_SD_PERCENT,
) -> DamageEstimate | None:
    """The estimate from a whole window of rows (None: not one complete block)."""
    params = params or load_citation()
    s = rows_array(rows)
    y, H, _, dur = _blocks(s, params, inertia, block_s)
    if y.size == 0:
        return None
    HtH, Hty, yy = _stats(y, H)
    data_s = float(dur.sum())
    return solve(
        HtH, Hty, yy, y.size, data_s, float(s[-1, 0]), window_mach(s), params, mapped, min_data_s, max_sd_percent
    )


INERTIA_ITERATIONS = 3  # nominal, then twice at the estimated loss's inertia


class DamageEstimator:
    """On-line estimate over a sliding window: `add` a sensor row per sample (any rate of 20 Hz or
    more), `estimate()` the current estimate, None until the window holds `min_data_s` of excited
    data (the loss's sigma at most `max_sd_percent`). The window's block statistics are summed at
    each estimate (a few 6 x 6 solves and the 101-point map); the estimate is recomputed only when a
    block has completed since the last one. `reset()` forgets the window (a known change).

    Change monitor. A window that straddles a loss mixes two aircraft and reads as one in between,
    confidently (measured: 75 % lost at 15 s read 8-20 % with sigma 2 until the window had left the
    loss behind at 35 s, and `consistent` did not flag it). So every completed block is first tested
    against the window's posterior: z^2 = (y - H theta)^2 / (s^2 + H C H^T) (s the noise sd, C the
    coefficients' covariance), a CUSUM S = max(0, S + z^2 - CUSUM_K) (z^2 ~ chi^2_1 without a change:
    S stays near 0), and at S > CUSUM_H the blocks before the CUSUM's start are dropped: the window
    restarts at the change (`changes` counts them, `window_start_s` says where). A tip loss at Mach
    0.38 moves a block's Cn by 10-100 noise sigmas, so the alarm comes within 1-3 blocks of it."""

    def __init__(
        self,
        window_s: float = WINDOW_S,
        block_s: float = BLOCK_S,
        min_data_s: float = MIN_DATA_S,
        max_sd_percent: float = MAX_SD_PERCENT,
        mapped: Sequence[str] = MAPPED,
        params: CitationParameters | None = None,
        inertia: Inertia | None = None,
    ):
        if not 0.0 < block_s < min_data_s <= window_s:
            raise ValueError(f"need 0 < block_s ({block_s:g}) < min_data_s ({min_data_s:g}) <= window_s ({window_s:g})")
        self.window_s, self.block_s, self.min_data_s, self.max_sd_percent = (
            window_s,
            block_s,
            min_data_s,
            max_sd_percent,
        )
        self.mapped = tuple(mapped)
        self.params = params or load_citation()
        self.inertia = inertia or Inertia.of_loss(self.params)
        self.reset()

    def reset(self) -> None:
        self._buffer: list[list[float]] = []
        # per block: (t_end, HtH, HtY (P, 3), YY (3, 3), duration, mach): the left side per inertia
        # term, so that the window can be solved at any candidate inertia (`posterior`)
        self._blocks: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray, float, float]] = deque()
        self._j = inertia_vector(self.inertia)  # the inertia the window is solved at
        self._dirty = False
        self._last: DamageEstimate | None = None
        self._t = -math.inf
        self._cusum, self._cusum_start = 0.0, -math.inf
        self.changes = 0
        self.window_start_s = -math.inf  # the window holds no data before (a restart at a change)

    def _monitor(self, y: float, H: np.ndarray, t_start: float) -> None:
        """CUSUM of the new block against the window's posterior; restart the window at an alarm."""
        if self.data_s < MONITOR_MIN_S:
            return
        est = self.posterior()
        if est is None:
            return
        theta = np.array([est.coefficients[c] for c in COEFFICIENTS])
        var = est.noise_sd**2 + float(H @ est.cov @ H)
        z2 = (y - float(H @ theta)) ** 2 / var
        if self._cusum == 0.0:
            self._cusum_start = t_start
        self._cusum = max(0.0, self._cusum + z2 - CUSUM_K)
        if self._cusum > CUSUM_H:
            while self._blocks and self._blocks[0][0] <= self._cusum_start + 1e-9:
                self._blocks.popleft()
            self.window_start_s = self._cusum_start
            self._cusum = 0.0
            self.changes += 1
            self._dirty = True

    def add(self, row: CitationSensorRow | Sequence[float]) -> None:
        """One sensor row (a CitationSensorRow, or values in SENSOR_ROW_FIELDS order)."""
        if isinstance(row, CitationSensorRow):
            values = [getattr(row, f) for f in _FIELDS]
        else:
            values = [float(row[i]) for i in _INDEX]
        self._t = values[0]
        buf = self._buffer
        buf.append(values)
        if buf[-1][0] - buf[0][0] >= self.block_s - 1e-9:
            s = np.array(buf)
            self._buffer = []
            out = block_terms(s, self.params)
            if out is not None:
                Y, H, dur = out
                self._monitor(float(self._j @ Y), H, float(s[0, 0]))
                mach = float(np.mean(s[:, 1])) / sound_speed(float(np.mean(s[:, 6])))
                self._blocks.append((float(s[-1, 0]), np.outer(H, H), np.outer(H, Y), np.outer(Y, Y), dur, mach))
                self._dirty = True
        while self._blocks and self._blocks[0][0] < self._t - self.window_s:
            self._blocks.popleft()
            self._dirty = True

    def extend(self, rows: Iterable[CitationSensorRow | Sequence[float]]) -> None:
        for r in rows:
            self.add(r)

    @property
    def data_s(self) -> float:
        return sum(b[4] for b in self._blocks)

    def posterior(self) -> DamageEstimate | None:
        """The current estimate, informative or not (None: no block in the window)."""
        if not self._blocks:
            return None
        if self._dirty or self._last is None:
            b = self._blocks
            HtH = np.sum([x[1] for x in b], axis=0)
            HtY = np.sum([x[2] for x in b], axis=0)
            YY = np.sum([x[3] for x in b], axis=0)
            mach = float(np.mean([x[5] for x in b]))
            # the inertia of the aircraft the estimate says it is: the fin's mass moves J_zx by up
            # to 36 %; solved at the nominal inertia, then at the estimated loss's, to a fixed point
            j = inertia_vector(self.inertia)
            for _ in range(INERTIA_ITERATIONS):
                est = solve(
                    HtH, HtY @ j, float(j @ YY @ j), len(b), self.data_s, self._t, mach, self.params,
                    self.mapped, self.min_data_s, self.max_sd_percent,
                )  # fmt: skip
                j = inertia_vector(Inertia.of_loss(self.params, est.loss_percent))
            self._last, self._j = est, j
            self._dirty = False
        return self._last

    def estimate(self) -> DamageEstimate | None:
        """The current estimate where the window is informative, else None."""
        est = self.posterior()
        return est if est is not None and est.informative else None
