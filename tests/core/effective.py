"""The identified force model against the truth's effective coefficients (core.identification.truth_fit)."""

from __future__ import annotations

import numpy as np

from core.identification import IdentificationResult, tail_regressors, truth_fit
from core.rcam.parameters import IDENTIFIED_FORCE_COEFFICIENTS, RcamParameters


def identified_by(params: RcamParameters, truth: np.ndarray) -> np.ndarray:
    """Which of theta the flight identifies: all but a tail regressor it holds constant (i_h)."""
    return np.concatenate([np.ones(5, bool), np.ptp(tail_regressors(params, truth), axis=0) > 1e-9])


def normalised_error(
    params: RcamParameters, truth: np.ndarray, CL: np.ndarray, CD: np.ndarray, result: IdentificationResult
) -> dict[str, float]:
    """(theta - truth_fit) / sigma per coefficient the flight identifies."""
    z = (result.theta - truth_fit(params, truth, CL, CD)) / result.theta_sigma
    keep = identified_by(params, truth)
    return {n: float(v) for n, v, k in zip(IDENTIFIED_FORCE_COEFFICIENTS, z, keep, strict=True) if k}
