"""Coarse envelopes for identified estimates (core/estimator/envelope_manager.py, issue 16): solved
robust to the posterior's ellipsoid widened by COARSE_WIDENING, one stays current for a later
estimate whose own ellipsoid lies inside (`CoarseFor.covers`). What shows that this is honest: the
covered later posterior's own coarse envelope contains the shown one cell for cell, and where the
test says no (the posterior widened), the shown envelope does leave it."""

from __future__ import annotations

import time

import numpy as np
import pytest

from core.condition import AircraftCondition
from core.estimator.envelope_manager import (
    COARSE_WIDENING,
    ROBUST_KAPPA,
    CoarseFor,
    EnvelopeManager,
    EnvelopeRequest,
    ellipsoid_within,
)
from core.estimator.estimate import estimate_model, identified_estimate
from core.identification import OnlineIdentifier
from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, coarse_envelope
from core.rcam.parameters import load_rcam
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario


@pytest.fixture(scope="module")
def posteriors():
    """The server's identification every 0.5 s over the first 7 s of a nominal flight (seed 3: its
    posterior widens between 5.5 and 6.5 s, the case the containment test must refuse)."""
    params = load_rcam()
    sim, ident, out = Simulator(load_scenario("nominal"), seed=3), OnlineIdentifier(params), {}
    for k in range(1, 15):
        ident.add_many(sim.record(0.5).sensors)
        if k >= 2:
            out[k * 0.5] = ident.update()
    return params, sim.truth().altitude_m, out


def request(params, altitude_m, result) -> EnvelopeRequest:
    est = identified_estimate(params, AircraftCondition(), result)
    return EnvelopeRequest(
        model=estimate_model(params, est, altitude_m),
        condition=est.condition,
        phi=0.0,
        beta=0.0,
        sigma=est.sigma,
        altitude_m=altitude_m,
    )


def test_ellipsoid_within_is_a_sufficient_test():
    """Where it says inside, every sampled boundary point of the inner ellipsoid is inside the outer;
    a set contains itself and not a wider or shifted copy of itself; a singular outer holds nothing."""
    rng = np.random.default_rng(0)
    said_inside = 0
    for _ in range(300):
        a, b = rng.normal(size=(5, 5)), rng.normal(size=(5, 5))
        base = a @ a.T + 0.1 * np.eye(5)
        cov_out, cov_in = COARSE_WIDENING**2 * base, rng.uniform(0.2, 1.5) * base + 0.05 * b @ b.T
        c_out = rng.normal(size=5)
        c_in = c_out + rng.uniform(0.0, 1.5) * np.linalg.cholesky(base) @ rng.normal(size=5)
        if not ellipsoid_within(c_in, cov_in, c_out, cov_out, ROBUST_KAPPA):
            continue
        said_inside += 1
        u = rng.normal(size=(2000, 5))
        points = c_in + ROBUST_KAPPA * (np.linalg.cholesky(cov_in) @ (u / np.linalg.norm(u, axis=1)[:, None]).T).T
        d = points - c_out
        assert np.einsum("ij,ij->i", d, np.linalg.solve(cov_out, d.T).T).max() <= ROBUST_KAPPA**2 * (1 + 1e-9)
    assert 20 <= said_inside <= 280  # both answers exercised
    cov, c = np.diag([1.0, 2.0, 3.0, 4.0, 5.0]), np.ones(5)
    assert ellipsoid_within(c, cov, c, cov, ROBUST_KAPPA)
    assert not ellipsoid_within(c, 1.01 * cov, c, cov, ROBUST_KAPPA)
    assert ellipsoid_within(c + [0.9, 0, 0, 0, 0], cov, c, COARSE_WIDENING**2 * cov, ROBUST_KAPPA)
    assert not ellipsoid_within(c + [2.1, 0, 0, 0, 0], cov, c, COARSE_WIDENING**2 * cov, ROBUST_KAPPA)
    assert not ellipsoid_within(c, cov, c, np.diag([1.0, 2.0, 3.0, 4.0, 0.0]), ROBUST_KAPPA)


@pytest.mark.parametrize("earlier, later", [(4.0, 5.0), (4.5, 5.5), (5.0, 5.5), (5.5, 6.5)])
def test_a_covered_posterior_has_the_shown_envelope_inside_its_own(posteriors, earlier, later):
    """The coarse envelope solved for the estimate at `earlier` s (widened) against the later
    estimate's own coarse envelope: where `covers` says it applies, no safe, forward or backward cell
    lies outside the later one's (measured: 0 of 290-332 safe cells); at 5.5 -> 6.5 s the posterior
    widens, `covers` says no, and 31 cells would have been outside."""
    params, altitude_m, results = posteriors
    before, now = request(params, altitude_m, results[earlier]), request(params, altitude_m, results[later])
    shown_for = CoarseFor.of(before)
    shown = coarse_envelope(before.model, sigma=shown_for.cov)
    own = coarse_envelope(now.model, sigma=now.sigma)
    outside = {k: int((getattr(shown, k) & ~getattr(own, k)).sum()) for k in ("safe", "forward", "backward")}
    print(f"{earlier} -> {later} s: covers {shown_for.covers(now)}, shown {shown.safe.sum()} cells, outside {outside}")
    if shown_for.covers(now):
        assert outside == {"safe": 0, "forward": 0, "backward": 0}
    else:
        assert (earlier, later) == (5.5, 6.5) and outside["safe"] > 10


def test_manager_keeps_a_covered_coarse_envelope_and_solves_for_one_it_does_not_cover(posteriors):
    """The envelope manager's coarse worker (no database, exact solves not started): the envelope
    solved for the 5.0 s estimate is current (age 0) for the 5.5 s one, which it covers, and not for
    the 6.5 s one, whose age grows until its own solve is shown."""
    params, altitude_m, results = posteriors
    first, covered, wider = (request(params, altitude_m, results[t]) for t in (5.0, 5.5, 6.5))
    assert CoarseFor.of(first).covers(covered) and not CoarseFor.of(covered).covers(wider)
    manager = EnvelopeManager(None, DEFAULT_V, DEFAULT_GAMMA, 5.0, exact=True)
    manager.start_coarse()
    try:
        deadline = time.monotonic() + 120.0
        while manager.shown is None and time.monotonic() < deadline:
            manager.update(first, time.monotonic())
            time.sleep(0.05)
        assert manager.shown is not None and manager.shown.source == "coarse"
        now = time.monotonic()
        manager.update(covered, now)
        assert manager.view(now + 0.5).age_s == pytest.approx(0.5)  # matched at `now`
        manager.update(covered, now + 0.5)
        assert manager.view(now + 0.5).age_s == 0.0
        manager.update(wider, now + 1.0)
        assert manager.view(now + 1.0).age_s == pytest.approx(0.5)  # last matched at now + 0.5
        while not manager.shown.applies(wider) and time.monotonic() < deadline:
            manager.update(wider, time.monotonic())
            time.sleep(0.05)
        assert manager.shown.applies(wider) and manager.view(time.monotonic()).age_s < 0.2
    finally:
        manager.stop()
