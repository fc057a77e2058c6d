"""The sensed state (core/estimator/air_data.py): noise filtered, a bias passed through, a dropout held;
the air-data monitor's alerts."""

import math
from types import SimpleNamespace

import numpy as np

from core.estimator.air_data import AIRSPEED_SUSPECT, SENSORS_HELD, AirData, AirDataSettings
from core.sensors import SAMPLE_FIELDS

RATE_HZ = 100.0
TRUTH = {
    "tas_mps": 75.0,
    "alpha_rad": 0.05,
    "beta_rad": 0.0,
    "phi_rad": 0.1,
    "theta_rad": 0.05,
    "psi_rad": 1.0,
    "gamma_rad": 0.02,
    "altitude_m": 914.4,
}
NOISE = {
    "tas_mps": 0.5,
    "alpha_rad": math.radians(0.03),
    "phi_rad": math.radians(0.05),
    "gamma_rad": math.radians(0.1),
    "altitude_m": 1.0,
}
T_FLIGHT = SimpleNamespace(ground_contact=False, modes=None)


def samples(n: int, rng, bias_tas: float = 0.0, dropout: slice | None = None) -> np.ndarray:
    rows = np.zeros((n, len(SAMPLE_FIELDS)))
    rows[:, 0] = np.arange(n) / RATE_HZ
    for name, value in TRUTH.items():
        i = SAMPLE_FIELDS.index(name)
        rows[:, i] = value + NOISE.get(name, 0.0) * rng.standard_normal(n)
    rows[:, SAMPLE_FIELDS.index("tas_mps")] += bias_tas
    if dropout is not None:
        rows[dropout, SAMPLE_FIELDS.index("tas_mps")] = np.nan
    return rows


def sensed_series(rows: np.ndarray) -> tuple[AirData, list]:
    air = AirData()
    out = []
    for row in rows:
        air.update(row)
        out.append(air.state(T_FLIGHT))
    return air, out


def test_noise_is_filtered_to_the_low_pass_factor():
    _, states = sensed_series(samples(3000, np.random.default_rng(1)))
    v = np.array([s.tas_mps for s in states[500:]])
    # first-order low-pass, tau = 0.2 s at 100 Hz: sigma * sqrt(dt / (2 tau + dt)) = 0.5 * 0.156
    assert abs(v.mean() - 75.0) < 0.02
    assert 0.06 < v.std() < 0.10
    assert abs(np.mean([s.vs_mps for s in states[500:]]) - 75.0 * math.sin(0.02)) < 0.01


def test_bias_reaches_the_sensed_state():
    _, states = sensed_series(samples(1000, np.random.default_rng(2), bias_tas=5.0))
    assert abs(np.mean([s.tas_mps for s in states[500:]]) - 80.0) < 0.03
    assert abs(states[-1].phi_rad - 0.1) < math.radians(0.05)


def test_dropout_holds_the_last_value_and_is_flagged():
    rows = samples(1000, np.random.default_rng(3), dropout=slice(600, 800))
    air = AirData()
    for row in rows[:600]:
        air.update(row)
    before = air.state(T_FLIGHT).tas_mps
    for row in rows[600:700]:
        air.update(row)
    held = air.state(T_FLIGHT)
    assert held.tas_mps == before and held.held == ("airspeed",)
    for row in rows[700:]:
        air.update(row)
    assert air.held == () and air.state(T_FLIGHT).tas_mps != before


def test_a_bias_step_makes_the_airspeed_suspect_in_its_first_sample_and_noise_never_does():
    """6 sigma of the 0.5 m/s noise: 10 minutes of noisy samples raise nothing, a +5 m/s step (the
    airspeed_bias scenario) raises the alert in the sample it appears in, held suspect_hold_s after."""
    air = AirData()
    for row in samples(60_000, np.random.default_rng(6)):
        air.update(row)
        assert not air.alerts()
    rows = samples(400, np.random.default_rng(7), bias_tas=5.0)
    rows[:, 0] += 600.0
    for k, row in enumerate(rows):
        air.update(row)
        if k == 0:
            assert air.alerts() == [AIRSPEED_SUSPECT]
    hold_samples = int(AirDataSettings().suspect_hold_s * RATE_HZ)
    assert hold_samples < 400 and not air.alerts()  # the filter has followed the bias: no new step


def test_a_held_channel_is_an_alert_while_it_is_held():
    rows = samples(300, np.random.default_rng(8), dropout=slice(100, 200))
    air = AirData()
    alerts = []
    for row in rows:
        air.update(row)
        alerts.append(air.alerts())
    assert alerts[99] == [] and alerts[150] == [f"{SENSORS_HELD}: airspeed"] and alerts[299] == []


def test_not_ready_before_every_channel_has_a_sample():
    air = AirData()
    assert not air.ready
    rows = samples(2, np.random.default_rng(4), dropout=slice(0, 2))
    air.update(rows[0])
    assert not air.ready
    air.update(samples(1, np.random.default_rng(5))[0])
    assert air.ready


def test_the_autopilot_reads_the_sensed_state_with_its_bias():
    """AirData.autopilot_state (the truth simulator's `autopilot_input` in identified mode): the
    truth's FlightState until every channel has had a sample, then the filtered sensors, a +5 m/s
    airspeed bias included, and the ISA density of the baro altitude."""
    from core.atmosphere import density_fast
    from core.rcam.truth.autopilot import FlightState as AutopilotState

    truth = AutopilotState(
        **{k: v for k, v in TRUTH.items() if k != "psi_rad"}, p_radps=0.0, q_radps=0.0, r_radps=0.0, rho=1.0
    )
    air = AirData()
    assert air.autopilot_state(truth) is truth
    for row in samples(1000, np.random.default_rng(6), bias_tas=5.0):
        air.update(row)
    sensed = air.autopilot_state(truth)
    assert sensed.tas_mps == air.value("tas_mps") and abs(sensed.tas_mps - 80.0) < 0.3
    assert sensed.altitude_m == air.value("altitude_m") and sensed.rho == float(density_fast(sensed.altitude_m))
    assert abs(sensed.rho - float(density_fast(914.4))) < 1e-3 and sensed.rho != truth.rho
    assert (sensed.phi_rad, sensed.gamma_rad) == (air.value("phi_rad"), air.value("gamma_rad"))
