"""Truth simulator: the 6-DOF RCAM against known answers (literature section 3), RK4 order, trim hold,
speed, stall, stabilizer saturation, events."""

import math
import time

import numpy as np
import pytest

from core.condition import AircraftCondition
from core.rcam.truth.rcam6dof import (
    aero_coefficients,
    environment,
    interpreted_kernels,
    load_rcam6dof,
    rk4_integrate,
    trim,
)
from core.rcam.truth.simulator import Simulator
from core.scenario import ScenarioError, condition_at, load_scenario, validate_event, validate_scenario


@pytest.fixture(scope="module")
def data():
    return load_rcam6dof()


# literature 3.4: straight-and-level trims of RCAM_model.m (V, alpha deg, tailplane deg, throttle rad)
RCAM_TRIMS = [
    (70, 5.790, -14.58, 0.07744),
    (80, 2.212, -11.42, 0.07908),
    (85, 0.857, -10.20, 0.08208),
    (100, -2.086, -7.51, 0.09774),
    (120, -4.445, -5.32, 0.13054),
]


@pytest.mark.parametrize("V, alpha_deg, tail_deg, throttle", RCAM_TRIMS)
def test_trim_reproduces_rcam_straight_level_table(data, V, alpha_deg, tail_deg, throttle):
    tp = trim(data, V, 0.0, 0.0, 1.225, AircraftCondition())
    assert tp.residual < 1e-9
    assert math.degrees(tp.alpha) == pytest.approx(alpha_deg, abs=1e-3)
    assert math.degrees(tp.controls[1]) == pytest.approx(tail_deg, abs=1e-2)
    assert tp.controls[3] / (2 * data.params.mass * data.params.g) == pytest.approx(throttle, abs=1e-5)


def test_truth_polynomial_at_zero_tail_and_pitch_rate_is_table1(data):
    """Seed 000 Table 1 is RCAM expanded at zero tail incidence and zero pitch rate (literature 3.5)."""
    c = data.params.c
    for a in np.radians([-2.0, 0.0, 3.0, 7.0, 12.0]):
        CL, CD, _, _, Cm, _ = aero_coefficients(
            data.packed, a, 0.0, 75.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, data.value("a_sw0")
        )
        assert CL == pytest.approx(c[3] + c[4] * a, abs=2e-4)
        assert CD == pytest.approx(c[0] + c[1] * a + c[2] * a * a, abs=2e-4)
        assert Cm == pytest.approx(-0.4461 - 2.1505 * a, abs=2e-4)  # about the AC, literature 3.5


def test_stabilizer_moves_cm_by_cm_ih_and_elevator_by_cmde(data):
    base = aero_coefficients(data.packed, 0.05, 0.0, 75.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.25)
    ih = aero_coefficients(data.packed, 0.05, 0.0, 75.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 1.0, 1.0, 0.25)
    de = aero_coefficients(data.packed, 0.05, 0.0, 75.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 1.0, 1.0, 0.25)
    assert (ih[4] - base[4]) / 0.01 == pytest.approx(data.params.m[4], rel=1e-9)  # Cm_ih of rcam.toml
    assert (de[4] - base[4]) / 0.01 == pytest.approx(data.params.m[3], abs=3e-3)  # Table 1 Cmde -2.87


def test_icing_scales_every_lift_and_drag_term(data):
    args = (data.packed, 0.06, 0.0, 75.0, 0.0, 0.02, 0.0, 0.0, -0.2, 0.0, 0.0)
    CL, CD, *_ = aero_coefficients(*args, 1.0, 1.0, 0.25)
    CLi, CDi, *_ = aero_coefficients(*args, 0.8, 1.2, 0.25)
    assert CLi == pytest.approx(0.8 * CL, rel=1e-12) and CDi == pytest.approx(1.2 * CD, rel=1e-12)


def test_stall_follows_alpha_max(data):
    """Lift is continuous at the switch angle and peaks about 3.5 deg beyond it, nominal or moved."""

    def cl(a, a_sw):
        return aero_coefficients(data.packed, a, 0.0, 75.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, a_sw)[0]

    for a_sw_deg in (14.5, 8.0):
        a_sw = math.radians(a_sw_deg)
        assert cl(a_sw + 1e-7, a_sw) == pytest.approx(cl(a_sw - 1e-7, a_sw), abs=1e-5)
        grid = np.radians(np.linspace(a_sw_deg - 5, a_sw_deg + 10, 1501))
        peak = math.degrees(grid[np.argmax([cl(a, a_sw) for a in grid])])
        assert peak == pytest.approx(a_sw_deg + 3.5, abs=0.3)
        assert cl(a_sw + math.radians(8), a_sw) < cl(a_sw, a_sw)  # beyond the peak lift falls


def test_rk4_is_fourth_order(data):
    """Step-halving on a manoeuvring trajectory (off trim, rolling and pitching): error ratio ~16."""
    tp = trim(data, 75.0, 0.0, 0.0, 1.225, AircraftCondition())
    x0 = tp.state.copy()
    x0[3:6] += [0.2, 0.1, -0.05]
    x0[2] += 3.0
    u = tp.controls + np.array([0.05, -0.05, 0.02, 2e4])
    env = environment(data, AircraftCondition(), 1.225)

    def run(dt):
        return rk4_integrate(x0, u, env, data.packed, data.inertia_inv, data.inertia, dt, int(round(4.0 / dt)))

    ref = run(0.0025)
    errs = [np.max(np.abs(run(dt) - ref)[:9]) for dt in (0.08, 0.04, 0.02)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), orders


def _no_excitation_sim(**initial):
    sc = validate_scenario(
        {
            "name": "hold",
            "duration_s": 60,
            "initial": {"tas_mps": 75.0, "gamma_deg": 0.0, "altitude_m": 500.0, **initial},
        }
    )
    return Simulator(sc, seed=0, excitation=False)


def test_trim_hold_without_excitation():
    sim = _no_excitation_sim()
    t0 = sim.truth()
    sim.run_until(30.0)
    t1 = sim.truth()
    assert abs(t1.tas_mps - t0.tas_mps) < 1e-3
    assert abs(t1.altitude_m - t0.altitude_m) < 1e-2
    assert abs(t1.alpha_rad - t0.alpha_rad) < 1e-6 and abs(t1.elevator_rad - t0.elevator_rad) < 1e-6


def test_coordinated_turn_start_holds_bank():
    """A 30 deg turn: bank and sideslip are held tightly; the deliberately soft flight-path loop
    (it must not cancel the excitation) lets the altitude swing slowly by tens of metres."""
    sim = _no_excitation_sim(phi_deg=30.0)
    heights = []
    for t_end in range(5, 95, 5):
        sim.run_until(float(t_end))
        t = sim.truth()
        heights.append(t.altitude_m)
        assert math.degrees(t.phi_rad) == pytest.approx(30.0, abs=0.7)
        assert abs(math.degrees(t.beta_rad)) < 0.3
    assert max(abs(h - 500.0) for h in heights) < 50.0


def test_simulator_at_least_50x_faster_than_real_time():
    """30 s of the icing flight at 100 Hz in under 0.6 s of this thread's CPU time: the simulator runs
    in the server's own thread, so its CPU time is what it costs there; wall time on this shared VM
    also counts other guests' turns (host steal), so it is not judged here (bench/ident.py prints it)."""
    sim = Simulator(load_scenario("icing"), seed=0)
    sim.step(10)
    cpu = time.thread_time()
    sim.step(3000)
    cpu = time.thread_time() - cpu
    print(f"simulator: {30.0 / cpu:.0f}x real time per CPU second at 100 Hz")
    assert 30.0 / cpu >= 50.0


def test_interpreted_kernels_fly_the_compiled_flight_in_real_time():
    """The display server's truth (server/runtime.py truth_kernels): the compiled functions' own
    Python flies the same icing flight (state within 1e-9 of its magnitude after 60 s, the event at
    30 s included) at >= 10x real time per CPU second, so it keeps 100 Hz at the server's speeds."""
    interpreted = Simulator(load_scenario("icing"), seed=3, kernels=interpreted_kernels())
    compiled = Simulator(load_scenario("icing"), seed=3)
    np.testing.assert_array_equal(interpreted.x, compiled.x)  # the trim too
    cpu = time.thread_time()
    interpreted.step(1000)
    cpu = time.thread_time() - cpu
    compiled.step(1000)
    interpreted.run_until(60.0)
    compiled.run_until(60.0)
    print(f"interpreted truth: {10.0 / cpu:.0f}x real time per CPU second at 100 Hz")
    assert np.abs(interpreted.x - compiled.x).max() <= 1e-9 * np.abs(compiled.x).max()
    assert interpreted.truth().CL == pytest.approx(compiled.truth().CL, rel=1e-9)
    assert 10.0 / cpu >= 10.0


def test_pilot_event_changes_speed_and_bank():
    """The soft speed loop (it must not chase the excitation's drag changes) settles the new speed
    within about 80 s while altitude hold pitches for the turn's extra lift (measured: 79.7 m/s at
    60 s, 80.06 at 90 s); the altitude stays within 3 m."""
    sc = validate_scenario(
        {
            "name": "pilot",
            "initial": {"tas_mps": 75.0, "altitude_m": 500.0},
            "events": [{"at_s": 1.0, "kind": "pilot", "tas_mps": 80.0, "phi_deg": 20.0}],
        }
    )
    sim = Simulator(sc, seed=0, excitation=False)
    sim.run_until(90.0)
    t = sim.truth()
    assert t.tas_mps == pytest.approx(80.0, abs=0.3)
    assert math.degrees(t.phi_rad) == pytest.approx(20.0, abs=0.2)
    assert t.altitude_m == pytest.approx(500.0, abs=3.0)
    assert sim.pilot.vertical_mode == "ALT"


def test_pilot_event_selects_a_new_altitude_or_a_flight_path():
    """`altitude_m` captures and holds a new altitude at the capture's 3 deg of flight path (the
    flight-path loop overshoots it to 3.47 deg); `gamma_deg` leaves altitude hold for a flight
    path; both at once are an error."""
    sc = validate_scenario(
        {
            "name": "climb",
            "initial": {"tas_mps": 75.0, "altitude_m": 500.0},
            "events": [
                {"at_s": 1.0, "kind": "pilot", "altitude_m": 700.0},
                {"at_s": 120.0, "kind": "pilot", "gamma_deg": -2.0},
            ],
        }
    )
    sim = Simulator(sc, seed=0, excitation=False)
    gammas = []
    while sim.t_s < 110.0:
        sim.step(50)
        gammas.append(math.degrees(sim.truth().gamma_rad))
    assert sim.truth().altitude_m == pytest.approx(700.0, abs=2.0)
    assert 2.9 < max(gammas) < 3.6
    sim.run_until(180.0)
    assert sim.pilot.vertical_mode == "FPA"
    assert math.degrees(sim.truth().gamma_rad) == pytest.approx(-2.0, abs=0.2)
    with pytest.raises(ScenarioError, match="exclude each other"):
        validate_event({"kind": "pilot", "gamma_deg": 1.0, "altitude_m": 900.0})


def test_stabilizer_misalignment_saturates_the_elevator_honestly():
    """i_h = -15 deg at 85 m/s needs ~21.5 deg of elevator (> +20): the elevator sits on its stop,
    the unbalanced nose-up moment pitches the aircraft up, it climbs and slows down; in the first
    seconds the autopilot cannot hold level flight at the commanded speed (seed 000 Sec. 4.2, cf. L13)."""
    sc = validate_scenario(
        {
            "name": "stab15",
            "initial": {"tas_mps": 85.0, "altitude_m": 2000.0},
            "events": [{"at_s": 2.0, "kind": "stabilizer", "i_h_deg": -15.0}],
        }
    )
    sim = Simulator(sc, seed=0, excitation=False)
    elevator, gamma, tas = [], [], []
    while sim.t_s < 12.0:
        sim.step(10)
        t = sim.truth()
        elevator.append(math.degrees(t.elevator_rad))
        gamma.append(math.degrees(t.gamma_rad))
        tas.append(t.tas_mps)
    assert max(elevator) == pytest.approx(20.0, abs=1e-9)
    assert max(gamma) > 3.0 and min(tas) < 80.0


def test_condition_follows_scenario_events_and_injection():
    sc = load_scenario("icing")
    sim = Simulator(sc, seed=0)
    sim.run_until(25.0)
    assert sim.condition() == condition_at(sc, sim.t_s)
    sim.apply_event(validate_event({"kind": "alpha_max", "alpha_max_deg": 8.0, "at_s": 999.0}))
    assert sim.condition().alpha_max_rad == pytest.approx(math.radians(8.0))
    assert [e.kind for e in sim.events_applied] == ["aero_scale", "alpha_max"]
    assert sim.events_applied[-1].at_s == pytest.approx(25.0)
