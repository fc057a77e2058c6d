"""Rows of the three measurement processes (eq. 11-15) and their per-block sufficient statistics."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from core.atmosphere import density_fast
from core.rcam.parameters import RcamParameters
from core.rcam.vgamma import drift, regressor, vgamma_model
from core.sensors import SAMPLE_FIELDS

# column of each SAMPLE_FIELDS name in a sample row
FIELD_INDEX = {name: i for i, name in enumerate(SAMPLE_FIELDS)}
# fields each process reads (a NaN in any of them drops the block)
# attitude (theta, psi) is optional in a log (README "Sensor logs") and enters no process
_NEEDED = np.array([FIELD_INDEX[f] for f in SAMPLE_FIELDS if f not in ("theta_rad", "psi_rad")])


@dataclass(frozen=True)
class ProcessStats:
    """Sufficient statistics of one process over a set of blocks (each row pre-divided by its scale s)."""

    HtH: np.ndarray  # (d, d, P, P): sum_k H_k[i]^T H_k[j] / s_k
    Hty: np.ndarray  # (d, d, P):    sum_k H_k[i]^T y_k[j] / s_k
    yy: np.ndarray  # (d, d):       sum_k y_k[i] y_k[j] / s_k
    n: int  # number of blocks
    sum_log_s: float  # sum_k log s_k

    @property
    def d(self) -> int:
        return self.yy.shape[0]


def _column(a: np.ndarray, name: str) -> np.ndarray:
    return a[..., FIELD_INDEX[name]]


def _midpoint(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a[1:] + a[:-1])


def _density(altitude_m: np.ndarray) -> np.ndarray:
    """ISA density; NaN altitudes (dropped blocks) give NaN and are discarded with their block."""
    return density_fast(altitude_m)


def tail_regressors(params: RcamParameters, s: np.ndarray) -> np.ndarray:
    """[delta_e, q c-bar / V, i_h] per sample (n, 3): what the tail's lift CL_de, CL_q, CL_ih multiply."""
    qhat = _column(s, "q_radps") * params.chord / _column(s, "tas_mps")
    return np.stack([_column(s, "elevator_rad"), qhat, _column(s, "i_h_rad")], -1)


def accelerometer_rows(params: RcamParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x_a = [C_D, C_L] from eq. 11-13 and A = d x_a / d theta, per sample (theta = [c, CL_de, CL_q,
    CL_ih]: eq. 6-7 and the tail's lift). Shapes (n, 2), (n, 2, 8)."""
    V, alpha, beta = _column(s, "tas_mps"), _column(s, "alpha_rad"), _column(s, "beta_rad")
    qS = 0.5 * _density(_column(s, "altitude_m")) * V**2 * params.S
    CX = (params.mass * _column(s, "ax_mps2") - _column(s, "thrust_N")) / qS
    CY = params.mass * _column(s, "ay_mps2") / qS
    CZ = params.mass * _column(s, "az_mps2") / qS
    ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    CD = -(ca * cb * CX + sb * CY + sa * cb * CZ)
    CL = sa * CX - ca * CZ
    one, zero = np.ones_like(alpha), np.zeros_like(alpha)
    tail = tail_regressors(params, s)
    drag = np.stack([one, alpha, alpha**2, zero, zero, zero, zero, zero], -1)
    lift = np.concatenate([np.stack([zero, zero, zero, one, alpha], -1), tail], -1)
    return np.stack([CD, CL], -1), np.stack([drag, lift], 1)


def state_rows(params: RcamParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint-Euler rows of eq. 15 for consecutive samples: y (n-1, 2), H = h G (n-1, 2, 8), h (n-1,);
    the tail's lift enters gamma-dot as CL0 does, times its regressor."""
    h = np.diff(_column(s, "t_s"))
    V, gamma = _column(s, "tas_mps"), _column(s, "gamma_rad")
    Vm, gm = _midpoint(V), _midpoint(gamma)
    am, bm, pm = (_midpoint(_column(s, n)) for n in ("alpha_rad", "beta_rad", "phi_rad"))
    Tm, rho = _midpoint(_column(s, "thrust_N")), _density(_midpoint(_column(s, "altitude_m")))
    model = replace(vgamma_model(params), rho=rho)
    f0 = drift(model, Vm, gm, Tm, pm, bm)
    # exact thrust projection (see module docstring)
    f0 = f0 + np.stack(
        [Tm * (np.cos(am) * np.cos(bm) - 1.0) / params.mass, Tm * np.sin(am) * np.cos(pm) / (params.mass * Vm)]
    )
    G = regressor(model, Vm, am, pm)  # (2, 5, n-1)
    tail = _midpoint(tail_regressors(params, s)).T  # (3, n-1)
    G = np.concatenate([G, G[:, 3:4] * tail[None]], 1)  # (2, 8, n-1)
    y = np.stack([np.diff(V), np.diff(gamma)], -1) - h[:, None] * f0.T
    return y, h[:, None, None] * np.moveaxis(G, -1, 0), h


def moment_rows(params: RcamParameters, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C_m of eq. 14 between consecutive samples and eq. 10's regressors: (n-1, 1), (n-1, 1, 6)."""
    h = np.diff(_column(s, "t_s"))
    J = params.inertia
    Ixx, Iyy, Izz, Ixz = J[0, 0], J[1, 1], J[2, 2], -J[0, 2]
    q = _column(s, "q_radps")
    qdot = np.diff(q) / h
    pm, qm, rm, Vm, am, dem, ihm, Tm = (
        _midpoint(_column(s, n))
        for n in ("p_radps", "q_radps", "r_radps", "tas_mps", "alpha_rad", "elevator_rad", "i_h_rad", "thrust_N")
    )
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
    # the block-summed rows (y (B, d), H (B, d, P), scale (B,)) of each process, in the same order
    # (state, accel, moment): the innovations of the sequential test (core.identification.monitor)
    rows: tuple = ()


def block_stats(params: RcamParameters, s: np.ndarray, per_block: int) -> BlockStats:
    """Rows of all processes for samples s (n, len(SAMPLE_FIELDS)), summed over blocks of `per_block`
    consecutive pairs. s[0] is the sample before the first block (it starts the first pair).
    Blocks with a non-finite needed value or a non-increasing time are dropped."""
    n_pairs = s.shape[0] - 1
    nb = n_pairs // per_block
    if nb == 0:
        empty = np.zeros(0)
        return BlockStats(empty, empty.astype(int), (), (), (), ())
    s = s[: nb * per_block + 1]
    bad = ~np.isfinite(s[:, _NEEDED]).all(axis=1)
    bad_pair = bad[1:] | bad[:-1] | ~(np.diff(s[:, FIELD_INDEX["t_s"]]) > 0.0)
    ok = ~bad_pair.reshape(nb, per_block).any(axis=1)

    def summed(a):
        return a.reshape(nb, per_block, *a.shape[1:]).sum(axis=1)[ok]

    with np.errstate(all="ignore"):  # non-finite rows only reach blocks that are dropped
        ys, Hs, h = state_rows(params, s)
        ya, A = accelerometer_rows(params, s[1:])
        ym, M = moment_rows(params, s)
    count = np.full(int(ok.sum()), float(per_block))
    t_end = s[per_block::per_block, FIELD_INDEX["t_s"]][ok]
    rows = ((summed(ys), summed(Hs), summed(h)), (summed(ya), summed(A), count), (summed(ym), summed(M), count))
    return BlockStats(
        t_end=t_end,
        n_samples=count.astype(int),
        state=_stats(*rows[0]),
        accel=_stats(*rows[1]),
        moment=_stats(*rows[2]),
        rows=rows,
    )


def process_stats(parts: tuple) -> ProcessStats:
    """Sum per-block statistics (HtH, Hty, yy, log s) over their blocks."""
    HtH, Hty, yy, logs = parts
    return ProcessStats(HtH=HtH.sum(0), Hty=Hty.sum(0), yy=yy.sum(0), n=HtH.shape[0], sum_log_s=float(logs.sum()))
