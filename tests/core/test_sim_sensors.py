"""Sensors (noise, bias, dropout events), specific force at trim, Dryden turbulence statistics."""

import math

import numpy as np
import pytest

from core.rcam.truth.rcam6dof import load_rcam6dof
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario, validate_scenario
from core.sensors import CHANNEL_FIELDS, SAMPLE_FIELDS, default_noise
from core.turbulence import DrydenTurbulence

COL = {f: i for i, f in enumerate(SAMPLE_FIELDS)}


def test_noise_is_white_with_the_configured_sigma():
    rec = Simulator(load_scenario("nominal"), seed=5).record(30.0)
    err = rec.sensors - rec.truth
    sigma = default_noise(load_rcam6dof().raw["sensors"])
    for ch, fields in CHANNEL_FIELDS.items():
        for f in fields:
            e = err[:, COL[f]]
            assert e.std() == pytest.approx(sigma[ch], rel=0.05), f
            assert abs(e.mean()) < 4 * sigma[ch] / math.sqrt(e.size), f
            lag1 = np.corrcoef(e[1:], e[:-1])[0, 1]
            assert abs(lag1) < 0.05, f
    for f in ("t_s", "thrust_N", "elevator_rad", "i_h_rad"):  # known inputs are exact
        assert np.all(err[:, COL[f]] == 0.0)


def test_specific_force_at_trim_is_minus_gravity_in_body_axes():
    sc = validate_scenario({"name": "calm", "initial": {"tas_mps": 75.0, "altitude_m": 500.0}})
    sim = Simulator(sc, seed=0, excitation=False)
    sim.step(1)
    t = sim.truth()
    rec = sim.record(0.01)
    a = rec.truth[0, [COL["ax_mps2"], COL["ay_mps2"], COL["az_mps2"]]]
    g = sim.params.g
    np.testing.assert_allclose(a, [g * math.sin(t.theta_rad), 0.0, -g * math.cos(t.theta_rad)], atol=1e-5)


def test_sensor_event_bias_noise_scale_and_dropout():
    sc = validate_scenario(
        {
            "name": "faults",
            "initial": {"tas_mps": 75.0, "altitude_m": 500.0},
            "events": [
                {"at_s": 1.0, "kind": "sensor", "channel": "alpha", "bias": 0.01, "noise_scale": 3.0},
                {"at_s": 2.0, "kind": "sensor", "channel": "accel", "dropout_s": 0.5},
            ],
        }
    )
    sim = Simulator(sc, seed=1)
    rec = sim.record(1.0)  # before the events: 0.01 .. 1.0 s
    after = sim.record(0.99)  # alpha biased and noisier
    e = after.sensors[:, COL["alpha_rad"]] - after.truth[:, COL["alpha_rad"]]
    sigma = default_noise(load_rcam6dof().raw["sensors"])["alpha"]
    assert e.mean() == pytest.approx(0.01, abs=4 * 3 * sigma / math.sqrt(e.size))
    assert e.std() == pytest.approx(3 * sigma, rel=0.15)
    assert sim.sensors() is not None
    sim.run_until(2.2)
    assert sim.sensors() is None
    row = sim.sensor_row()
    assert np.isnan(row[[COL["ax_mps2"], COL["ay_mps2"], COL["az_mps2"]]]).all()
    assert np.isfinite(row[COL["tas_mps"]])
    sim.run_until(2.6)
    assert sim.sensors() is not None
    assert np.isfinite(rec.sensors).all()


def test_dryden_gusts_have_the_requested_rms():
    turb = DrydenTurbulence(rng=np.random.default_rng(3))
    turb.set(1.5, 300.0)
    g = np.array([turb.step(0.02, 75.0) for _ in range(100_000)])  # 2000 s, ~500 correlation times
    np.testing.assert_allclose(g.std(axis=0), 1.5, rtol=0.1)


def test_turbulence_event_disturbs_the_air_data():
    sc = validate_scenario(
        {
            "name": "rough",
            "initial": {"tas_mps": 75.0, "altitude_m": 500.0},
            "events": [{"at_s": 0.0, "kind": "turbulence", "intensity_mps": 2.0}],
        }
    )
    rec = Simulator(sc, seed=2, excitation=False).record(20.0)
    assert rec.truth[:, COL["alpha_rad"]].std() > math.radians(0.3)
    calm = Simulator(
        validate_scenario({"name": "calm", "initial": {"tas_mps": 75.0, "altitude_m": 500.0}}), seed=2, excitation=False
    ).record(20.0)
    assert calm.truth[:, COL["alpha_rad"]].std() < math.radians(0.01)


def test_sensors_at_50_hz_with_rk4_at_100_hz(rcam):
    from core.identification import identify_samples
    from tests.core.effective import normalised_error

    sim = Simulator(load_scenario("nominal"), seed=1, rate_hz=100.0, sensor_rate_hz=50.0)
    rec = sim.record(30.0)
    assert rec.sensors.shape[0] == 1500
    np.testing.assert_allclose(np.diff(rec.sensors[:, COL["t_s"]]), 0.02, atol=1e-9)
    assert sim.dt == 0.01
    r = identify_samples(rcam, rec.sensors)
    z = normalised_error(rcam, rec.truth, rec.CL, rec.CD, r)  # against what the truth's CL, CD fit to
    assert r.converged and all(abs(v) < 3.0 for v in z.values()), z
    with pytest.raises(ValueError, match="rate_hz"):
        Simulator(load_scenario("nominal"), rate_hz=50.0)
