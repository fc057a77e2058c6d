"""What the truth reads from a JSBSim model after a step: the sensor values in SAMPLE_FIELDS order
(SI) and the aerodynamic force coefficients, from JSBSim's own forces.

The specific force is every force but gravity (aerodynamic + thrust) over the mass, from
`forces/fb*-total-lbs` of the current frame (`accelerations/N*` lag one frame). The lift and drag
coefficients are JSBSim's body-axis aerodynamic forces rotated to wind axes (the inverse of eq. 13's
rotation) over qbar S: the truth's polar, which the reduced model's c approximates (eq. 6-7)."""

from __future__ import annotations

import math

import numpy as np

from core.sensors import SAMPLE_FIELDS

FT = 0.3048  # m
LBF = 4.4482216152605  # N
SLUG = 14.593902937  # kg


def engine_count(fdm) -> int:
    return int(fdm.get_propulsion().get_num_engines())


def thrust_N(fdm, engines: int) -> float:
    return sum(fdm[f"propulsion/engine[{e}]/thrust-lbs"] for e in range(engines)) * LBF


def mass_kg(fdm) -> float:
    return fdm["inertia/mass-slugs"] * SLUG


def aero_coefficients(fdm) -> tuple[float, float]:
    """(CL, CD) of JSBSim's aerodynamic forces now (wind axes, module docstring)."""
    alpha, beta = fdm["aero/alpha-rad"], fdm["aero/beta-rad"]
    X, Y, Z = (fdm[f"forces/fb{a}-aero-lbs"] for a in "xyz")
    qS = fdm["aero/qbar-psf"] * fdm["metrics/Sw-sqft"]
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return (sa * X - ca * Z) / qS, -(ca * cb * X + sb * Y + sa * cb * Z) / qS


def sample_row(fdm, engines: int) -> np.ndarray:
    """The truth's values in SAMPLE_FIELDS order (SI; no stabilizer: i_h = 0)."""
    mass = fdm["inertia/mass-slugs"]
    values = {
        "t_s": fdm["simulation/sim-time-sec"],
        "tas_mps": fdm["velocities/vt-fps"] * FT,
        "alpha_rad": fdm["aero/alpha-rad"],
        "beta_rad": fdm["aero/beta-rad"],
        **{f"a{a}_mps2": fdm[f"forces/fb{a}-total-lbs"] / mass * FT for a in "xyz"},
        **{f"{a}_radps": fdm[f"velocities/{a}-rad_sec"] for a in "pqr"},
        **{f"{a}_rad": fdm[f"attitude/{a}-rad"] for a in ("phi", "theta", "psi")},
        "gamma_rad": fdm["flight-path/gamma-rad"],
        "altitude_m": fdm["position/h-sl-meters"],
        "thrust_N": thrust_N(fdm, engines),
        "elevator_rad": fdm["fcs/elevator-pos-rad"],
        "i_h_rad": 0.0,
    }
    return np.array([values[f] for f in SAMPLE_FIELDS])
