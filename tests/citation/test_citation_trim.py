"""Citation II trim sets (seed 001 Sec. V.A, VI.A): solver checks, then N3, N4, N5, N8."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize

from core.citation.box_lsq import box_least_squares
from core.citation.dynamics import longitudinal_rates
from core.citation.model import citation_model
from core.citation.trim import lateral_trim_set, longitudinal_trim_envelope, trim_grid

DEG = np.pi / 180
# Table 4: trimmed (alpha, theta) [deg] per (Mach, altitude m)
TABLE4 = {
    (0.2, 0.0): (0.286, 5.73),
    (0.3, 0.0): (-0.286, 2.86),
    (0.4, 0.0): (-1.43, 0.0),
    (0.4, 5000.0): (-0.286, 2.86),
    (0.4, 10000.0): (0.286, 5.73),
}


@pytest.fixture(scope="module")
def envelopes():
    return {fc: longitudinal_trim_envelope(citation_model(0.0, *fc)) for fc in TABLE4}


def test_box_least_squares_matches_scipy_bvls():
    rng = np.random.default_rng(0)
    A, b = rng.normal(size=(300, 4, 3)), 3 * rng.normal(size=(300, 4))
    lo, hi = np.array([-1.0, -0.5, 0.0]), np.array([1.0, 0.5, 2.0])
    x, cost = box_least_squares(A, b, lo, hi)
    assert np.all((x >= lo - 1e-12) & (x <= hi + 1e-12))
    for i in range(0, 300, 7):
        ref = lsq_linear(A[i], b[i], bounds=(lo, hi), method="bvls", tol=1e-14)
        assert cost[i] == pytest.approx(2 * ref.cost, abs=1e-10)


def test_table2_grid():
    g = trim_grid(-14 * DEG, 14 * DEG, 0.01)
    assert len(g) == 49 and g[0] == pytest.approx(-14 * DEG) and g[-1] <= 14 * DEG
    assert len(trim_grid(-30 * DEG, 30 * DEG, 0.055)) == 20


def test_batched_trim_equals_a_pointwise_optimiser():
    """The batched bounded least squares gives the same eq. 19 minimum as a per-point optimiser
    (the paper's fminsearch replaced by Nelder-Mead on the same cost, controls clipped to the box)."""
    model = citation_model(0.0, 0.4, 0.0)
    alpha, theta = np.array([-6, -2, 1, 4]) * DEG, np.array([-15, 0, 5]) * DEG
    env = longitudinal_trim_envelope(model, alpha, theta)
    b, s = model.params.bounds, model.params.trim
    for i, th in enumerate(theta):
        for j, a in enumerate(alpha):
            T = env.thrust[i, j]

            def cost(u, a=a, th=th, T=T):
                f = np.clip(u[0], b.flap_min, b.flap_max)
                e = np.clip(u[1], b.elevator_min, b.elevator_max)
                Vd, ad, qd, td = longitudinal_rates(model, a, th, 0.0, T, f, e)
                return s.W_V * Vd**2 + s.W_alpha * ad**2 + s.W_q * qd**2 + s.W_theta * td**2

            ref = minimize(
                cost, [0.3, 0.0], method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-20, "maxiter": 4000}
            )
            ours = cost([env.flap[i, j], env.elevator[i, j]])
            assert ours <= ref.fun + 1e-12


def test_trimmed_points_are_equilibria(envelopes):
    env = envelopes[(0.4, 0.0)]
    A, TH = np.meshgrid(env.alpha, env.theta)
    model = citation_model(0.0, 0.4, 0.0)
    rates = longitudinal_rates(model, A, TH, 0.0, env.thrust, env.flap, env.elevator)
    for r in rates:
        assert np.abs(r[env.trimmed]).max() <= 1e-4
    b = model.params.bounds
    t = env.trimmed
    assert np.all((env.thrust[t] >= b.thrust_min) & (env.thrust[t] <= b.thrust_max))
    assert np.all((env.flap[t] >= b.flap_min) & (env.flap[t] <= b.flap_max + 1e-12))
    assert np.all((env.elevator[t] >= b.elevator_min) & (env.elevator[t] <= b.elevator_max))
    assert 50 < env.count < env.trimmed.size / 2


def test_N3_envelope_moves_up_with_altitude_and_down_with_mach(envelopes):
    """N3 / Figs. 12-13: higher alpha and theta with altitude at Mach 0.4, lower with Mach at sea level."""
    up = [envelopes[(0.4, h)].centroid() for h in (0.0, 5000.0, 10000.0)]
    down = [envelopes[(m, 0.0)].centroid() for m in (0.2, 0.3, 0.4)]
    for series, sign in ((up, 1), (down, -1)):
        a, t = np.array(series).T
        assert np.all(sign * np.diff(a) > 0) and np.all(sign * np.diff(t) > 0)


def test_N4_table4_pairs(envelopes):
    """N4 / Table 4. (i) Every pair the paper trims is trimmed by our model too (strict eq. 20, evaluated
    at the pair itself). (ii) The paper's equal pairs — M0.3 SL = M0.4 5000 m, M0.2 SL = M0.4 10000 m —
    are conditions of nearly equal dynamic pressure; our representative pairs (trimmed point nearest the
    envelope centroid) agree within one grid step for those too. (iii) Ours sit lower than the paper's at
    high dynamic pressure (M0.4 SL: -3.7/-7.9 deg against -1.43/0 deg) and higher at low (M0.2 SL:
    2.6/11.0 against 0.29/5.73): our derivatives are the flight-test/course set with CL0 = 0, CD0 = 0.04
    and an estimated flap slope, not the paper's Digital Datcom set (which has a positive CL0 and its
    own drag), and the paper does not say how it picked its pair inside the envelope; we take the centre."""
    for fc, (a, t) in TABLE4.items():
        one = longitudinal_trim_envelope(citation_model(0.0, *fc), alpha=[a * DEG], theta=[t * DEG])
        assert one.trimmed[0, 0], fc
    s = envelopes[(0.4, 0.0)]
    da, dt = s.alpha[1] - s.alpha[0], s.theta[1] - s.theta[0]
    for fc1, fc2 in (((0.3, 0.0), (0.4, 5000.0)), ((0.2, 0.0), (0.4, 10000.0))):
        r1, r2 = envelopes[fc1].representative(), envelopes[fc2].representative()
        assert abs(r1[0] - r2[0]) <= da + 1e-12 and abs(r1[1] - r2[1]) <= dt + 1e-12
    rep = {fc: np.degrees(e.representative()) for fc, e in envelopes.items()}
    assert rep[(0.4, 0.0)][0] < TABLE4[(0.4, 0.0)][0] and rep[(0.2, 0.0)][0] > TABLE4[(0.2, 0.0)][0]


def test_N5_total_loss_pseudo_trim_is_much_smaller():
    """N5 / Fig. 15: even with the relaxed eq. 21 the 100 % envelope is tiny. At Mach 0.4 sea level ours
    is empty (the paper's is small but not empty): without elevator, pitch balance fixes the thrust at
    qbar S c Cm(alpha) / r_z, and with our tail-off Cm (Cm0 ~ 0, Cmalpha +0.07) the alpha that balances a
    thrust inside its bounds lifts far more than the weight. At lower dynamic pressure (Mach 0.4,
    10000 m) a small pseudo-trim set exists, and it shows the paper's trend: the aircraft accelerates
    pitched down and decelerates pitched up."""
    nominal = longitudinal_trim_envelope(citation_model(0.0, 0.4, 0.0))
    total = longitudinal_trim_envelope(citation_model(100.0, 0.4, 0.0))
    assert total.pseudo and not nominal.pseudo
    assert (nominal.count, total.count) == (107, 0)
    nominal_hi = longitudinal_trim_envelope(citation_model(0.0, 0.4, 10000.0))
    hi = longitudinal_trim_envelope(citation_model(100.0, 0.4, 10000.0))
    assert (nominal_hi.count, hi.count) == (105, 18)  # README: 18 points vs 105
    A, TH = np.meshgrid(hi.alpha, hi.theta)
    vdot, theta = hi.Vdot[hi.trimmed], TH[hi.trimmed]
    assert np.corrcoef(theta, vdot)[0, 1] < -0.9
    assert vdot[theta == theta.min()].min() > 0 and vdot[theta == theta.max()].max() < 0


@pytest.fixture(scope="module")
def lateral_sets(envelopes):
    a, t = envelopes[(0.4, 0.0)].representative()
    return {x: lateral_trim_set(citation_model(x, 0.4, 0.0), a, t) for x in (0, 25, 40, 50, 60, 75, 100)}


def test_N8_beta_trim_set_nearly_unchanged(lateral_sets):
    """N8 / Fig. 22: the sideslip trim set hardly changes with partial loss (rudder power and the
    side force due to sideslip fall together). README: -1.15 / +1.26 deg at 0 and 25 %, -1.55 / +1.26
    at 40 %, -1.55 / +1.66 deg at 50-75 %: each edge moves by at most one Table 5 grid step (0.4 deg).
    At 100 % no rudder is left and Cl = Cn = 0 cannot both be met by the aileron: only beta ~ 0 could
    trim and that is not a grid point of Table 5."""
    expected = {
        0: (-1.15, 1.26),
        25: (-1.15, 1.26),
        40: (-1.55, 1.26),
        50: (-1.55, 1.66),
        60: (-1.55, 1.66),
        75: (-1.55, 1.66),
    }
    for x, edges in expected.items():
        np.testing.assert_allclose(np.degrees(lateral_sets[x].beta_range()), edges, atol=0.005, err_msg=str(x))
    step = np.degrees(np.diff(lateral_sets[0].beta[:2]))[0]
    assert step == pytest.approx(0.4, abs=0.005)
    assert lateral_sets[100].count == 0


def test_N8_rudder_reverses_near_50_percent(lateral_sets):
    """N8 / Fig. 24: the trim rudder for a given sideslip changes sign near 50 % loss (Cnbeta does)."""

    def rudder_slope(s):
        t = s.trimmed
        return np.polyfit(s.beta[t], s.rudder[t], 1)[0]

    slopes = {x: rudder_slope(s) for x, s in lateral_sets.items() if x < 100}
    assert slopes[0] > 0 and slopes[25] > 0 and slopes[40] > 0
    assert slopes[60] < 0 and slopes[75] < 0
    assert abs(slopes[50]) < 0.1 * slopes[0]


def test_lateral_trimmed_points_meet_eq27(lateral_sets):
    s = lateral_sets[0]
    t = s.trimmed
    assert np.abs(s.pdot[t]).max() <= 1e-4 and np.abs(s.rdot[t]).max() <= 1e-4
    assert np.abs(s.betadot[t]).max() <= 5e-3 and np.abs(s.Vdot[t]).max() <= 1e-4
