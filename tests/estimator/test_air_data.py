"""The sensed state (core/estimator/air_data.py): noise filtered, a bias passed through, a dropout held;
the air-data monitor's alerts."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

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


def samples(n: int, rng, bias_tas: float = 0.0, dropout: slice | None = None, accel_mps2: float = 0.0) -> np.ndarray:
    """Noisy samples of a steady flight at TRUTH, its airspeed changing at accel_mps2, with
    accelerometers that say so: specific force along the air velocity accel + g sin(gamma)."""
    rows = np.zeros((n, len(SAMPLE_FIELDS)))
    rows[:, 0] = np.arange(n) / RATE_HZ
    for name, value in TRUTH.items():
        i = SAMPLE_FIELDS.index(name)
        rows[:, i] = value + NOISE.get(name, 0.0) * rng.standard_normal(n)
    rows[:, SAMPLE_FIELDS.index("tas_mps")] += bias_tas + accel_mps2 * rows[:, 0]
    a, th, ph, g = TRUTH["alpha_rad"], TRUTH["theta_rad"], TRUTH["phi_rad"], AirDataSettings().g_mps2
    az = -g * math.cos(th) * math.cos(ph)
    ax = (accel_mps2 + g * math.sin(TRUTH["gamma_rad"]) - math.sin(a) * az) / math.cos(a)
    for name, value in (("ax_mps2", ax), ("az_mps2", az)):
        rows[:, SAMPLE_FIELDS.index(name)] = value + 0.03 * rng.standard_normal(n)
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
    airspeed_bias scenario) raises the alert in the sample it appears in, and once the step is sized
    (step_window_s) the alert names the bias and stays while it does."""
    air = AirData()
    for row in samples(60_000, np.random.default_rng(6)):
        air.update(row)
        assert not air.alerts()
    assert air.bias_mps == 0.0
    rows = samples(400, np.random.default_rng(7), bias_tas=5.0)
    rows[:, 0] += 600.0
    for k, row in enumerate(rows):
        air.update(row)
        if k == 0:
            assert air.alerts() == [AIRSPEED_SUSPECT]
    assert air.alerts() == [
        f"{AIRSPEED_SUSPECT}: it reads {air.bias_mps:+.1f} m/s off since 600.0 s, the limits are placed against the reading"
    ]


@pytest.mark.parametrize("accel_mps2", [0.0, 0.4])
def test_a_bias_step_is_sized_to_the_bias_and_the_released_samples_are_corrected(accel_mps2):
    """The step's size (the mean of the reading minus the inertial speed after the step minus its
    mean before, over step_window_s, spikes left out) is the bias, to within 0.25 m/s (0.5 kt) in 20
    noisy steps, rms 0.1, in steady flight and while the aircraft accelerates at 0.4 m/s^2 (as the
    autopilot does after the airspeed_bias scenario's step: without the inertial term the
    acceleration alone made it 0.2 m/s too large); the samples of the window are held back and then
    released at once, every one of them (and every later one) corrected by the sized bias, so that
    the identification never sees the reading jump; the state keeps the reading, with the bias
    beside it."""
    window = int(AirDataSettings().step_window_s * RATE_HZ)
    errors = []
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        rows = samples(500, rng, accel_mps2=accel_mps2)
        i = SAMPLE_FIELDS.index("tas_mps")
        rows[200:, i] += 5.0
        air = AirData()
        released = [air.update(row) for row in rows]
        assert all(len(r) == 1 for r in released[:200]) and all(len(r) == 0 for r in released[200 : 200 + window])
        assert len(released[200 + window]) == window + 1
        out = np.concatenate([np.array(r) for r in released if r])
        assert len(out) == len(rows)
        errors.append(air.bias_mps - 5.0)
        assert np.array_equal(out[:200], rows[:200]) and np.allclose(out[200:, i], rows[200:, i] - air.bias_mps)
        state = air.state(T_FLIGHT)
        true_v = 75.0 + accel_mps2 * rows[-1, 0]
        assert state.airspeed_bias_mps == air.bias_mps and abs(state.tas_mps - true_v - 5.0) < 0.3
        assert abs(state.true_airspeed_mps - true_v) < 0.35
    print(f"sized bias - 5 m/s over 20 seeds: max |error| {np.abs(errors).max():.3f} m/s, rms {np.std(errors):.3f}")
    assert np.abs(errors).max() < 0.25 and np.std(errors) < 0.1


def test_a_spike_is_no_bias_and_a_bias_that_goes_away_is_corrected_no_more():
    """A single 40 m/s spike trips the step test but the levels either side of it do not move: no bias, the alert held
    suspect_hold_s; a +5 m/s bias followed by its removal leaves no correction."""
    rng = np.random.default_rng(9)
    rows = samples(600, rng)
    rows[200, SAMPLE_FIELDS.index("tas_mps")] += 40.0
    air = AirData()
    for k, row in enumerate(rows):
        air.update(row)
        if k == 200:
            assert air.alerts() == [AIRSPEED_SUSPECT]
    assert air.bias_mps == 0.0 and not air.alerts()
    rows = samples(600, rng)
    rows[200:400, SAMPLE_FIELDS.index("tas_mps")] += 5.0
    rows[:, 0] += 10.0
    sizes = []
    for row in rows:
        air.update(row)
        sizes.append(air.bias_mps)
    assert abs(sizes[399] - 5.0) < 0.35 and sizes[-1] == 0.0 and not air.alerts()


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
