"""Calibrated uncertainty (issue 4): over 100 seeds of the 60 s nominal flight, the fraction of runs
in which each coefficient lies within its 2-sigma interval around the effective coefficients."""

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from core.identification import identify_samples, truth_fit
from core.rcam.parameters import FORCE_COEFFICIENTS, load_rcam
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from core.sensors import SAMPLE_FIELDS

ALPHA = SAMPLE_FIELDS.index("alpha_rad")


def _normalised_error(seed: int) -> np.ndarray:
    """(c_identified - c_effective) / sigma after one 60 s nominal flight with this noise seed."""
    rec = Simulator(load_scenario("nominal"), seed=seed).record(60.0)
    c_eff = truth_fit(rec.truth[:, ALPHA], rec.CL, rec.CD)
    r = identify_samples(load_rcam(), rec.sensors)
    return (r.c - c_eff) / r.c_sigma


@pytest.mark.slow
def test_two_sigma_coverage_between_90_and_99_percent():
    with ProcessPoolExecutor(max_workers=os.cpu_count()) as pool:  # seeds are independent
        z = np.array(list(pool.map(_normalised_error, range(100))))
    coverage = (np.abs(z) < 2.0).mean(axis=0)
    print(
        "2-sigma coverage",
        dict(zip(FORCE_COEFFICIENTS, coverage)),
        "z std",
        dict(zip(FORCE_COEFFICIENTS, z.std(axis=0).round(2))),
    )
    assert np.all((coverage >= 0.90) & (coverage <= 0.99)), coverage
