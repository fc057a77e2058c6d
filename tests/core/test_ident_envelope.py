"""Excitation matters for the envelope too (issue 4): the robust 5 s manoeuvring envelope (core.rcam.envelope,
robust to the identified N(c, c_cov) at 2 sigma) shrinks when the coefficients come from flight
without excitation."""

import pytest

from core.identification import identify_samples
from core.rcam.envelope import maneuvering_envelope
from core.rcam.truth.simulator import Simulator
from core.rcam.vgamma import vgamma_model
from core.scenario import load_scenario
from server.runtime import RuntimeConfig


@pytest.mark.slow
def test_robust_envelope_shrinks_without_excitation(rcam):
    """On the product's configuration: the server's 30 s identification window (RuntimeConfig) and
    the envelope's own 101 x 101 grid."""
    window_s = RuntimeConfig().identification_window_s
    excited = identify_samples(rcam, Simulator(load_scenario("nominal"), seed=0).record(window_s).sensors)
    # the same flight (3000 ft, 75 m/s) without the excitation
    quiet = identify_samples(
        rcam, Simulator(load_scenario("nominal"), seed=0, excitation=False).record(window_s).sensors
    )
    model = vgamma_model(rcam, c=excited.c)  # same point estimate: only the uncertainty differs
    safe = {
        name: int(maneuvering_envelope(model, sigma=cov, kappa=2.0).safe.sum())
        for name, cov in (("none", None), ("excited", excited.c_cov), ("quiet", quiet.c_cov))
    }
    print("safe-set grid points:", safe)
    assert safe["excited"] >= 0.97 * safe["none"]
    assert safe["quiet"] < 0.9 * safe["excited"]
