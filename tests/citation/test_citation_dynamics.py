"""Seed 001 eq. 18, 22-25, 28-30 as vectorised functions: consistency of the reduced forms."""

import itertools

import numpy as np
import pytest

from core.citation.dynamics import (
    clipped_thrust,
    lateral_affine,
    lateral_optimal_rudder,
    lateral_rates,
    lateral_target,
    lateral_thrust_for_constant_speed,
    level_wings_aileron,
    longitudinal_affine,
    longitudinal_optimal_inputs,
    longitudinal_rates,
    longitudinal_target,
    thrust_for_constant_speed,
)
from core.citation.model import citation_model


@pytest.fixture(scope="module", params=[0.0, 50.0, 100.0])
def model(request):
    return citation_model(request.param, 0.4, 0.0)


def _grid():
    rng = np.random.default_rng(1)
    return (rng.uniform(-0.3, 0.3, (7, 5)), rng.uniform(-0.7, 0.7, (7, 5)), rng.uniform(-0.8, 0.8, (7, 5)))


def test_constant_speed_thrust_zeroes_vdot(model):
    alpha, theta, q = _grid()
    T = thrust_for_constant_speed(model, alpha, theta)
    Vd, *_ = longitudinal_rates(model, alpha, theta, q, T, 0.1, 0.05)
    assert np.abs(Vd).max() < 1e-10


def test_longitudinal_affine_matches_eq18(model):
    alpha, theta, q = _grid()
    drift, gain = longitudinal_affine(model, alpha, theta, q)
    assert drift.shape == (3, 7, 5) and gain.shape == (3, 2, 7, 5)
    flap, elev = 0.3 + 0 * alpha, -0.1 + 0 * alpha
    T = clipped_thrust(model, thrust_for_constant_speed(model, alpha, theta))
    _, ad, qd, td = longitudinal_rates(model, alpha, theta, q, T, flap, elev)
    f = drift + gain[:, 0] * flap + gain[:, 1] * elev
    np.testing.assert_allclose(f, np.stack([ad, td, qd]), atol=1e-12)


def test_eq24_inputs_extremise_the_hamiltonian(model):
    """Bang-bang inputs against brute force over the box corners."""
    alpha, theta, q = _grid()
    _, gain = longitudinal_affine(model, alpha, theta, q)
    costate = np.random.default_rng(2).normal(size=(3,) + alpha.shape)
    b = model.params.bounds
    for maximise in (False, True):
        uf, ue = longitudinal_optimal_inputs(model, gain, costate, maximise)

        def h(f, e):
            return np.einsum("i...,i...->...", costate, gain[:, 0] * f + gain[:, 1] * e)

        best = h(uf, ue)
        for f, e in itertools.product((b.flap_min, b.flap_max), (b.elevator_min, b.elevator_max)):
            assert np.all(best >= h(f, e) - 1e-12) if maximise else np.all(best <= h(f, e) + 1e-12)


def test_lateral_affine_keeps_wings_level_and_matches_eq25(model):
    alpha, theta = 0.02, 0.05
    beta, r = np.meshgrid(np.linspace(-0.3, 0.3, 9), np.linspace(-0.5, 0.5, 4))
    drift, gain = lateral_affine(model, alpha, theta, beta, r)
    rudder = 0.2
    da = level_wings_aileron(model, alpha, beta, r, rudder)
    T = clipped_thrust(model, lateral_thrust_for_constant_speed(model, alpha, theta, beta))
    zero = 0 * beta
    _, bd, pd, rd, _ = lateral_rates(model, alpha, theta, beta, zero, r, zero, T, da, rudder)
    assert np.abs(pd).max() < 1e-9
    np.testing.assert_allclose(drift + gain * rudder, np.stack([bd, rd]), atol=1e-12)
    costate = np.stack([np.ones_like(beta), -np.ones_like(beta)])
    u = lateral_optimal_rudder(model, gain, costate)
    hu = np.sum(costate * gain, axis=0) * u
    b = model.params.bounds
    assert np.all(
        hu <= np.minimum(np.sum(costate * gain, 0) * b.rudder_min, np.sum(costate * gain, 0) * b.rudder_max) + 1e-12
    )


def test_targets_eq22_eq28_signs():
    box3 = ((-0.1, 0.1), (-0.2, 0.2), (-0.01, 0.01))
    assert longitudinal_target(0.0, 0.0, 0.0, box3) == pytest.approx(0.01)
    assert longitudinal_target(0.15, 0.0, 0.0, box3) < 0
    assert lateral_target(0.0, 0.0, ((-0.05, 0.05), (-0.01, 0.01))) == pytest.approx(0.01)
    assert lateral_target(0.06, 0.0, ((-0.05, 0.05), (-0.01, 0.01))) < 0


def test_total_loss_has_no_elevator_authority():
    model = citation_model(100.0, 0.4, 0.0)
    _, gain = longitudinal_affine(model, np.zeros(3), np.zeros(3), np.zeros(3))
    assert np.all(gain[:, 1] == 0.0) and np.all(gain[0, 0] < 0.0)
