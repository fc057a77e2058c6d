"""Identification (seed 000 eq. 11-18, literature 1.3) on the 6-DOF truth: recovery of the effective
coefficients, the Table 1 bias the tail term explains, evidence, excitation, exactness of the closed
forms, on-line cost."""

import math
import time

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.stats import multivariate_normal

from core.identification import (
    IdentificationPrior,
    OnlineIdentifier,
    ProcessStats,
    block_stats,
    gaussian_posterior,
    identify_samples,
    log_posterior,
    map_estimate,
    process_stats,
    truth_fit,
)
from core.rcam.parameters import FORCE_COEFFICIENTS, IDENTIFIED_FORCE_COEFFICIENTS
from core.rcam.truth.rcam6dof import load_rcam6dof
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from core.sensors import SAMPLE_FIELDS
from tests.core.effective import normalised_error

COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}


@pytest.fixture(scope="module")
def nominal_60s():
    return Simulator(load_scenario("nominal"), seed=0).record(60.0)


@pytest.fixture(scope="module")
def nominal_result(rcam, nominal_60s):
    return identify_samples(rcam, nominal_60s.sensors)


def test_recovery_within_2_sigma_of_effective_coefficients(rcam, nominal_60s, nominal_result):
    rec = nominal_60s
    z = normalised_error(rcam, rec.truth, rec.CL, rec.CD, nominal_result)
    print("effective", dict(zip(IDENTIFIED_FORCE_COEFFICIENTS, truth_fit(rcam, rec.truth, rec.CL, rec.CD).round(5))))
    print("identified", dict(zip(IDENTIFIED_FORCE_COEFFICIENTS, nominal_result.theta.round(5))), "z", z)
    assert nominal_result.converged
    assert len(z) == 7 and all(abs(v) < 2.0 for v in z.values())  # all but CL_ih (i_h stays 0)


def test_the_tail_terms_recover_table1_and_the_rcam_tail(rcam, nominal_60s, nominal_result):
    """Table 1 = RCAM at zero tail incidence and zero pitch rate; the truth's lift adds the tail term
    CL_t = 0.763 (delta_e + 1.3 q l_t / V). With the tail's regressors the effective lift is Table 1's
    CL0, CLa (to their printed digits) and the tail's CL_de, CL_q are rcam_6dof.toml's; drag has no
    tail term, so its effective values are Table 1. The identification finds them within 2 sigma,
    where the reduced model [1, alpha] alone puts Table 1's CL0 many sigma away."""
    d = load_rcam6dof()
    rec = nominal_60s
    eff = truth_fit(rcam, rec.truth, rec.CL, rec.CD)
    k_t = d.value("tail_slope") * d.value("St") / d.value("S")
    np.testing.assert_allclose(eff[:5], rcam.c, atol=2e-4)
    np.testing.assert_allclose(eff[5:7], [k_t, k_t * d.value("tail_rate") * d.value("lt") / rcam.chord], rtol=1e-6)
    r = nominal_result
    assert np.all(np.abs(r.theta[:7] - eff[:7]) < 2 * r.theta_sigma[:7])
    a = rec.truth[:, COL["alpha_rad"]]
    reduced = np.linalg.lstsq(np.stack([np.ones_like(a), a], 1), rec.CL, rcond=None)[0]
    print(f"reduced-model CL0 {reduced[0]:.4f} against Table 1 {rcam.c[3]:.4f}, sigma {r.theta_sigma[3]:.4f}")
    assert abs(reduced[0] - rcam.c[3]) > 5 * r.theta_sigma[3]  # 8.9 sigma (seed 0)


def test_evidence_prefers_the_structure_with_cda2(rcam, nominal_60s, nominal_result):
    without = identify_samples(rcam, nominal_60s.sensors, c_free=[True, True, False, True, True, True, True, True])
    print(f"log evidence with CDa2 {nominal_result.log_evidence:.2f}, without {without.log_evidence:.2f}")
    assert nominal_result.log_evidence - without.log_evidence > 5.0  # Jeffreys: 'strong' is > log(10) ~ 2.3


def test_excitation_shrinks_the_posterior_5x(rcam, nominal_result):
    # the same flight (3000 ft, 75 m/s) without the excitation
    quiet = identify_samples(rcam, Simulator(load_scenario("nominal"), seed=0, excitation=False).record(60.0).sensors)
    ratio = quiet.c_sigma / nominal_result.c_sigma
    print("sigma ratio without/with excitation", dict(zip(FORCE_COEFFICIENTS, ratio.round(1), strict=True)))
    assert ratio[2] >= 5.0 and ratio[4] >= 5.0  # CDa2, CLa


def test_block_coordinate_map_equals_a_general_optimiser(rcam, nominal_60s):
    """Maximise the same log posterior (eq. 17) with scipy BFGS over c and the Cholesky factors of
    S and S_a: it finds the same c (to a small fraction of sigma) and no higher posterior."""
    b = block_stats(rcam, nominal_60s.sensors[:1001], 5)
    procs = [process_stats(b.state), process_stats(b.accel)]
    c0, L0 = IdentificationPrior().gaussian(rcam.theta)
    P = c0.size
    sol = map_estimate(procs, c0, L0)
    sigma = np.sqrt(np.diag(sol.cov))

    def unpack(z):
        S = []
        for k in range(2):
            L = np.array([[math.exp(z[P + 3 * k]), 0.0], [z[P + 1 + 3 * k], math.exp(z[P + 2 + 3 * k])]])
            S.append(L @ L.T)
        return z[:P], S

    def chol(S):
        L = np.linalg.cholesky(S)
        return [math.log(L[0, 0]), L[1, 0], math.log(L[1, 1])]

    scale = np.concatenate([sigma, np.ones(6)])
    z0 = np.concatenate([rcam.theta] + [chol(np.diag(p.n / np.diag(p.yy))) for p in procs])
    f = lambda w: -log_posterior(procs, *unpack(w * scale), c0, L0)  # noqa: E731
    res = minimize(f, z0 / scale, method="BFGS", options={"gtol": 1e-10, "maxiter": 20000})
    c_opt, _ = unpack(res.x * scale)
    assert np.all(np.abs(c_opt - sol.theta) < 0.1 * sigma)
    assert -res.fun <= log_posterior(procs, sol.theta, sol.precisions, c0, L0) + 1e-6
    assert sol.converged


def test_evidence_closed_form_equals_the_gaussian_marginal():
    """log p(y | S) with theta integrated out = log N(y; H m0, blockdiag(s_k S^-1) + H L0^-1 H^T)."""
    rng = np.random.default_rng(0)
    n, d, P = 7, 2, 3
    H = rng.normal(size=(n, d, P))
    y = rng.normal(size=(n, d))
    s = rng.uniform(0.5, 2.0, n)
    S = np.array([[2.0, 0.3], [0.3, 0.5]])
    m0, L0 = rng.normal(size=P), np.diag([0.5, 2.0, 1.0])
    w = 1 / s
    st = ProcessStats(
        HtH=np.einsum("b,bip,bjq->ijpq", w, H, H),
        Hty=np.einsum("b,bip,bj->ijp", w, H, y),
        yy=np.einsum("b,bi,bj->ij", w, y, y),
        n=n,
        sum_log_s=float(np.log(s).sum()),
    )
    _, _, log_ev = gaussian_posterior([st], [S], m0, L0)
    Hs = H.reshape(n * d, P)
    noise = np.kron(np.diag(s), np.linalg.inv(S))
    direct = multivariate_normal(Hs @ m0, noise + Hs @ np.linalg.inv(L0) @ Hs.T).logpdf(y.reshape(-1))
    assert log_ev == pytest.approx(direct, rel=1e-10)


def test_online_identifier_equals_batch_and_is_cheap(rcam, nominal_60s):
    samples = nominal_60s.sensors[:3000]
    online = OnlineIdentifier(rcam, window_s=30.0)
    t = time.process_time()  # CPU time of every thread (BLAS's too): host steal does not inflate it
    for row in samples:
        online.add(row)
    per_sample = (time.process_time() - t) / samples.shape[0]
    t = time.process_time()
    r = online.update()
    update_s = time.process_time() - t
    batch = identify_samples(rcam, samples)
    np.testing.assert_allclose(r.c, batch.c, rtol=1e-9)
    np.testing.assert_allclose(r.c_cov, batch.c_cov, rtol=1e-7)
    print(f"on-line: add {per_sample * 1e6:.0f} us/sample, update {update_s * 1e3:.1f} ms of CPU (30 s window, 100 Hz)")
    assert per_sample < 200e-6 and update_s < 0.1


def test_window_slides(rcam, nominal_60s):
    online = OnlineIdentifier(rcam, window_s=10.0)
    online.add_many(nominal_60s.sensors[:4000])
    r = online.update()
    assert r.window_s == pytest.approx(10.0, abs=0.06)
    assert r.n_samples == pytest.approx(1000, abs=5)
    ref = identify_samples(rcam, nominal_60s.sensors[2995:3996])  # the same 200 blocks of 5 pairs
    np.testing.assert_allclose(r.c, ref.c, rtol=1e-6)


def test_too_few_samples_is_a_clear_error(rcam, nominal_60s):
    online = OnlineIdentifier(rcam)
    online.add_many(nominal_60s.sensors[:8])
    with pytest.raises(ValueError, match="too few samples"):
        online.update()


def test_dropped_samples_are_skipped_not_propagated(rcam, nominal_60s):
    s = nominal_60s.sensors.copy()
    s[1000:1040, COL["alpha_rad"]] = np.nan
    r = identify_samples(rcam, s)
    assert np.isfinite(r.c).all() and r.n_samples < 6000 - 40


def test_moment_recovery_within_2_sigma_of_the_noise_free_fit(rcam, nominal_60s, nominal_result):
    """The moment vector m (eq. 10) against the same identification on the noise-free samples (the
    effective moment coefficients: RCAM about the CG, Cm0 ~ -0.55, not Table 1's -0.015, literature
    3.5). Cm_ih is not identifiable while i_h stays 0: it keeps its prior (rcam.toml) and sigma."""
    exact = identify_samples(rcam, nominal_60s.truth)
    r = nominal_result
    z = (r.m - exact.m) / r.m_sigma
    print("m", r.m.round(4), "effective", exact.m.round(4), "z", z.round(2))
    assert np.all(np.abs(z) < 2.0)
    assert r.m[4] == pytest.approx(rcam.m[4]) and r.m_sigma[4] == pytest.approx(abs(rcam.m[4]), rel=1e-3)
    assert exact.m[0] == pytest.approx(-0.55, abs=0.02)
