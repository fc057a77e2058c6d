"""Force and moment coefficients of seed 001 eq. 15-17 (vectorised: any broadcastable arrays).

q_hat = q c-bar / 2V, p_hat = p b / 2V, r_hat = r b / 2V. Body axes, stability-axis lift and drag;
the elevator's lift term CLde (eq. 24) is kept in CL although eq. 15 leaves it out."""

from __future__ import annotations

from core.citation.derivatives import Derivatives


def lift_coefficient(d: Derivatives, alpha, q_hat, flap, elevator):
    return d.CL0 + d.CLa * alpha + d.CLq * q_hat + d.CLdf * flap + d.CLde * elevator


def drag_coefficient(d: Derivatives, alpha):
    return d.CD0 + d.CDa * alpha + d.CDa2 * alpha**2


def pitch_coefficient(d: Derivatives, alpha, q_hat, elevator):
    return d.Cm0 + d.Cma * alpha + d.Cmq * q_hat + d.Cmde * elevator


def side_force_coefficient(d: Derivatives, alpha, beta, p_hat, rudder):
    return d.CYb * beta + (d.CYp + d.CYp_a * alpha) * p_hat + d.CYdr * rudder


def roll_coefficient(d: Derivatives, alpha, beta, p_hat, r_hat, aileron, rudder):
    return (
        (d.Clb + d.Clb_a * alpha) * beta
        + d.Clp * p_hat
        + (d.Clr + d.Clr_a * alpha) * r_hat
        + d.Clda * aileron
        + d.Cldr * rudder
    )


def yaw_coefficient(d: Derivatives, alpha, beta, p_hat, r_hat, aileron, rudder):
    return (
        d.Cnb * beta
        + (d.Cnp + d.Cnp_a * alpha) * p_hat
        + d.Cnr * r_hat
        + (d.Cnda + d.Cnda_a * alpha) * aileron
        + d.Cndr * rudder
    )
