"""Reduced V-gamma point-mass model of seed 000, eq. 9, written affine in the coefficients:

    f(x, u; c) = f0(x, u) + G(x, u) c,     x = (V, gamma), u = (T, alpha), c = [CD0, CDa, CDa2, CL0, CLa]

    f0 = [ -g sin(gamma) + T/m ,
           -(g/V) cos(gamma) - k V CYb beta sin(phi) ]          k = rho S / (2 m)
    G  = [ -k V^2 [1, alpha, alpha^2, 0, 0] ,
            k V cos(phi) [0, 0, 0, 1, alpha] ]

Bank phi and sideslip beta are parameters (frozen at their current values, Sec. 2.2 step 2).
Every function broadcasts over numpy arrays; nothing here loops over grid points.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from core.condition import AircraftCondition
from core.rcam.parameters import DRAG_INDICES, LIFT_INDICES, RcamParameters


@dataclass(frozen=True)
class VGammaModel:
    """Everything the reduced model, the trim sweep and the reachability need about one aircraft."""

    c: np.ndarray = field(repr=False)
    CYb: float
    mass: float
    S: float
    rho: float
    g: float
    T_min: float
    T_max: float
    alpha_min: float
    alpha_max: float
    m: np.ndarray = field(repr=False)  # moment coefficients [Cm0, Cma, Cmq, Cmde, Cm_ih, Cm_T]
    d_eng: float
    i_h: float
    elevator_min: float
    elevator_max: float

    @property
    def k(self) -> float:
        return self.rho * self.S / (2.0 * self.mass)

    @property
    def weight(self) -> float:
        return self.mass * self.g

    def with_coefficients(self, c) -> VGammaModel:
        return replace(self, c=np.asarray(c, dtype=float))


def scaled_coefficients(c, lift_scale: float = 1.0, drag_scale: float = 1.0) -> np.ndarray:
    """Icing as in Sec. 4.1.1: all lift terms times lift_scale, all drag terms times drag_scale."""
    out = np.array(c, dtype=float)
    out[list(DRAG_INDICES)] *= drag_scale
    out[list(LIFT_INDICES)] *= lift_scale
    return out


def vgamma_model(
    params: RcamParameters, condition: AircraftCondition = AircraftCondition(), rho: float | None = None, c=None
) -> VGammaModel:
    """The reduced model for an aircraft condition.

    `c=None` takes the true (oracle) coefficients implied by the condition; pass identified
    coefficients to build the estimator's model. `rho=None` uses the parameter file's density.
    """
    coeffs = (
        scaled_coefficients(params.c, condition.lift_scale, condition.drag_scale)
        if c is None
        else np.asarray(c, dtype=float)
    )
    return VGammaModel(
        c=coeffs,
        CYb=params.CYb,
        mass=params.mass,
        S=params.S,
        rho=params.rho0 if rho is None else float(rho),
        g=params.g,
        T_min=params.T_min,
        T_max=params.T_max * condition.thrust_max_fraction,
        alpha_min=params.alpha_min if condition.alpha_min_rad is None else condition.alpha_min_rad,
        alpha_max=params.alpha_max if condition.alpha_max_rad is None else condition.alpha_max_rad,
        m=params.m,
        d_eng=params.d_eng,
        i_h=condition.i_h_rad,
        elevator_min=params.elevator_min,
        elevator_max=params.elevator_max,
    )


def drift(model: VGammaModel, V, gamma, T, phi=0.0, beta=0.0) -> np.ndarray:
    """f0(x, u): the part of eq. 9 that does not depend on c. Shape (2, *broadcast)."""
    V, gamma, T = np.broadcast_arrays(*map(np.asarray, (V, gamma, T)))
    return np.stack(
        [
            -model.g * np.sin(gamma) + T / model.mass,
            -(model.g / V) * np.cos(gamma) - model.k * V * model.CYb * beta * np.sin(phi),
        ]
    )


def regressor(model: VGammaModel, V, alpha, phi=0.0) -> np.ndarray:
    """G(x, u): d f / d c. Shape (2, 5, *broadcast)."""
    V, alpha = np.broadcast_arrays(np.asarray(V, dtype=float), np.asarray(alpha, dtype=float))
    kv2, zero = -model.k * V**2, np.zeros_like(V)
    kvc = model.k * V * np.cos(phi)
    return np.stack(
        [
            np.stack([kv2, kv2 * alpha, kv2 * alpha**2, zero, zero]),
            np.stack([zero, zero, zero, kvc, kvc * alpha]),
        ]
    )


def dynamics(model: VGammaModel, V, gamma, T, alpha, phi=0.0, beta=0.0, c=None) -> np.ndarray:
    """(Vdot, gammadot) of eq. 9. Shape (2, *broadcast)."""
    c = model.c if c is None else np.asarray(c, dtype=float)
    return drift(model, V, gamma, T, phi, beta) + np.einsum("ij...,j->i...", regressor(model, V, alpha, phi), c)


def drag_coefficient(c, alpha):
    return c[0] + c[1] * alpha + c[2] * alpha**2


def lift_coefficient(c, alpha):
    return c[3] + c[4] * alpha


def state_jacobian(model: VGammaModel, V, gamma, alpha, phi=0.0, beta=0.0):
    """d f / d x at fixed inputs (T, alpha), in closed form: (J11, J12, J21, J22)."""
    k, c = model.k, model.c
    J11 = -2.0 * k * V * drag_coefficient(c, alpha)
    J12 = -model.g * np.cos(gamma)
    J21 = (
        k * (lift_coefficient(c, alpha) * np.cos(phi) - model.CYb * beta * np.sin(phi)) + model.g * np.cos(gamma) / V**2
    )
    J22 = model.g * np.sin(gamma) / V
    return J11, J12, J21, J22
