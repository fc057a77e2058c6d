"""The envelope cache key (core/estimator/envelope_manager.EnvelopeRequest.key) holds the posterior's
width: a narrowing posterior must replace the more conservative envelope, a steady one keep it."""

import numpy as np

from core.condition import AircraftCondition
from core.estimator.envelope_manager import EnvelopeRequest
from core.rcam.database import robust_scale_margins
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model


def _request(sigma) -> EnvelopeRequest:
    cond = AircraftCondition()
    return EnvelopeRequest(
        model=vgamma_model(load_rcam(), cond), condition=cond, phi=0.0, beta=0.0, sigma=sigma, altitude_m=900.0
    )


def test_the_key_follows_the_robust_margins_at_their_resolution():
    # the steady 30 s window's force sigma (tests/core/test_ident_change.py: CD0 .. CLa)
    steady = np.diag([0.0035, 0.078, 0.432, 0.0028, 0.0314]) ** 2
    margins = robust_scale_margins(_request(steady).model, steady)
    # without the posterior's CDa-CDa2 correlation the drag margin is wider than the product's 0.03
    assert 0.005 < margins[0] < 0.01 and 0.1 < margins[1] < 0.2
    assert _request(steady).key != _request(None).key
    # a posterior 3x wider (a window 9x shorter, after a change) is another envelope, exact and coarse
    assert _request(9.0 * steady).key != _request(steady).key
    assert _request(9.0 * steady).coarse_key != _request(steady).coarse_key
    # a drift of sigma by 2 % (updates of a steady window) moves the drag margin by 0.003, under the
    # 0.005 step: at most one boundary crossed, two envelopes where every update would re-solve
    keys = {_request(s**2 * steady).key for s in np.linspace(1.0, 1.02, 21)}
    assert len(keys) <= 2
