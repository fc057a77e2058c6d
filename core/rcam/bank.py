"""Maximum bank angle, seed 000 Sec. 2.4, eq. 26-29.

cos(phi_max) = W / (CL_max qbar S cos(gamma)),  CL_max = CL0 + CLa alpha_max  (eq. 28).
Where the maximum lift cannot carry the weight even wings-level (argument > 1) there is no
bank authority left: phi_max = 0 (Table 2, "~0 at 53 m/s").
"""

from __future__ import annotations

import numpy as np

from core.rcam.vgamma import VGammaModel, lift_coefficient


def max_bank_angle(model: VGammaModel, V, gamma=0.0, cap=np.radians(35.0)):
    """(phi_max uncapped, phi_max capped at `cap`) in rad (eq. 28 and eq. 29)."""
    cl_max = lift_coefficient(model.c, model.alpha_max)
    lift_max = cl_max * 0.5 * model.rho * np.asarray(V, dtype=float) ** 2 * model.S * np.cos(gamma)
    ratio = np.divide(model.weight, lift_max, out=np.full(np.shape(lift_max), np.inf), where=lift_max > 0)
    phi_max = np.arccos(np.clip(ratio, -1.0, 1.0))
    phi_max = np.where(ratio >= 1.0, 0.0, phi_max)
    if np.ndim(phi_max) == 0:
        phi_max = float(phi_max)
    return phi_max, np.minimum(phi_max, cap)
