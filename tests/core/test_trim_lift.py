"""The trimmed lift polar (core.identification.trim_lift): its covariance propagation, the identified
polar against the RCAM 6-DOF's own trimmed lift, and a manoeuvre that is not a change."""

import math

import numpy as np
import pytest

from core.atmosphere import density_fast
from core.condition import AircraftCondition
from core.estimator.estimate import oracle_estimate
from core.identification import identify_samples, trim_elevator, trimmed_polar
from core.identification.online import change_times
from core.rcam.parameters import load_rcam
from core.rcam.truth.rcam6dof import trimmed_lift
from core.rcam.truth.simulator import ORACLE_LIFT_SPAN, Simulator, scenario_trimmed_lift
from core.scenario import load_scenario
from core.sensors import SAMPLE_FIELDS
from server.runtime import RuntimeConfig  # the server's settings

COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}
CONFIG = RuntimeConfig()


def test_covariance_is_the_first_order_propagation():
    """c_cov = J Sigma J^T with J the Jacobian of c(theta, m), against central differences."""
    rng = np.random.default_rng(0)
    theta = np.array([0.16, 0.5, 2.1, 1.07, 6.07, 0.76, 3.7, 1.6])
    m = np.array([-0.5, -2.7, -14.0, -2.9, -6.1, 0.0098])
    A, B = rng.normal(size=(8, 8)), rng.normal(size=(6, 6))
    theta_cov, m_cov = 1e-4 * A @ A.T, 1e-4 * B @ B.T
    cond = (math.radians(-3.0), 8.0)
    _, cov = trimmed_polar(theta, theta_cov, m, m_cov, *cond)

    def jacobian(f, x):
        h = 1e-6 * np.maximum(np.abs(x), 1.0)
        return np.stack([(f(x + h[k] * e) - f(x - h[k] * e)) / (2 * h[k]) for k, e in enumerate(np.eye(x.size))], 1)

    J = jacobian(lambda t: trimmed_polar(t, theta_cov, m, m_cov, *cond)[0], theta)
    K = jacobian(lambda mm: trimmed_polar(theta, theta_cov, mm, m_cov, *cond)[0], m)
    np.testing.assert_allclose(cov, J @ theta_cov @ J.T + K @ m_cov @ K.T, rtol=1e-6, atol=1e-12)
    # and the trimmed elevator zeroes eq. 10's moment at q = 0
    a = 0.07
    de = trim_elevator(m, a, *cond)
    assert m @ [1.0, a, 0.0, de, cond[0], cond[1]] == pytest.approx(0.0, abs=1e-12)


def _truth_trimmed_lift(condition: AircraftCondition, altitude_m: float, thrust_term: float) -> np.ndarray:
    """(CL0, CLa) of the 6-DOF's own lift along its trims (rcam6dof.trimmed_lift) at thrust_term."""
    tl = trimmed_lift(altitude_m, float(density_fast(np.array(altitude_m))), condition)
    return np.array([tl.CL0 + tl.k_T * thrust_term, tl.CLa])


def _thrust_term(sample: np.ndarray) -> float:
    V, T = sample[COL["tas_mps"]], sample[COL["thrust_N"]]
    qbar = 0.5 * float(density_fast(np.array(sample[COL["altitude_m"]]))) * V * V
    return float(T / (qbar * load_rcam().d_eng ** 2))


def test_identified_polar_is_the_truths_trimmed_lift(rcam):
    """60 s of nominal flight: the trimmed CL0, CLa lie within 2 sigma of the lift the 6-DOF trims
    to (Table 1's CL0, CLa hold the tail at zero elevator: 0.14 and 0.75 above it)."""
    rec = Simulator(load_scenario("nominal"), seed=0, rate_hz=CONFIG.sim_rate_hz).record(60.0)
    r = identify_samples(rcam, rec.sensors)
    truth = _truth_trimmed_lift(AircraftCondition(), 914.4, _thrust_term(rec.truth[-1]))
    z = (r.c[3:] - truth) / r.c_sigma[3:]
    print(
        f"trimmed CL0, CLa {r.c[3:].round(4)} +- {r.c_sigma[3:].round(4)}; the truth's {truth.round(4)}; z {z.round(2)}"
    )
    assert np.all(np.abs(z) < 2.0)
    assert rcam.c[3] - truth[0] > 0.1 and rcam.c[4] - truth[1] > 0.5


def test_alpha_protection_push_over_is_not_a_change(rcam):
    """icing_stall (seed 000 Sec. 4.1.2): at t = 45 s the stall angle drops to 8 deg and the alpha
    protection pushes the iced aircraft over and accelerates it from 130 to 185 kt. The airframe does
    not change, so the product's identifier (the server's window and update period) restarts nowhere
    after the icing ramp has ended (30 s), and its trimmed CLa stays with the truth's trimmed lift."""
    scenario = load_scenario("icing_stall")
    rec = Simulator(scenario, seed=0, rate_hz=CONFIG.sim_rate_hz).record(90.0)
    changes = change_times(rcam, rec.sensors, window_s=CONFIG.identification_window_s)
    print("restarts at", np.round(changes, 2))
    assert not [t for t in changes if t > 31.0]
    assert any(20.0 <= t <= 21.0 for t in changes)  # the ramp's start is found
    t = rec.sensors[:, COL["t_s"]]
    end = np.searchsorted(t, 80.0)
    r = identify_samples(rcam, rec.sensors[np.searchsorted(t, 50.0) : end])
    truth = _truth_trimmed_lift(AircraftCondition(lift_scale=0.8, drag_scale=1.2), 914.4, _thrust_term(rec.truth[end]))
    print(f"trimmed CLa after the push-over {r.c[4]:.3f} +- {r.c_sigma[4]:.3f}, the truth's {truth[1]:.3f}")
    assert abs(r.c[4] - truth[1]) < 2.0 * r.c_sigma[4]


def test_the_oracle_flies_the_truths_trimmed_lift(rcam):
    """Oracle mode (server/runtime.py, `sfe limits`): Table 1's drag scaled by the truth's condition
    and the 6-DOF's own lift along its trims at that condition (core.rcam.truth.simulator.OracleLift);
    its lift scale for the value database is that polar's factor over Table 1's (0.88 clean: Table 1
    holds the tail at zero elevator)."""
    lift = scenario_trimmed_lift(load_scenario("icing"))
    clean = lift.polar(AircraftCondition())
    np.testing.assert_allclose(clean, _truth_trimmed_lift(AircraftCondition(), 914.4, _level_thrust_term()), rtol=1e-9)
    iced = AircraftCondition(lift_scale=0.8, drag_scale=1.2)
    sweep = trimmed_lift(914.4, float(density_fast(np.array(914.4))), iced).polar
    np.testing.assert_allclose(lift.polar(iced), sweep, rtol=1e-9)
    # the iced truth trims to more lift than 0.8 times the clean polar (the higher drag's thrust and
    # the tail's share move the trim): measured CL0 1.65 %, CLa 0.65 % above, so the oracle's limits
    # would sit up to 0.5 deg too low on the flight path at alpha_max 8 deg with the clean one scaled
    assert sweep[0] > 1.015 * 0.8 * clean[0] and sweep[1] > 1.005 * 0.8 * clean[1]
    # between the lattice's nodes the bilinear blend is within 0.01 % of a sweep at the condition
    between = AircraftCondition(lift_scale=0.85, drag_scale=1.15)
    between_sweep = trimmed_lift(914.4, float(density_fast(np.array(914.4))), between).polar
    np.testing.assert_allclose(lift.polar(between), between_sweep, rtol=1e-4)
    est = oracle_estimate(rcam, iced, lift.polar(iced))
    np.testing.assert_allclose(est.c, [*(1.2 * rcam.c[:3]), *sweep])
    assert est.condition.lift_scale == pytest.approx(0.8 * 0.885 * 1.01, abs=0.01)
    assert est.condition.drag_scale == 1.2
    np.testing.assert_allclose(oracle_estimate(rcam, iced).c, [*(1.2 * rcam.c[:3]), *(0.8 * rcam.c[3:])])  # Table 1


def test_the_oracle_trims_over_the_value_databases_scale_span():
    """ORACLE_LIFT_SPAN is the span of the database's lift and drag scale nodes (core.rcam.database
    DEFAULT_LATTICE), kept as data beside OracleLift so that the truth simulator does not import the
    level-set solver; a lattice moved without it fails here."""
    from core.rcam.database import DEFAULT_LATTICE

    spans = tuple((min(DEFAULT_LATTICE[a]), max(DEFAULT_LATTICE[a])) for a in ("lift_scale", "drag_scale"))
    assert ORACLE_LIFT_SPAN == spans


def _level_thrust_term() -> float:
    tl = trimmed_lift(914.4, float(density_fast(np.array(914.4))), AircraftCondition())
    return tl.thrust_term
