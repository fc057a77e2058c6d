"""Calibrated uncertainty (issue 4): over 100 seeds of the 60 s nominal flight, the fraction of runs
in which each coefficient of the identified force model (theta: eq. 6-7 and the tail's lift; CL_ih
is not identified while i_h stays 0) lies within its 2-sigma interval around the effective
coefficients."""

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from core.identification import identify_samples
from core.rcam.parameters import IDENTIFIED_FORCE_COEFFICIENTS, load_rcam
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from tests.core.effective import normalised_error


def _z(seed: int) -> np.ndarray:
    """(theta_identified - theta_effective) / sigma after one 60 s nominal flight with this noise seed."""
    rec = Simulator(load_scenario("nominal"), seed=seed).record(60.0)
    r = identify_samples(load_rcam(), rec.sensors)
    return np.array(list(normalised_error(load_rcam(), rec.truth, rec.CL, rec.CD, r).values()))


@pytest.mark.slow
def test_two_sigma_coverage_between_90_and_99_percent():
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as pool:  # seeds are independent
        z = np.array(list(pool.map(_z, range(100))))
    coverage = (np.abs(z) < 2.0).mean(axis=0)
    print(
        "2-sigma coverage",
        dict(zip(IDENTIFIED_FORCE_COEFFICIENTS, coverage)),
        "z std",
        dict(zip(IDENTIFIED_FORCE_COEFFICIENTS, z.std(axis=0).round(2))),
    )
    assert np.all((coverage >= 0.90) & (coverage <= 0.99)), coverage
