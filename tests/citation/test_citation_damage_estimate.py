"""The tail-loss level estimated from flight data (core/citation/damage_estimate.py): the truth
(core/citation/simulator.py) flies with the rudder excitation at the shipped scenario condition
(Mach 0.38, 5000 m: scenarios/citation_tail_loss_*.toml), the loss applied at LOSS_AT_S, and the
yaw-moment regression over the 20 s after it is mapped to a loss through the damage model.

Seed 001 Fig. 11 (N2 in /work/shared/research/paper_numbers.md): Cn_beta falls with the tip loss and
changes sign near 50 %, Cn_r degrades; the identified derivatives follow the model's trend."""

import math

import numpy as np
import pytest

from core.atmosphere import speed_of_sound
from core.citation.autopilot import RUDDER_EXCITATION
from core.citation.damage_estimate import (
    COEFFICIENTS,
    LOSS_GRID,
    DamageEstimate,
    DamageEstimator,
    Inertia,
    estimate_damage,
    model_coefficients,
)
from core.citation.simulator import SENSOR_ROW_FIELDS, CitationSensorRow, CitationSimulator
from core.scenario import validate_event, validate_scenario

DEG = math.pi / 180.0
MACH, ALTITUDE_M = 0.38, 5000.0  # scenarios/citation_tail_loss_*.toml
LOSS_AT_S = 5.0
WINDOW = (LOSS_AT_S + 2.0, LOSS_AT_S + 22.0)  # 20 s after the loss (2 s for its pitch transient)
# the brief's aim; measured on 8 + 24 seeds: the loss's sigma 0.2-0.5 points at 0 %, 0.6 at 25 %,
# 1.1-1.4 at 50 %, 3.3-7.6 at 75 % (where Fig. 11's Cn_beta and Cn_r flatten)
SD_MAX_PERCENT = 10.0


def scenario(loss, at_s=LOSS_AT_S):
    events = [{"kind": "tail_loss", "at_s": at_s, "percent": loss}] if loss > 0.0 else []
    return validate_scenario(
        {
            "name": "citation-damage-estimate",
            "aircraft": "citation",
            "terrain_elevation_m": 0.0,
            "initial": {"tas_mps": MACH * float(speed_of_sound(ALTITUDE_M)), "altitude_m": ALTITUDE_M},
            "events": events,
        }
    )


_FLIGHTS: dict = {}


def flight(loss, excitation=True, seed=None, t_end=WINDOW[1]):
    """(simulator, sensor rows, truth states), one row per 100 Hz step; cached per test session."""
    key = (loss, excitation, seed, t_end)
    if key not in _FLIGHTS:
        sim = CitationSimulator(scenario(loss), seed=int(loss) + 1 if seed is None else seed, excitation=excitation)
        rows, truth = [sim.sensor_row()], [sim.truth()]
        while sim.t_s < t_end - 1e-9:
            sim.step()
            rows.append(sim.sensor_row())
            truth.append(sim.truth())
        _FLIGHTS[key] = sim, rows, truth
    return _FLIGHTS[key]


def window(rows, t0=WINDOW[0], t1=WINDOW[1]):
    return [r for r in rows if t0 - 1e-9 <= r.t_s <= t1 + 1e-9]


def batch(rows, **kw) -> DamageEstimate:
    est = estimate_damage(rows, **kw)
    assert est is not None
    return est


# -- 1. sensor rows and excitation ------------------------------------------------------------------


def test_sensor_rows_carry_the_rcam_noise_and_are_deterministic():
    sim_a, sim_b, sim_c = (CitationSimulator(scenario(0.0), seed=s) for s in (3, 3, 4))
    rows_a: list[CitationSensorRow] = []
    rows_b: list[CitationSensorRow] = []
    rows_c: list[CitationSensorRow] = []
    truth = []
    for _ in range(1000):
        for sim, rows in ((sim_a, rows_a), (sim_b, rows_b), (sim_c, rows_c)):
            sim.step()
            rows.append(sim.sensor_row())
        truth.append(sim_a.truth())
    assert rows_a == rows_b and rows_a != rows_c  # seeded by the simulator's seed
    a = np.array([[getattr(r, f) for f in SENSOR_ROW_FIELDS] for r in rows_a])
    col = {f: a[:, i] for i, f in enumerate(SENSOR_ROW_FIELDS)}
    # trimmed, unexcited: the lateral truth is zero, so the rows are the noise (core/sensors.py,
    # core/data/rcam_6dof.toml [sensors]: gyros 0.01 deg/s, vanes 0.03 deg, attitude 0.05 deg)
    assert max(abs(t.beta_rad) + abs(t.r_radps) + abs(t.p_radps) for t in truth) < 1e-12
    for name, sigma in (("p_radps", 0.01), ("r_radps", 0.01), ("beta_rad", 0.03), ("phi_rad", 0.05)):
        assert np.std(col[name]) / DEG == pytest.approx(sigma, rel=0.1)
    alpha_true = np.array([t.alpha_rad for t in truth])
    assert np.std(col["alpha_rad"] - alpha_true) / DEG == pytest.approx(0.03, rel=0.1)
    assert np.std(col["tas_mps"] - np.array([t.tas_mps for t in truth])) == pytest.approx(0.5, rel=0.1)
    # level flight: the accelerometers read about -g on z
    assert np.mean(col["az_mps2"]) == pytest.approx(-9.81, abs=0.05) and abs(np.mean(col["ay_mps2"])) < 0.01
    # known inputs are exact
    for f, g in (("rudder_rad", "rudder_rad"), ("elevator_rad", "elevator_rad"), ("thrust_N", "thrust_N")):
        assert np.array_equal(col[f], [getattr(t, g) for t in truth])
    assert sim_a.pilot.excitation is False and all(t.rudder_rad == 0.0 for t in truth)  # default: off


def test_rudder_excitation_excites_beta_and_r_within_the_bounds():
    assert RUDDER_EXCITATION.peak() < 1.5 * DEG
    for loss in (0.0, 75.0):
        sim, _, truth = flight(loss)
        after = [t for t in truth if t.t_s >= WINDOW[0]]
        beta = np.array([t.beta_rad for t in after]) / DEG
        r = np.array([t.r_radps for t in after]) / DEG
        rudder = np.array([t.rudder_rad for t in after]) / DEG
        assert 0.1 < np.abs(beta).max() < 1.0 and np.std(beta) > 0.04
        assert 0.2 < np.abs(r).max() < 2.0
        assert np.abs(rudder).max() < 0.2 * math.degrees(sim.model().params.bounds.rudder_max)
        assert sim.controlled and sim.control_report()["time_at_limit_s"]["rudder"] == 0.0
        assert max(abs(t.altitude_m - ALTITUDE_M) for t in after) < 5.0
    # a pilot event switches it (the scenario's `excitation`)
    sim = CitationSimulator(scenario(0.0))
    sim.apply_event(validate_event({"kind": "pilot", "excitation": True}))
    sim.run_until(3.0)
    assert sim.pilot.excitation and abs(sim.truth().rudder_rad) > 0.0


# -- 2. the estimate at 0, 25, 50, 75 % -----------------------------------------------------------


@pytest.mark.parametrize("loss", [0.0, 25.0, 50.0, 75.0])
def test_loss_is_estimated_with_its_interval(loss):
    sim, rows, _ = flight(loss)
    est = batch(window(rows))
    assert est is not None and est.informative and est.consistent
    lo, hi = est.interval95_percent
    assert lo <= loss <= hi
    assert est.sd_percent <= SD_MAX_PERCENT
    assert abs(est.loss_percent - loss) <= 3.0 * max(est.sd_percent, 1.0)
    # the identified Fig. 11 derivatives lie within 3 sigma of the model's at the true loss
    model = model_coefficients(est.mach)[int(loss)]
    for name in ("Cnb", "Cnr"):
        z = (est.coefficients[name] - model[COEFFICIENTS.index(name)]) / est.sigmas[name]
        assert abs(z) < 3.0, (name, z)
    assert est.posterior.shape == LOSS_GRID.shape and est.posterior.sum() == pytest.approx(1.0)


def test_identified_derivatives_follow_fig_11():
    """N2: Cn_beta > 0 (directionally stable) undamaged and at 25 %, < 0 beyond 50 %; Cn_r degrades."""
    est = {loss: batch(window(flight(loss)[1])) for loss in (0.0, 25.0, 50.0, 75.0)}
    cnb = {k: (e.coefficients["Cnb"], e.sigmas["Cnb"]) for k, e in est.items()}
    cnr = {k: (e.coefficients["Cnr"], e.sigmas["Cnr"]) for k, e in est.items()}
    assert cnb[0.0][0] > 3 * cnb[0.0][1] and cnb[25.0][0] > 3 * cnb[25.0][1]
    assert cnb[75.0][0] < -3 * cnb[75.0][1]
    assert abs(cnb[50.0][0]) < 3 * cnb[50.0][1] + 0.005  # the sign change near 50 %
    # both fall monotonically with the loss, each step by more than its noise
    for a, b in ((0.0, 25.0), (25.0, 50.0), (50.0, 75.0)):
        assert cnb[a][0] - cnb[b][0] > 2 * math.hypot(cnb[a][1], cnb[b][1])
    assert cnr[0.0][0] < cnr[75.0][0]  # less yaw damping (Cn_r less negative)


def test_neglected_fin_inertia_changes_little():
    """The estimator uses the nominal inertia; with the damaged aircraft's it moves by less than a
    fraction of its sigma (the numbers of the module docstring)."""
    for loss in (25.0, 50.0, 75.0):
        sim, rows, _ = flight(loss)
        nominal = batch(window(rows))
        damaged = batch(window(rows), inertia=Inertia.of_loss(sim.model().params, loss))
        shift = {n: (damaged.coefficients[n] - nominal.coefficients[n]) / nominal.sigmas[n] for n in ("Cnb", "Cnr")}
        # measured: Cn_beta 0.1-0.3 sigma, Cn_r +0.6-0.9 sigma (the nominal J_zz reads more yaw damping)
        assert abs(shift["Cnb"]) < 0.5 and 0.0 < shift["Cnr"] < 1.0
        assert abs(damaged.loss_percent - nominal.loss_percent) < 1.0


# -- 3. on line -----------------------------------------------------------------------------------


def online(rows):
    """DamageEstimator fed every row from t = 0: (estimator, [(t, estimate or None)])."""
    est = DamageEstimator()
    out = []
    for r in rows:
        est.add(r)
        out.append((r.t_s, est.estimate()))
    return est, out


@pytest.mark.parametrize("loss", [25.0, 75.0])
def test_online_estimator_restarts_at_the_loss_and_estimates_it(loss):
    """Fed from t = 0 (not told when the loss comes): its change monitor restarts the window at the
    loss, and the first estimate after it, 10 s of data later, holds the true loss."""
    _, rows, _ = flight(loss)
    est, out = online(rows)
    assert est.changes == 1 and est.window_start_s == pytest.approx(LOSS_AT_S, abs=0.35)
    before = [e for t, e in out if t < LOSS_AT_S]
    assert all(e is None for e in before)  # under min_data_s before the loss
    after = [(t, e) for t, e in out if t >= LOSS_AT_S and e is not None]
    t_first, first = after[0]
    assert 10.0 <= t_first - LOSS_AT_S <= 12.5
    assert first.interval95_percent[0] <= loss <= first.interval95_percent[1] and first.sd_percent <= 10.0
    # from then on every estimate holds the truth (no straddling window)
    assert all(e.interval95_percent[0] <= loss <= e.interval95_percent[1] for _, e in after)
    final = est.estimate()
    assert final is not None and final.data_s == pytest.approx(18.2, abs=0.5)  # 20 s less the dropped pairs


def test_no_change_no_restart():
    """Undamaged with excitation: the monitor does not fire, the estimate stays at 0 %."""
    _, rows, _ = flight(0.0)
    est, out = online(rows)
    assert est.changes == 0
    got = [e for _, e in out if e is not None]
    assert got and all(e.interval95_percent[0] == 0.0 and e.loss_percent < 3.0 for e in got)


def test_without_excitation_there_is_no_confident_estimate():
    for loss in (0.0, 75.0):
        _, rows, _ = flight(loss, excitation=False)
        est = DamageEstimator()
        reported = []
        for r in rows:
            est.add(r)
            reported.append(est.estimate())
        assert all(e is None for e in reported) and est.changes == 0
        wide = batch(window(rows))
        # measured: sigma 15 points, 95 % interval 13-75 %: the map is nearly the prior's
        assert not wide.informative and wide.sd_percent > 12.0
        assert wide.interval95_percent[1] - wide.interval95_percent[0] > 50.0
