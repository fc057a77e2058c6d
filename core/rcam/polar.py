"""Lift-drag polar and power-required curve (seed 000 Fig. 4), and the minimum-drag speed."""

from __future__ import annotations

import numpy as np

from core.rcam.trim import trim_inputs
from core.rcam.vgamma import VGammaModel, drag_coefficient, lift_coefficient


def lift_drag_polar(model: VGammaModel, alpha):
    """(CL, CD) over angle of attack [rad] (eq. 6-7)."""
    return lift_coefficient(model.c, alpha), drag_coefficient(model.c, alpha)


def power_required(model: VGammaModel, V, gamma=0.0):
    """(drag D [N], power required D V [W]) in trimmed flight at flight-path angle gamma.

    Drag here is the aerodynamic drag at the trim angle of attack; trim thrust is D + W sin(gamma).
    """
    alpha, thrust = trim_inputs(model, V, gamma)
    drag = thrust - model.weight * np.sin(gamma)
    return drag, drag * np.asarray(V)


def minimum_drag_point(model: VGammaModel):
    """(V_md [m/s], alpha_md [rad]) of level flight: the alpha that minimises CD/CL.

    d(CD/CL)/dalpha = 0  <=>  CDa2 CLa a^2 + 2 CDa2 CL0 a + CDa CL0 - CD0 CLa = 0.
    """
    CD0, CDa, CDa2, CL0, CLa = model.c
    roots = np.roots([CDa2 * CLa, 2.0 * CDa2 * CL0, CDa * CL0 - CD0 * CLa])
    alpha = float(max(r.real for r in roots if abs(r.imag) < 1e-12))
    cl = lift_coefficient(model.c, alpha)
    V = np.sqrt(model.weight / (0.5 * model.rho * model.S * cl))
    return float(V), alpha
