"""Manoeuvring envelope of seed 000 Sec. 4.1.2 / Fig. 9 (L10) and the robust sets (issue 3)."""

from dataclasses import replace

import numpy as np
import pytest
from scipy import ndimage

from core.rcam.envelope import ENVELOPE_SETTINGS, maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model
from core.scenario import condition_at, load_scenario


def model_of(name):
    return vgamma_model(load_rcam(), condition_at(load_scenario(name)))


@pytest.fixture(scope="module")
def envelopes():
    return {name: maneuvering_envelope(model_of(name)) for name in ("nominal", "icing", "icing_stall")}


def _centroid(env, mask):
    V, G = np.meshgrid(env.V, env.gamma)
    return V[mask].mean(), G[mask].mean()


def test_L10_icing_shifts_safe_envelope_to_higher_speed_and_lower_gamma(envelopes):
    nom, ice = envelopes["nominal"], envelopes["icing"]
    v_nom, g_nom = _centroid(nom, nom.safe)
    v_ice, g_ice = _centroid(ice, ice.safe)
    assert v_ice > v_nom + 3.0
    assert g_ice < g_nom - np.radians(0.5)
    V = np.broadcast_to(nom.V, nom.safe.shape)
    assert V[ice.safe].min() > V[nom.safe].min() + 3.0
    assert V[ice.safe].max() > V[nom.safe].max() + 3.0


def test_L10_alpha_max_8deg_shrinks_safe_envelope_most_at_low_speed(envelopes):
    """README (L9/L10): on the product's 101^2 grid (1.05 m/s between nodes) the iced safe envelope
    spans 50.25-103.8 m/s; alpha_max 8 deg raises its minimum to 58.65 m/s and keeps its maximum."""
    ice, stall = envelopes["icing"], envelopes["icing_stall"]
    assert stall.safe.sum() < 0.85 * ice.safe.sum()
    V = np.broadcast_to(ice.V, ice.safe.shape)
    for env, (v_min, v_max) in ((ice, (50.25, 103.8)), (stall, (58.65, 103.8))):
        assert V[env.safe].min() == pytest.approx(v_min, abs=0.01)
        assert V[env.safe].max() == pytest.approx(v_max, abs=0.01)
    lost = ice.safe & ~stall.safe
    middle = 0.5 * (V[ice.safe].min() + V[ice.safe].max())
    assert lost[V < middle].sum() > 5 * lost[V >= middle].sum()
    assert V[stall.safe].min() - V[ice.safe].min() > 3 * abs(V[stall.safe].max() - V[ice.safe].max())


@pytest.mark.parametrize("name", ["nominal", "icing", "icing_stall"])
def test_L10_backward_set_extends_beyond_trim_and_safe_contains_target(envelopes, name):
    env = envelopes[name]
    assert np.all(env.safe[env.target])
    assert np.all(env.target <= env.trim)  # the rectangle is inscribed
    assert (env.backward & ~env.trim).sum() > 2 * env.trim.sum()
    assert np.all(env.safe == (env.forward & env.backward))
    # the sets are the 5 s tubes' last snapshots, and the tubes still grew in L10's last output interval
    assert env.source == "exact"
    for tube, mask in ((env.backward_tube, env.backward), (env.forward_tube, env.forward)):
        assert np.array_equal(tube.final <= 0, mask)
        assert (tube.values[-1] <= 0).sum() > (tube.values[-2] <= 0).sum()


def test_trim_target_contains_rectangle_target():
    model = model_of("icing")
    rect = maneuvering_envelope(model)
    trim = maneuvering_envelope(model, target="trim")
    assert np.all(trim.target == trim.trim)
    assert np.all(rect.backward <= trim.backward) and np.all(rect.forward <= trim.forward)


@pytest.mark.parametrize("name", ["nominal", "icing_stall"])
def test_product_time_stepping_gives_the_values_of_rk3_at_cfl_0_75(name):
    """The product steps with TVD-RK2 at CFL 1.2 (core/rcam/envelope.py), 2 stages per step against
    3 at 1.6 times the steps for TVD-RK3 at hj_reachability's CFL 0.75: on every cell (no band,
    whose frozen cells are a matter of their own, below) the same masks and values within
    measured 3e-4 (nominal) and 5e-4 (alpha_max 8 deg)."""
    every_cell = replace(ENVELOPE_SETTINGS, band_cells=0)
    careful = maneuvering_envelope(model_of(name), settings=replace(every_cell, order=3, cfl=0.75))
    fast = maneuvering_envelope(model_of(name), settings=every_cell)
    assert ENVELOPE_SETTINGS.order == 2
    assert careful.backward_tube.steps > 1.5 * fast.backward_tube.steps
    for kind in ("backward", "forward"):
        assert np.array_equal(getattr(careful, kind), getattr(fast, kind)), kind
        assert np.abs(getattr(careful, f"{kind}_value") - getattr(fast, f"{kind}_value")).max() < 2e-3, kind


@pytest.mark.parametrize(
    "name,phi_deg,robust", [("nominal", 0.0, False), ("icing_stall", 0.0, False), ("icing", 30.0, True)]
)
def test_narrow_band_masks_match_the_full_grid_solve(name, phi_deg, robust):
    """The product's 9-cell band (hj/band.py) against updating every cell: measured 0-2 differing
    cells per set over nominal, icing, alpha_max 8 deg, bank 30/45 deg and robust conditions, with
    30-42 % fewer steps (the band's CFL bound instead of the high-speed corner's)."""
    sigma = _coefficient_covariance(0.05) if robust else None
    kwargs = dict(phi=np.radians(phi_deg), sigma=sigma)
    full = maneuvering_envelope(model_of(name), settings=replace(ENVELOPE_SETTINGS, band_cells=0), **kwargs)
    banded = maneuvering_envelope(model_of(name), **kwargs)
    assert ENVELOPE_SETTINGS.band_cells == 9
    for kind in ("backward", "forward", "safe"):
        differ = int((getattr(full, kind) != getattr(banded, kind)).sum())
        assert differ <= 4, (kind, differ)
    assert banded.backward_tube.steps < 0.7 * full.backward_tube.steps


def test_float32_product_solve_equals_float64(envelopes):
    """The product solves in float32 (every kernel constant typed, core/hj/derivatives.py): the
    same masks as float64, and within 3 cells of the front, where the masks are decided, values
    within measured 8e-7. Further out, in cells the band has frozen at the domain's gamma edge,
    the two-stage RK2 carries the rounding difference up to measured 3.5e-3 (RK3: 1e-6); no mask
    reads them (frozen cells never change sign, hj/band.py)."""
    assert ENVELOPE_SETTINGS.dtype == "float32"
    single = envelopes["icing"]
    double = maneuvering_envelope(model_of("icing"), settings=replace(ENVELOPE_SETTINGS, dtype="float64"))
    for kind in ("backward", "forward", "safe"):
        assert np.array_equal(getattr(single, kind), getattr(double, kind)), kind
    for kind in ("backward", "forward"):
        mask = getattr(single, kind)
        near_front = ndimage.binary_dilation(mask ^ ndimage.binary_erosion(mask), iterations=3)
        difference = np.abs(getattr(single, f"{kind}_value") - getattr(double, f"{kind}_value"))
        assert difference[near_front].max() < 1e-5, kind
        assert difference.max() < 1e-2, kind


def _coefficient_covariance(scale):
    """Diagonal covariance with standard deviations `scale` times |c| (an identification result)."""
    c = load_rcam().c
    return np.diag((scale * np.abs(c)) ** 2)


@pytest.mark.parametrize("robust", [False, True])
def test_all_cores_pair_equals_the_side_by_side_pair(envelopes, robust):
    """The server's worker runs each tube on all cores (parallel kernel), `sfe envelope` the two
    side by side on the ahead-of-time serial kernels: the same values, bit for bit (rows are split
    between threads, the vectorised loop inside a row is the same)."""
    sigma = np.diag([1e-4, 4e-4, 1e-3, 1e-4, 4e-3]) if robust else None
    side = envelopes["icing"] if not robust else maneuvering_envelope(model_of("icing"), sigma=sigma)
    every = maneuvering_envelope(model_of("icing"), sigma=sigma, all_cores=True)
    for name in ("forward_value", "backward_value"):
        assert np.array_equal(getattr(every, name), getattr(side, name)), name
    assert every.safe.sum() > 500


def test_robust_sigma_zero_equals_nominal(envelopes):
    nominal = envelopes["icing"]
    zero = maneuvering_envelope(model_of("icing"), sigma=np.zeros((5, 5)), kappa=2.0)
    assert np.array_equal(zero.backward, nominal.backward) and np.array_equal(zero.forward, nominal.forward)
    np.testing.assert_allclose(zero.backward_value, nominal.backward_value, atol=1e-6)
    np.testing.assert_allclose(zero.forward_value, nominal.forward_value, atol=1e-6)


def test_robust_sets_shrink_monotonically_with_sigma(envelopes):
    model = model_of("icing")
    previous = envelopes["icing"]
    sizes = []
    for scale in (0.02, 0.05, 0.1):
        robust = maneuvering_envelope(model, sigma=_coefficient_covariance(scale), kappa=2.0)
        for key in ("backward", "forward", "safe"):
            assert np.all(getattr(robust, key) <= getattr(previous, key)), (scale, key)
        sizes.append(robust.safe.sum())
        previous = robust
    assert sizes[-1] < 0.9 * envelopes["icing"].safe.sum()  # the uncertainty does bite


def test_bad_arguments_name_the_field():
    model = model_of("nominal")
    with pytest.raises(ValueError, match="target"):
        maneuvering_envelope(model, target="circle")
    with pytest.raises(ValueError, match="sigma"):
        maneuvering_envelope(model, sigma=np.eye(3))
    with pytest.raises(ValueError, match="horizon_s"):
        maneuvering_envelope(model, horizon_s=-1.0)


@pytest.mark.parametrize("robust", [False, True])
def test_dissipation_bounds_cover_every_input_and_coefficient(robust):
    """The Lax-Friedrichs bounds a_i(x) >= |f_i(x, T, alpha, c)| for every thrust, alpha in its bounds
    and c in the kappa-ellipsoid (eq. 9 from core.rcam.vgamma, not the Hamiltonian's own algebra); the
    nominal bounds are attained (they are exact, the robust ones carry a 5 % margin)."""
    from core.hj import Grid
    from core.rcam.hamiltonian import dissipation_bounds, hamiltonian_params
    from core.rcam.vgamma import dynamics

    model = model_of("icing")
    phi, beta, kappa = 0.4, 0.03, 2.0
    sigma = _coefficient_covariance(0.05) if robust else None
    grid = Grid((-0.4, 45.0), (0.4, 150.0), (9, 11))
    gamma, V = grid.states()
    bounds = dissipation_bounds(hamiltonian_params(model, phi, beta, sigma, kappa), (gamma, V))
    rng = np.random.default_rng(3)
    worst = np.zeros_like(bounds)
    directions = rng.normal(size=(64, 5)) if robust else np.zeros((1, 5))
    for d in directions:
        c = model.c.copy()
        if robust:  # a point on the ellipsoid's surface: c_hat + kappa L d / |d|, Sigma = L L^T
            c = c + kappa * np.linalg.cholesky(sigma) @ (d / np.linalg.norm(d))
        for T in (model.T_min, model.T_max):
            for alpha in np.linspace(model.alpha_min, model.alpha_max, 41):
                vdot, gdot = dynamics(model, V, gamma, T, alpha, phi, beta, c)
                worst = np.maximum(worst, np.abs(np.stack([gdot, vdot])))
    assert np.all(worst <= bounds * (1 + 1e-12))
    if not robust:
        np.testing.assert_allclose(worst, bounds, rtol=1e-3)
