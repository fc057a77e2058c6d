"""The estimate a frame is computed for: force coefficients c, their covariance, and the aircraft
condition the manoeuvring envelope is looked up or solved for.

In oracle mode c comes from the truth's aircraft condition (`"source": "oracle"`). In identified
mode c and its covariance come from the on-line identification (core.identification); alpha_max,
the stabilizer incidence i_h and the available thrust fraction are aircraft configuration the crew
knows (stall-warning setting, stabilizer position, engine state), not identified quantities, so they
are read from the truth condition. For the value database, which is indexed by aircraft condition,
the identified polars CL(alpha), CD(alpha) are mapped to (lift_scale, drag_scale) by least squares
against the nominal ones over the alpha range (`coefficient_scales`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from core.atmosphere import density
from core.condition import AircraftCondition
from core.estimator.frame import CoefficientSource
from core.rcam.vgamma import VGammaModel, drag_coefficient, lift_coefficient, vgamma_model


@dataclass(frozen=True)
class Estimate:
    c: np.ndarray  # [CD0, CDa, CDa2, CL0, CLa]
    sigma: np.ndarray | None  # 5x5 covariance of c (None in oracle mode)
    condition: AircraftCondition  # scales fitted to c, known alpha_max / i_h / thrust fraction
    source: CoefficientSource
    converged: bool
    n_samples: int = 0
    adapting: bool = False  # a change was detected and the estimate has not settled yet
    window_start_s: float | None = None  # the identification window's last restart (change_t_s)


def coefficient_scales(c, c_nominal, alpha_min: float, alpha_max: float) -> tuple[float, float]:
    """(lift_scale, drag_scale) that best match the identified polars over the flown alpha range.

    The fit is on the curves CL(alpha), CD(alpha), not on the coefficients: CDa and CDa2 are
    strongly correlated in the posterior (the window rarely spans the whole alpha range), so a fit
    in coefficient space would follow the poorly determined CDa2 (0.5x on a nominal aircraft),
    while the polar over [alpha_min, alpha_max] is what the envelope depends on."""
    alpha = np.linspace(alpha_min, alpha_max, 16)

    def fit(curve):  # least-squares factor s minimising |curve(c) - s curve(c_nominal)| over alpha
        a, b = curve(np.asarray(c, dtype=float), alpha), curve(np.asarray(c_nominal, dtype=float), alpha)
        return float(a @ b / (b @ b))

    return fit(lift_coefficient), fit(drag_coefficient)


def oracle_estimate(params, truth_condition: AircraftCondition, trimmed_lift=None) -> Estimate:
    """The truth's coefficients: Table 1 scaled by the truth's condition; with `trimmed_lift` (the
    truth's own (CL0, CLa) along its trims at this condition, core.rcam.truth.simulator.OracleLift)
    the lift is that polar, the polar the identification estimates (Table 1's holds the tail at zero
    elevator, 12 % more lift than the RCAM trims to)."""
    model = vgamma_model(params, truth_condition)
    c, cond = model.c, truth_condition
    if trimmed_lift is not None:
        c = np.concatenate([c[:3], np.asarray(trimmed_lift, dtype=float)])
        lift, _ = coefficient_scales(c, params.c, model.alpha_min, model.alpha_max)
        cond = replace(truth_condition, lift_scale=lift)
    return Estimate(c=c, sigma=None, condition=cond, source="oracle", converged=True)


def identified_estimate(params, truth_condition: AircraftCondition, result) -> Estimate:
    """From an IdentificationResult; only the aerodynamic scales come from identification."""
    model = vgamma_model(params, truth_condition)
    lift, drag = coefficient_scales(result.c, params.c, model.alpha_min, model.alpha_max)
    cond = replace(truth_condition, lift_scale=lift, drag_scale=drag)
    return Estimate(
        c=np.asarray(result.c, dtype=float),
        sigma=np.asarray(result.c_cov, dtype=float),
        condition=cond,
        source="identified",
        converged=bool(result.converged),
        n_samples=int(result.n_samples),
        adapting=bool(result.adapting),
        window_start_s=result.change_t_s,
    )


def unidentified_estimate(params, truth_condition: AircraftCondition) -> Estimate:
    """Identified mode before the first identification result: nominal coefficients with the
    known configuration (alpha_max, i_h, thrust fraction), flagged as not converged."""
    est = oracle_estimate(
        params,
        AircraftCondition(
            alpha_max_rad=truth_condition.alpha_max_rad,
            i_h_rad=truth_condition.i_h_rad,
            thrust_max_fraction=truth_condition.thrust_max_fraction,
        ),
    )
    return replace(est, source="identified", converged=False)


def estimate_model(params, estimate: Estimate, altitude_m: float) -> VGammaModel:
    """The reduced model (eq. 9) the estimator uses: the estimate's coefficients and condition at
    the ISA density of the current altitude."""
    return vgamma_model(params, estimate.condition, rho=density(altitude_m), c=estimate.c)
