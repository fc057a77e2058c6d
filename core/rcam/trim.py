"""Closed-form trim envelope sweep, seed 000 Sec. 2.2 (eq. 19) with the elevator constraint of eq. 32.

For each (V, gamma) cell, gammadot = 0 gives the trim angle of attack and Vdot = 0 then the
trim thrust (eq. 9 solved top-down, as the paper describes):

    alpha_trim = ( [g cos(gamma) / (k V^2) + CYb beta sin(phi)] / cos(phi) - CL0 ) / CLa
    T_trim     = m g sin(gamma) + qbar S CD(alpha_trim)

and Cm = 0 (eq. 32, q = 0) gives the elevator:

    delta_e = -(Cm0 + Cma alpha + Cm_ih i_h + Cm_T T / (qbar d_eng^2)) / Cmde

A cell is trimmable when T, alpha and delta_e lie within their bounds. Stability is judged from
the 2x2 Jacobian at fixed inputs: both eigenvalues have negative real part iff trace < 0 and
det > 0 (closed form, no eigen-solver loop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.rcam.vgamma import VGammaModel, drag_coefficient, state_jacobian


@dataclass(frozen=True)
class TrimEnvelope:
    V: np.ndarray  # (N,) m/s
    gamma: np.ndarray  # (M,) rad
    alpha: np.ndarray  # (M, N) rad, NaN where not trimmable
    thrust: np.ndarray  # (M, N) N, NaN where not trimmable
    elevator: np.ndarray  # (M, N) rad, NaN where not trimmable
    trimmable: np.ndarray  # (M, N) bool: T, alpha, elevator within bounds
    stable: np.ndarray  # (M, N) bool: trimmable and both eigenvalues in the left half-plane
    lift_drag_trimmable: np.ndarray  # (M, N) bool: T and alpha within bounds (before eq. 32)

    @property
    def safe_trim(self) -> np.ndarray:
        """The a-priori safe set of Sec. 2.3: stable, controllable trim points."""
        return self.trimmable & self.stable


def trim_inputs(model: VGammaModel, V, gamma, phi=0.0, beta=0.0):
    """(alpha_trim, T_trim) of eq. 9 set to zero; broadcasts over V and gamma."""
    c = model.c
    qbar_S = 0.5 * model.rho * np.asarray(V) ** 2 * model.S
    cl_required = (model.weight * np.cos(gamma) / qbar_S + model.CYb * beta * np.sin(phi)) / np.cos(phi)
    alpha = (cl_required - c[3]) / c[4]
    thrust = model.weight * np.sin(gamma) + qbar_S * drag_coefficient(c, alpha)
    return alpha, thrust


def elevator_trim(model: VGammaModel, V, alpha, thrust):
    """Elevator that zeroes the pitching moment of eq. 32 (q = 0)."""
    Cm0, Cma, _, Cmde, Cm_ih, Cm_T = model.m
    qbar = 0.5 * model.rho * np.asarray(V) ** 2
    return -(Cm0 + Cma * alpha + Cm_ih * model.i_h + Cm_T * thrust / (qbar * model.d_eng**2)) / Cmde


def trim_stable(model: VGammaModel, V, gamma, alpha, phi=0.0, beta=0.0):
    J11, J12, J21, J22 = state_jacobian(model, V, gamma, alpha, phi, beta)
    return (J11 + J22 < 0.0) & (J11 * J22 - J12 * J21 > 0.0)


def trim_envelope(model: VGammaModel, V, gamma, phi=0.0, beta=0.0) -> TrimEnvelope:
    """Sweep a (V, gamma) grid at the current bank and sideslip (Sec. 2.2 steps 1-4)."""
    V = np.asarray(V, dtype=float)
    gamma = np.asarray(gamma, dtype=float)
    VV, GG = np.meshgrid(V, gamma)
    alpha, thrust = trim_inputs(model, VV, GG, phi, beta)
    elevator = elevator_trim(model, VV, alpha, thrust)
    lift_drag = (
        (thrust >= model.T_min) & (thrust <= model.T_max) & (alpha >= model.alpha_min) & (alpha <= model.alpha_max)
    )
    trimmable = lift_drag & (elevator >= model.elevator_min) & (elevator <= model.elevator_max)
    stable = trimmable & trim_stable(model, VV, GG, alpha, phi, beta)
    nan_outside = lambda a: np.where(trimmable, a, np.nan)  # noqa: E731
    return TrimEnvelope(
        V=V,
        gamma=gamma,
        alpha=nan_outside(alpha),
        thrust=nan_outside(thrust),
        elevator=nan_outside(elevator),
        trimmable=trimmable,
        stable=stable,
        lift_drag_trimmable=lift_drag,
    )


def level_flight_speed_range(model: VGammaModel, V, phi=0.0, beta=0.0):
    """(V_min, V_max) of trimmable level flight on the speed grid V, or (nan, nan) if none."""
    env = trim_envelope(model, V, np.array([0.0]), phi, beta)
    ok = env.trimmable[0]
    return (float(V[ok].min()), float(V[ok].max())) if ok.any() else (np.nan, np.nan)
