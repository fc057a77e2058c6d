"""The trimmed lift polar: the identification's lift model with the tail's terms, at the elevator
that trims the pitching moment, as the envelope's quasi-steady lift CL(alpha) (eq. 7, 9).

Eq. 7's CL = CL0 + CLa alpha is the lift with the elevator where it is; the truth's (and every
real aircraft's) lift also depends on the tail's angle, CL = CL0 + CLa alpha + CL_de delta_e + CL_q
q c-bar / V + CL_ih i_h (the RCAM's CL_t, literature 3.5). Regressed on [1, alpha] alone, the
elevator's part is projected on alpha wherever the elevator moved with alpha over the window: the
effective coefficients then depend on how the aircraft was flown (an alpha-protection push-over,
an icing trim drift of the elevator from -11 to -15 deg, an airspeed bias flown off), each such
manoeuvre reads as a change of the aerodynamics (core.identification.change), and a short window
over one gives a CLa 10 % off with a sigma of 1 % (bench/impairment.py, icing_stall). With the tail's
terms in the regression the residual stays at the noise through such manoeuvres (a 14 s fit before
icing_stall's alpha-protection event predicts CL after it at 1.0 x the noise rms, against 3.3 x
without them, `sfe simulate --scenario icing_stall`).

The envelope flies alpha as its control (eq. 9) with the elevator holding it: the elevator of zero
pitching moment at zero pitch rate, from the moment model (eq. 10),
    delta_e(alpha) = -(Cm0 + Cma alpha + Cm_ih i_h + Cm_T T / (qbar d^2)) / Cmde,
so the envelope's polar is CL0_trim = CL0 + CL_ih i_h + CL_de delta_e(0), CLa_trim = CLa + CL_de
(-Cma / Cmde), taken at the current stabilizer and the window's mean thrust term (the envelope's
thrust is its control, so no one value is right; the thrust term moves delta_e by about 1 deg over
the envelope's speeds, 0.01 in CL, and the current one would move the polar with every throttle
movement, and the envelope with it). Its covariance is the first-order propagation
of the force and the moment posteriors (independent: separate processes)."""

from __future__ import annotations

import numpy as np

from core.identification.processes import ProcessStats

# positions in theta = [CD0, CDa, CDa2, CL0, CLa, CL_de, CL_q, CL_ih] and m = [Cm0, Cma, Cmq, Cmde, Cm_ih, Cm_T]
_CL0, _CLA, _CLDE, _CLIH = 3, 4, 5, 7
_CM0, _CMA, _CMDE, _CMIH, _CMT = 0, 1, 3, 4, 5


def trim_elevator(m: np.ndarray, alpha, i_h: float, thrust_term: float):
    """delta_e of zero pitching moment at zero pitch rate (eq. 10) at alpha."""
    return -(m[_CM0] + m[_CMA] * np.asarray(alpha) + m[_CMIH] * i_h + m[_CMT] * thrust_term) / m[_CMDE]


def trimmed_polar(
    theta: np.ndarray, theta_cov: np.ndarray, m: np.ndarray, m_cov: np.ndarray, i_h: float, thrust_term: float
) -> tuple[np.ndarray, np.ndarray]:
    """(c, c_cov): [CD0, CDa, CDa2, CL0_trim, CLa_trim] and their covariance (module docstring)."""
    theta, m = np.asarray(theta, dtype=float), np.asarray(m, dtype=float)
    de0 = float(trim_elevator(m, 0.0, i_h, thrust_term))
    slope = -m[_CMA] / m[_CMDE]  # d delta_e / d alpha along the trim
    cl_de = theta[_CLDE]
    c = theta[:5].copy()
    c[3] = theta[_CL0] + theta[_CLIH] * i_h + cl_de * de0
    c[4] = theta[_CLA] + cl_de * slope
    # Jacobians d c / d theta (5 x 8) and d c / d m (5 x 6)
    J = np.zeros((5, theta.size))
    J[:3, :3] = np.eye(3)
    J[3, [_CL0, _CLIH, _CLDE]] = 1.0, i_h, de0
    J[4, [_CLA, _CLDE]] = 1.0, slope
    K = np.zeros((5, m.size))
    K[3, [_CM0, _CMIH, _CMT]] = -cl_de / m[_CMDE] * np.array([1.0, i_h, thrust_term])
    K[3, _CMDE] = -cl_de * de0 / m[_CMDE]
    K[4, _CMA] = -cl_de / m[_CMDE]
    K[4, _CMDE] = -cl_de * slope / m[_CMDE]
    c_cov = J @ theta_cov @ J.T + K @ m_cov @ K.T
    return c, 0.5 * (c_cov + c_cov.T)


def mean_thrust_term(moment: ProcessStats) -> float:
    """The window's mean T / (qbar d^2), from the moment process's statistics: its regressors (eq. 10,
    in m's order) are 1 for Cm0 and the thrust term for Cm_T, summed per block with the block's
    sample count as scale, so HtH[Cm0, Cm_T] / HtH[Cm0, Cm0] is the mean over the samples."""
    HtH = moment.HtH[0, 0]
    return float(HtH[_CM0, _CMT] / HtH[_CM0, _CM0]) if HtH[_CM0, _CM0] > 0.0 else 0.0
