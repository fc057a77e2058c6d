"""The Citation II truth simulator (core/citation/simulator.py): the 6-DOF is the aircraft of the
envelopes (eq. 18 and 25 on their planes), its trimmed start is the project's trim, and the autopilot
keeps flying after a partial vertical-tail loss; after a total loss it reports loss of control where
the paper's pseudo-trim envelope is empty."""

import math

import numpy as np
import pytest

from core.atmosphere import speed_of_sound
from core.citation.dynamics import lateral_rates, longitudinal_rates
from core.citation.model import citation_model
from core.citation.simulator import CitationSimulator, CitationTruthState, six_dof_rates, trim
from core.citation.trim import longitudinal_trim_envelope
from core.condition import AircraftCondition
from core.scenario import validate_event, validate_scenario

DEG = math.pi / 180.0


def scenario(mach=0.4, altitude_m=5000.0, events=(), gamma_deg=0.0, aircraft="citation", terrain_m=-500.0):
    return validate_scenario(
        {
            "name": "citation-test",
            "aircraft": aircraft,
            "terrain_elevation_m": terrain_m,  # sea-level starts need terrain below them
            "initial": {
                "tas_mps": mach * float(speed_of_sound(altitude_m)),
                "altitude_m": altitude_m,
                "gamma_deg": gamma_deg,
            },
            "events": list(events),
        }
    )


def loss_at(percent, at_s=5.0):
    return {"kind": "tail_loss", "at_s": at_s, "percent": percent}


# -- 1. the 6-DOF is eq. 18 / eq. 25 on their planes ------------------------------------------------


@pytest.mark.parametrize("loss", [0.0, 25.0, 50.0, 100.0])
@pytest.mark.parametrize("mach, altitude_m", [(0.4, 5000.0), (0.3, 0.0)])
def test_six_dof_equals_longitudinal_rates_on_the_symmetric_plane(loss, mach, altitude_m):
    model = citation_model(loss, mach, altitude_m)
    b = model.params.bounds
    rng = np.random.default_rng(int(loss) + int(altitude_m))
    for _ in range(25):
        alpha, theta, q = rng.uniform(-0.2, 0.25), rng.uniform(-0.45, 0.45), rng.uniform(-0.4, 0.4)
        T = rng.uniform(b.thrust_min, b.thrust_max)
        flap = rng.uniform(b.flap_min, b.flap_max)
        elev = rng.uniform(b.elevator_min, b.elevator_max) if model.has_elevator else 0.0
        ref = longitudinal_rates(model, alpha, theta, q, T, flap, elev)
        got = six_dof_rates(model, alpha, 0.0, 0.0, q, 0.0, 0.0, theta, (elev, flap, 0.0, 0.0, T))
        ours = [got["Vdot"], got["alphadot"], got["qdot"], got["thetadot"]]
        for a, r in zip(ours, ref, strict=True):
            assert a == pytest.approx(float(r), rel=1e-9, abs=1e-11)
        # nothing lateral is excited on the symmetric plane
        assert abs(got["betadot"]) < 1e-12 and abs(got["pdot"]) < 1e-12 and abs(got["rdot"]) < 1e-12


@pytest.mark.parametrize("loss", [0.0, 25.0, 50.0, 75.0, 100.0])
@pytest.mark.parametrize("mach, altitude_m", [(0.4, 5000.0), (0.3, 0.0)])
def test_six_dof_equals_lateral_rates_on_the_beta_r_plane(loss, mach, altitude_m):
    model = citation_model(loss, mach, altitude_m)
    b = model.params.bounds
    rng = np.random.default_rng(7 + int(loss) + int(altitude_m))
    for _ in range(25):
        alpha, theta = rng.uniform(-0.2, 0.25), rng.uniform(-0.45, 0.45)
        beta, r = rng.uniform(b.beta_min, b.beta_max), rng.uniform(-0.4, 0.4)
        T = rng.uniform(b.thrust_min, b.thrust_max)
        da, dr = rng.uniform(b.aileron_min, b.aileron_max), rng.uniform(b.rudder_min, b.rudder_max)
        ref = lateral_rates(model, alpha, theta, beta, 0.0, r, 0.0, T, da, dr)
        got = six_dof_rates(model, alpha, beta, 0.0, 0.0, r, 0.0, theta, (0.0, 0.0, da, dr, T))
        ours = [got["Vdot"], got["betadot"], got["pdot"], got["rdot"], got["phidot"]]
        for a, r_ in zip(ours, ref, strict=True):
            assert a == pytest.approx(float(r_), rel=1e-9, abs=1e-11)


# -- 2. trimmed start ---------------------------------------------------------------------------------


@pytest.mark.parametrize("mach, altitude_m", [(0.4, 0.0), (0.4, 5000.0), (0.3, 0.0)])
def test_trimmed_start_is_the_projects_trim(mach, altitude_m):
    sim = CitationSimulator(scenario(mach, altitude_m))
    tr = sim.trim
    model = citation_model(0.0, mach, altitude_m)
    assert tr.flap_rad == 0.0 and tr.theta_rad == pytest.approx(tr.alpha_rad, abs=1e-15)  # level, flap up
    # eq. 18 at the simulator's (alpha, theta): trimmed by eq. 20, with the flap up and our elevator, thrust
    point = longitudinal_trim_envelope(model, alpha=[tr.alpha_rad], theta=[tr.theta_rad])
    assert point.trimmed[0, 0]
    assert point.flap[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert point.elevator[0, 0] == pytest.approx(tr.elevator_rad, rel=1e-7, abs=1e-10)
    assert point.thrust[0, 0] == pytest.approx(tr.thrust_N, rel=1e-9)
    # on the Table 2 grid the trimmed set reaches our point: a trimmed grid point next to it
    env = longitudinal_trim_envelope(model)
    ia = int(np.argmin(np.abs(env.alpha - tr.alpha_rad)))
    it = int(np.argmin(np.abs(env.theta - tr.theta_rad)))
    block = env.trimmed[max(it - 1, 0) : it + 2, max(ia - 1, 0) : ia + 2]
    assert block.any()
    # the same trim from the simulator's own function, the 6-DOF at rest there
    again = trim(model, model.condition.V, 0.0, model.condition.rho)
    assert again.alpha_rad == pytest.approx(tr.alpha_rad, abs=1e-9) and again.residual < 1e-9
    # and it stays trimmed
    t0 = sim.truth()
    sim.run_until(10.0)
    t1 = sim.truth()
    assert abs(t1.altitude_m - altitude_m) < 1.0
    assert abs(t1.tas_mps - t0.tas_mps) < 0.2
    assert sim.control_report()["controlled"] and sim.model_builds == 1


def test_events_at_zero_act_on_the_trimmed_start():
    sim = CitationSimulator(scenario(0.4, 5000.0, [loss_at(50.0, at_s=0.0)]))
    damaged = citation_model(50.0, 0.4, 5000.0)
    ref = trim(damaged, damaged.condition.V, 0.0, damaged.condition.rho)
    assert sim.trim.elevator_rad == pytest.approx(ref.elevator_rad, abs=1e-9) and sim.trim.residual < 1e-9
    sim.run_until(10.0)
    assert abs(sim.truth().altitude_m - 5000.0) < 0.1
    # no elevator: the start is the least-squares pseudo-trim, not an equilibrium, and the truth departs
    sim = CitationSimulator(scenario(0.4, 5000.0, [loss_at(100.0, at_s=0.0)]))
    assert sim.trim.elevator_rad == 0.0 and sim.trim.residual > 1e-2
    sim.run_until(20.0)
    assert not sim.controlled
    # thrust_limit at t = 0 below the level-flight thrust: no trim at the selected speed
    with pytest.raises(ValueError, match="no trim"):
        CitationSimulator(scenario(0.4, 5000.0, [{"kind": "thrust_limit", "at_s": 0.0, "max_fraction": 0.2}]))


def test_initial_bank_is_flown_in():
    scn = scenario(0.4, 5000.0)
    sim = CitationSimulator(scn.model_copy(update={"initial": scn.initial.model_copy(update={"phi_deg": 15.0})}))
    assert sim.truth().phi_rad == 0.0  # trimmed wings level
    sim.run_until(20.0)
    assert sim.truth().phi_rad == pytest.approx(15.0 * DEG, abs=0.5 * DEG)
    assert abs(sim.truth().altitude_m - 5000.0) < 15.0


def test_trim_outside_the_bounds_is_refused():
    with pytest.raises(ValueError, match="no trim"):
        trim(citation_model(0.0, 0.1, 0.0), 34.0, 0.0, 1.225)  # 34 m/s: alpha beyond 14 deg


# -- 3. partial loss: the autopilot keeps flying ----------------------------------------------------


def fly(sim, t_end, every=1):
    rows = []
    while sim.t_s < t_end - 1e-9:
        sim.step(every)
        rows.append(sim.truth())
    return rows


@pytest.mark.parametrize("loss", [25.0, 50.0, 75.0])
def test_partial_loss_stays_controlled(loss):
    """Loss at 5 s at Mach 0.4 / 5000 m, then a 20 deg bank each way with the damaged fin."""
    banks = [{"kind": "pilot", "at_s": 20.0, "phi_deg": 20.0}, {"kind": "pilot", "at_s": 35.0, "phi_deg": -20.0}]
    banks.append({"kind": "pilot", "at_s": 50.0, "phi_deg": 0.0})
    sim = CitationSimulator(scenario(0.4, 5000.0, [loss_at(loss), *banks]))
    V0 = sim.truth().tas_mps
    elevator_before = sim.truth().elevator_rad
    rows = fly(sim, 65.0, every=5)
    rep = sim.control_report()
    assert rep["controlled"] and sim.loss_of_control_t_s is None and all(r.controlled for r in rows)
    assert sim.model().tail_loss_percent == pytest.approx(loss) and sim.condition().tail_loss_percent == loss
    limit = sim.model().params.bounds.rudder_max
    assert rep["max_rudder_fraction"] < 1.0 or rep["time_at_limit_s"]["rudder"] < 0.5
    assert max(abs(r.rudder_rad) for r in rows) <= limit
    assert max(abs(r.beta_rad) for r in rows if r.t_s > 10.0) < 2.0 * DEG
    assert max(abs(r.altitude_m - 5000.0) for r in rows) < 15.0
    assert max(abs(r.tas_mps - V0) for r in rows) < 2.0
    assert abs(rows[-1].phi_rad) < 1.0 * DEG  # back to wings level
    # the elevator has moved to the damaged aircraft's trim (eq. 18, its CG shift) where the loss needs it
    end = rows[-1]
    damaged = citation_model(loss, end.mach, end.altitude_m)
    need = trim(damaged, end.tas_mps, 0.0, damaged.condition.rho).elevator_rad
    assert end.elevator_rad == pytest.approx(need, abs=0.05 * DEG)
    assert abs(need - elevator_before) > 0.05 * DEG


# -- 4. total loss --------------------------------------------------------------------------------


def test_total_loss_at_mach_04_sea_level_is_not_controlled():
    """README N5: the 100 % pseudo-trim envelope is empty at Mach 0.4 sea level; the truth departs."""
    assert longitudinal_trim_envelope(citation_model(100.0, 0.4, 0.0)).count == 0
    sim = CitationSimulator(scenario(0.4, 0.0, [loss_at(100.0)]))
    sim.run_until(5.0)
    assert sim.truth().controlled and sim.loss_of_control_t_s is None
    sim.run_until(30.0)
    rep = sim.control_report()
    assert not rep["controlled"] and not sim.truth().controlled
    assert 5.0 < rep["loss_of_control_t_s"] < 20.0 and rep["reason"]
    assert not sim.model().has_elevator and sim.truth().elevator_rad == 0.0 and sim.truth().rudder_rad == 0.0
    assert rep["tail_loss_percent"] == 100.0


# -- 5. pilot events, other events, API -----------------------------------------------------------------


def test_pilot_event_speed_and_bank_are_followed():
    sim = CitationSimulator(scenario(0.4, 5000.0))
    V0 = sim.truth().tas_mps
    sim.run_until(2.0)
    sim.apply_event(validate_event({"kind": "pilot", "tas_mps": V0 + 15.0, "phi_deg": 20.0}))
    rows = fly(sim, 45.0, every=10)
    end = rows[-1]
    assert end.tas_mps == pytest.approx(V0 + 15.0, abs=0.5)
    assert end.phi_rad == pytest.approx(20.0 * DEG, abs=0.5 * DEG)
    assert max(abs(r.altitude_m - 5000.0) for r in rows) < 15.0
    assert max(abs(r.beta_rad) for r in rows) < 2.0 * DEG
    assert end.psi_rad != pytest.approx(0.0, abs=0.5)  # it turns
    assert sim.events_count == 1 and sim.events_applied[-1].at_s == pytest.approx(2.0)
    # the coefficients follow the Mach number: rebuilt within MACH_REBUILD
    assert sim.model_builds > 1 and abs(sim.model().condition.mach - end.mach) <= 0.0101
    # a new altitude is captured
    sim.apply_event(validate_event({"kind": "pilot", "altitude_m": 5100.0, "phi_deg": 0.0}))
    sim.run_until(90.0)
    assert sim.truth().altitude_m == pytest.approx(5100.0, abs=2.0)


def test_thrust_limit_caps_the_thrust():
    sim = CitationSimulator(scenario(0.4, 5000.0, [{"kind": "thrust_limit", "at_s": 1.0, "max_fraction": 0.3}]))
    sim.apply_event(validate_event({"kind": "pilot", "tas_mps": 160.0}))
    sim.run_until(20.0)
    cap = 0.3 * sim.model().params.bounds.thrust_max
    assert sim.truth().thrust_N == pytest.approx(cap, rel=1e-6)
    assert sim.condition() == AircraftCondition(thrust_max_fraction=0.3)
    assert sim.control_report()["time_at_limit_s"]["thrust"] > 5.0


def test_unmodelled_events_and_other_aircraft_are_refused():
    sim = CitationSimulator(scenario())
    for ev in ({"kind": "turbulence", "intensity_mps": 2.0}, {"kind": "sensor", "channel": "gyro", "bias": 0.1}):
        with pytest.raises(ValueError, match="not modelled by the Citation truth"):
            sim.apply_event(validate_event(ev))
    assert sim.events_count == 0
    with pytest.raises(ValueError, match="not modelled by the Citation truth"):
        CitationSimulator(scenario(events=[{"kind": "turbulence", "at_s": 3.0, "intensity_mps": 1.0}]))
    with pytest.raises(ValueError, match="flies 'citation'"):
        CitationSimulator(scenario(aircraft="rcam"))


def test_ground_contact_ends_the_flight():
    sim = CitationSimulator(scenario(0.4, 300.0, gamma_deg=-5.0, terrain_m=0.0))
    sim.run_until(60.0)
    expected = 300.0 / (sim.scenario.initial.tas_mps * math.sin(5.0 * DEG))  # 5 deg down to the terrain
    assert sim.ground_contact_t_s == pytest.approx(expected, rel=0.03)
    frozen = sim.truth()
    sim.step(10)
    after = sim.truth()
    assert isinstance(after, CitationTruthState) and after.ground_contact
    assert after.altitude_m == frozen.altitude_m and after.t_s == pytest.approx(frozen.t_s + 0.1)
