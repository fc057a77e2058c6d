"""Equations of motion of seed 001 for the damaged Citation II, as pure vectorised functions.

Every function takes a `CitationModel` (core/citation/model.py: mass properties, coefficients,
V and rho of the flight condition) and numpy arrays that broadcast against each other (state
grids of any shape); angles in rad, rates in rad/s, thrust in N. Nothing is cached or mutated.

Longitudinal (eq. 18, V fixed, beta = phi = p = r = 0), state x = (alpha, theta, q):
    longitudinal_rates(model, alpha, theta, q, thrust, flap, elevator) -> (Vdot, alphadot, qdot, thetadot)
    thrust_for_constant_speed(model, alpha, theta) -> T with Vdot = 0 (unclipped)
    longitudinal_affine(model, alpha, theta, q) -> (drift (3, ...), gain (3, 2, ...)):
        (alphadot, thetadot, qdot) = drift + gain @ (flap, elevator), thrust clipped to its bounds
        (thrust depends on alpha, theta only, so the system is exactly control-affine; eq. 23-24)
    longitudinal_optimal_inputs(model, gain, costate, maximise=False) -> (flap, elevator) bang-bang
        minimiser (or maximiser) of costate . gain @ u over the box of Table 2 (eq. 24)
    longitudinal_target(alpha, theta, q, box) -> l(x) of eq. 22
Lateral (eq. 25, p = phi = 0 on the reduced beta-r plane, alpha and theta at their trim values):
    lateral_rates(model, alpha, theta, beta, p, r, phi, thrust, aileron, rudder)
        -> (Vdot, betadot, pdot, rdot, phidot)
    lateral_thrust_for_constant_speed(model, alpha, theta, beta, phi=0)
    lateral_affine(model, alpha, theta, beta, r) -> (drift (2, ...), gain (2, ...)):
        (betadot, rdot) = drift + gain * rudder, with the aileron solving pdot = 0 (not clipped)
        and the thrust solving Vdot = 0 (clipped); eq. 29-30
    lateral_optimal_rudder(model, gain, costate, maximise=False) -> rudder (eq. 30)
    lateral_target(beta, r, box) -> l(x) of eq. 28
"""

from __future__ import annotations

import numpy as np

from core.citation.aero import (
    drag_coefficient,
    lift_coefficient,
    pitch_coefficient,
    roll_coefficient,
    side_force_coefficient,
    yaw_coefficient,
)
from core.citation.model import CitationModel


def _constants(model: CitationModel):
    c, geo, m = model.condition, model.params.geometry, model.mass
    return c.V, c.qbar, geo.S, geo.chord, geo.span, geo.g, m.mass


def thrust_for_constant_speed(model: CitationModel, alpha, theta):
    """First row of eq. 18 set to zero: T = (qbar S CD(alpha) + m g sin(theta - alpha)) / cos(alpha)."""
    V, qbar, S, _, _, g, m = _constants(model)
    return (qbar * S * drag_coefficient(model.derivatives, alpha) + m * g * np.sin(theta - alpha)) / np.cos(alpha)


def longitudinal_rates(model: CitationModel, alpha, theta, q, thrust, flap, elevator):
    """Eq. 18 -> (Vdot, alphadot, qdot, thetadot)."""
    V, qbar, S, c, _, g, m = _constants(model)
    d = model.derivatives
    q_hat = q * c / (2.0 * V)
    gamma = theta - alpha
    Vdot = (thrust * np.cos(alpha) - qbar * S * drag_coefficient(d, alpha) - m * g * np.sin(gamma)) / m
    alphadot = q + (
        -thrust * np.sin(alpha) - qbar * S * lift_coefficient(d, alpha, q_hat, flap, elevator) + m * g * np.cos(gamma)
    ) / (m * V)
    qdot = (
        qbar * S * c * pitch_coefficient(d, alpha, q_hat, elevator) - thrust * model.mass.thrust_arm
    ) / model.mass.J_yy
    thetadot = q + np.zeros(np.shape(alpha))  # eq. 18 last row, broadcast to the grid
    return Vdot, alphadot, qdot, thetadot


def clipped_thrust(model: CitationModel, thrust):
    b = model.params.bounds
    return np.clip(thrust, b.thrust_min, b.thrust_max)


def longitudinal_affine(model: CitationModel, alpha, theta, q):
    """(alphadot, thetadot, qdot) = drift + gain @ (flap, elevator) with the thrust that holds V
    (clipped to its bounds). Returns drift of shape (3, *S) and gain of shape (3, 2, *S)."""
    alpha, theta, q = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, theta, q)))
    T = clipped_thrust(model, thrust_for_constant_speed(model, alpha, theta))
    zero = np.zeros_like(alpha)
    _, a0, q0, t0 = longitudinal_rates(model, alpha, theta, q, T, zero, zero)
    V, qbar, S, c, _, _, m = _constants(model)
    d = model.derivatives
    gain = np.zeros((3, 2) + alpha.shape)
    gain[0, 0] = -qbar * S * d.CLdf / (m * V)
    gain[0, 1] = -qbar * S * d.CLde / (m * V)
    gain[2, 1] = qbar * S * c * d.Cmde / model.mass.J_yy
    return np.stack([a0, t0, q0]), gain


def _bang_bang(coefficient, lo, hi, maximise):
    """argmin (argmax) of coefficient * u over [lo, hi]; a zero coefficient takes the midpoint."""
    s = -coefficient if maximise else coefficient
    return np.where(s > 0, lo, np.where(s < 0, hi, 0.5 * (lo + hi)))


def longitudinal_optimal_inputs(model: CitationModel, gain, costate, maximise: bool = False):
    """Eq. 24: the (flap, elevator) in the Table 2 box that minimises (or maximises) costate . gain @ u.
    `costate` has shape (3, *S) in the state order (alpha, theta, q)."""
    b = model.params.bounds
    coeff = np.einsum("i...,ij...->j...", costate, gain)
    return (
        _bang_bang(coeff[0], b.flap_min, b.flap_max, maximise),
        _bang_bang(coeff[1], b.elevator_min, b.elevator_max, maximise),
    )


def longitudinal_target(alpha, theta, q, box):
    """Eq. 22: l(x) = min(x1 - a_min, a_max - x1, x2 - th_min, th_max - x2, x3 - q_min, q_max - x3);
    `box` = ((a_min, a_max), (th_min, th_max), (q_min, q_max))."""
    (a0, a1), (t0, t1), (q0, q1) = box
    return np.minimum.reduce([alpha - a0, a1 - alpha, theta - t0, t1 - theta, q - q0, q1 - q])


def _gravity(model: CitationModel, alpha, theta, beta, phi):
    """g1, g2 of seed 001 Sec. III (wind axes)."""
    g = model.params.geometry.g
    g1 = g * (
        -np.cos(alpha) * np.cos(beta) * np.sin(theta)
        + np.sin(beta) * np.sin(phi) * np.cos(theta)
        + np.sin(alpha) * np.cos(beta) * np.cos(phi) * np.cos(theta)
    )
    g2 = g * (
        np.cos(alpha) * np.sin(beta) * np.sin(theta)
        + np.cos(beta) * np.sin(phi) * np.cos(theta)
        - np.sin(alpha) * np.sin(beta) * np.cos(phi) * np.cos(theta)
    )
    return g1, g2


def lateral_thrust_for_constant_speed(model: CitationModel, alpha, theta, beta, phi=0.0):
    """First row of eq. 25 set to zero."""
    V, qbar, S, _, _, _, m = _constants(model)
    g1, _ = _gravity(model, alpha, theta, beta, phi)
    return (qbar * S * drag_coefficient(model.derivatives, alpha) - m * g1) / (np.cos(alpha) * np.cos(beta))


def lateral_rates(model: CitationModel, alpha, theta, beta, p, r, phi, thrust, aileron, rudder):
    """Eq. 25 -> (Vdot, betadot, pdot, rdot, phidot)."""
    V, qbar, S, _, b, _, m = _constants(model)
    d, mp = model.derivatives, model.mass
    p_hat, r_hat = p * b / (2.0 * V), r * b / (2.0 * V)
    g1, g2 = _gravity(model, alpha, theta, beta, phi)
    Vdot = (thrust * np.cos(alpha) * np.cos(beta) - qbar * S * drag_coefficient(d, alpha) + m * g1) / m
    betadot = (
        p * np.sin(alpha)
        - r * np.cos(alpha)
        + (
            -thrust * np.cos(alpha) * np.sin(beta)
            + qbar * S * side_force_coefficient(d, alpha, beta, p_hat, rudder)
            + m * g2
        )
        / (m * V)
    )
    L = qbar * S * b * roll_coefficient(d, alpha, beta, p_hat, r_hat, aileron, rudder)
    N = qbar * S * b * yaw_coefficient(d, alpha, beta, p_hat, r_hat, aileron, rudder)
    gamma = mp.J_xx * mp.J_zz - mp.J_zx**2
    pdot = (mp.J_zz * L + mp.J_zx * N) / gamma
    rdot = (mp.J_zx * L + mp.J_xx * N) / gamma
    phidot = p + r * np.tan(theta) * np.cos(phi)
    return Vdot, betadot, pdot, rdot, phidot


def level_wings_aileron(model: CitationModel, alpha, beta, r, rudder):
    """The aileron that makes pdot = 0 at p = 0 (eq. 25 third row; J_zz Cl + J_zx Cn = 0)."""
    d, mp = model.derivatives, model.mass
    r_hat = r * model.params.geometry.span / (2.0 * model.condition.V)
    zero = 0.0 * alpha
    rest = mp.J_zz * roll_coefficient(d, alpha, beta, zero, r_hat, zero, rudder) + mp.J_zx * yaw_coefficient(
        d, alpha, beta, zero, r_hat, zero, rudder
    )
    per_aileron = mp.J_zz * d.Clda + mp.J_zx * (d.Cnda + d.Cnda_a * alpha)
    return -rest / per_aileron


def lateral_affine(model: CitationModel, alpha, theta, beta, r):
    """(betadot, rdot) = drift + gain * rudder on the p = phi = 0 plane; aileron from pdot = 0,
    thrust from Vdot = 0 (clipped). Returns drift (2, *S) and gain (2, *S)."""
    alpha, theta, beta, r = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (alpha, theta, beta, r)))
    T = clipped_thrust(model, lateral_thrust_for_constant_speed(model, alpha, theta, beta))
    zero = np.zeros_like(beta)

    def rates(rudder):
        da = level_wings_aileron(model, alpha, beta, r, rudder)
        _, bd, _, rd, _ = lateral_rates(model, alpha, theta, beta, zero, r, zero, T, da, rudder)
        return np.stack([bd, rd])

    drift = rates(zero)
    return drift, rates(zero + 1.0) - drift  # exact: both rates are affine in the rudder


def lateral_optimal_rudder(model: CitationModel, gain, costate, maximise: bool = False):
    """Eq. 30: the rudder in the Table 5 range minimising (maximising) costate . gain * rudder;
    `costate` has shape (2, *S) in the state order (beta, r). The gain includes the aileron that
    keeps pdot = 0, which eq. 30 neglects."""
    b = model.params.bounds
    return _bang_bang(np.sum(costate * gain, axis=0), b.rudder_min, b.rudder_max, maximise)


def lateral_target(beta, r, box):
    """Eq. 28: l(x) = min(x1 - b_min, b_max - x1, x2 - r_min, r_max - x2), box = ((b_min, b_max), (r_min, r_max))."""
    (b0, b1), (r0, r1) = box
    return np.minimum.reduce([beta - b0, b1 - beta, r - r0, r1 - r])
