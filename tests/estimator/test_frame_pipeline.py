"""The `limits` frame pipeline (core.estimator.pipeline, core.estimator.frame): `sfe limits` and the
server build the same frame for the same state and estimate; every published frame validates
against the model; docs/limits.schema.json is the model's schema."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest
from pydantic import BaseModel, ValidationError

from core.atmosphere import FT_PER_M
from core.estimator.envelope_manager import EnvelopeView
from core.estimator.estimate import estimate_model, oracle_estimate
from core.estimator.frame import (
    Bank,
    Coefficients,
    CoefficientValues,
    LimitsFrame,
    Modes,
    ScenarioSummary,
    State,
    Tape,
    schema_text,
)
from core.estimator.pipeline import FlightState, limits_frame, modes_part, state_part
from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V
from core.rcam.parameters import FORCE_COEFFICIENTS, load_rcam
from core.rcam.truth.simulator import Simulator, scenario_trimmed_lift
from core.scenario import condition_at, load_scenario, validate_scenario
from server.commands.limits import limits_for_state, trimmed_state
from server.runtime import Runtime, RuntimeConfig

ROOT = Path(__file__).resolve().parents[2]
FRAME_MODELS: tuple[type[BaseModel], ...] = (
    LimitsFrame,
    State,
    Tape,
    Bank,
    CoefficientValues,
    Coefficients,
    ScenarioSummary,
    Modes,
)


def no_database(tmp_path_factory) -> str:
    return str(tmp_path_factory.mktemp("db") / "none.npz")


@pytest.fixture(scope="module")
def exact_runtime(tmp_path_factory):
    """The server's runtime without a value database: its envelopes come from the exact-solve
    worker process, as `sfe limits`' come from its own exact solve. No threads: the test calls the
    frame step itself."""
    rt = Runtime(
        RuntimeConfig(exact_solve=True, build_database=False, value_db_path=no_database(tmp_path_factory)),
        publish=lambda frame, text: None,
    )
    rt.envelopes.start()
    yield rt
    rt.stop()


@pytest.mark.parametrize(
    "scenario, V, gamma_deg, phi_deg, altitude_m",
    [
        ("nominal", 75.0, 0.0, 0.0, 0.0),
        ("icing", 80.0, 3.0, 20.0, 1000.0),
    ],
)
def test_sfe_limits_and_the_server_build_the_same_frame(exact_runtime, scenario, V, gamma_deg, phi_deg, altitude_m):
    """The full objects must be equal. Excluded is only `envelope_solve_s`: the wall time of the
    command's own solve, which only the command reports. Compared as they are: `t_s` (the server
    side is given simulated time 0, the command's convention), `envelope_age_s` (the server frame
    compared is the first with the exact envelope for this very estimate, age 0, as the command's)
    and `envelope_source` (both exact). `seq` and `wall_time_s` are not in either: the server adds
    them when it publishes (Runtime._frame_loop)."""
    gamma, phi = math.radians(gamma_deg), math.radians(phi_deg)
    command = limits_for_state(scenario, V, gamma, phi, altitude_m).to_wire()

    sc = load_scenario(scenario)
    params = load_rcam()
    condition = condition_at(sc)
    oracle = oracle_estimate(params, condition, scenario_trimmed_lift(sc).polar(condition))  # the truth's own lift
    state = trimmed_state(estimate_model(params, oracle, altitude_m), V, gamma, phi, altitude_m)
    deadline = time.monotonic() + 240.0
    while True:
        now = time.monotonic()
        frame = exact_runtime.frame_for(now, state, condition, 0.0, sc.name, sc.sorted_events())
        if frame.envelope_source == "exact" and frame.envelope_age_s == 0.0:
            break
        assert now < deadline, f"no exact envelope from the worker: {frame.status_reasons}"
        time.sleep(0.05)
    server = frame.to_wire()

    assert set(command) - set(server) == {"envelope_solve_s"} and command["envelope_solve_s"] > 0.0
    del command["envelope_solve_s"]
    assert server["status"] == "ok" and server["speed_tape"]["red"] and server["vs_tape"]["amber"]
    assert server["scenario"]["events_applied"] == [e.model_dump() for e in sc.sorted_events()]
    assert server == command


def test_a_failed_frame_has_no_bands_and_keeps_its_nulls():
    """No envelope to show: status failed, every band list empty, phi_max null; the nulls of the
    state stay in the object while the absent server-only and command-only fields are left out."""
    params = load_rcam()
    est = oracle_estimate(params, condition_at(load_scenario("nominal")))
    state = FlightState(
        tas_mps=75.0,
        altitude_m=0.0,
        gamma_rad=0.0,
        phi_rad=0.0,
        beta_rad=0.0,
        theta_rad=None,
        alpha_rad=None,
        vs_mps=0.0,
    )
    envelope = EnvelopeView(
        V=DEFAULT_V,
        gamma=DEFAULT_GAMMA,
        horizon_s=5.0,
        envelope=None,
        source=None,
        age_s=None,
        problem="safe manoeuvring envelope is empty",
    )
    wire = limits_frame(
        t_s=1.23456,
        state=state,
        estimate=est,
        model=estimate_model(params, est, 0.0),
        envelope=envelope,
        bank_amber_rad=params.bank_amber,
        scenario_name="nominal",
        events_applied=[],
    ).to_wire()
    assert wire["status"] == "failed"
    assert wire["status_reasons"] == ["no manoeuvring envelope computed yet", "safe manoeuvring envelope is empty"]
    assert wire["speed_tape"] == wire["vs_tape"] == {"amber": [], "red": []}
    assert wire["bank"] == {"amber_deg": 35.0, "phi_max_deg": None}
    assert wire["state"]["alpha_deg"] is None and wire["state"]["theta_deg"] is None
    assert wire["t_s"] == 1.235 and wire["envelope_age_s"] is None and wire["envelope_source"] is None
    assert wire["coefficients"]["sigma"] == dict.fromkeys(FORCE_COEFFICIENTS, 0.0)
    assert not {"seq", "wall_time_s", "envelope_solve_s"} & set(wire)
    assert list(wire)[0] == "schema" and wire["schema"] == "sfe/limits/v1"


def isa_speed_of_sound(altitude_m: float) -> float:
    """ISA troposphere written out (ICAO Doc 7488): T = 288.15 K - 6.5 K/km h, a = sqrt(1.4 R T)."""
    return math.sqrt(1.4 * 287.05287 * (288.15 - 0.0065 * altitude_m))


def test_a_simulated_state_carries_heading_mach_ground_contact_and_modes():
    """From the truth to the wire: the heading is psi wrapped to [0, 360), Mach is TAS over the ISA
    speed of sound at the altitude, the modes are the autopilot's (a level start holds its altitude:
    ALT with it selected; a descending start flies its flight path: FPA, nothing selected) and a
    descent into the terrain ends with ground_contact true."""
    sim = Simulator(load_scenario("nominal"), seed=0, excitation=False)
    truth = sim.truth()
    flight = FlightState.from_truth(truth)
    state, modes = state_part(flight), modes_part(flight.modes)
    assert state.heading_deg == pytest.approx(math.degrees(truth.psi_rad) % 360.0, abs=0.006)
    assert state.mach == pytest.approx(truth.tas_mps / isa_speed_of_sound(truth.altitude_m), abs=2e-4)
    assert 0.2 < state.mach < 0.25 and state.ground_contact is False
    assert modes == Modes(speed="SPD", vertical="ALT", lateral="ROLL", selected_altitude_ft=round(914.4 * FT_PER_M, 1))
    assert modes.selected_altitude_ft == pytest.approx(3000.0, abs=0.1)

    cfit = validate_scenario(
        {
            "name": "cfit",
            "duration_s": 10.0,
            "terrain_elevation_m": 300.0,
            "initial": {"tas_mps": 75.0, "altitude_m": 303.0, "gamma_deg": -5.0},
        }
    )
    sim = Simulator(cfit, seed=0, excitation=False)
    assert modes_part(FlightState.from_truth(sim.truth()).modes) == Modes(
        speed="SPD", vertical="FPA", lateral="ROLL", selected_altitude_ft=None
    )
    sim.run_until(3.0)  # 3 m at 75 sin(5 deg) = 6.5 m/s: contact after about 0.5 s
    assert sim.ground_contact and state_part(FlightState.from_truth(sim.truth())).ground_contact is True


def test_the_alpha_protection_shows_as_its_speed_mode():
    """SPD PROT while the protection's latched speed floor lies above the selected speed."""
    sim = Simulator(load_scenario("nominal"), seed=0, excitation=False)
    ap, cmd = sim.autopilot, sim.pilot
    assert ap.modes(cmd).speed == "SPD"
    ap.protected_tas = cmd.tas_mps + 3.0
    assert ap.modes(cmd).speed == "SPD PROT"


@pytest.mark.parametrize("psi_rad, heading", [(0.0, 0.0), (-0.1, 354.27), (2.0 * math.pi + 0.1, 5.73), (-1e-6, 0.0)])
def test_heading_wraps_to_a_compass_heading(psi_rad, heading):
    state = FlightState(
        tas_mps=75.0,
        altitude_m=0.0,
        gamma_rad=0.0,
        phi_rad=0.0,
        beta_rad=0.0,
        theta_rad=0.0,
        alpha_rad=0.0,
        vs_mps=0.0,
        psi_rad=psi_rad,
    )
    assert state_part(state).heading_deg == heading


def test_the_model_rejects_what_the_wire_must_not_carry():
    good = {f: 1.0 for f in State.model_fields if f != "sensors_held"}  # the one list field
    State.model_validate(good)
    with pytest.raises(ValidationError):
        State.model_validate({**good, "tas_mps": float("nan")})  # JSON has no NaN: null instead
    with pytest.raises(ValidationError):
        State.model_validate({**good, "qnh_hpa": 1013.0})  # no field outside the contract
    with pytest.raises(ValidationError):
        Tape.model_validate({"amber": [[1.0, 2.0, 3.0]], "red": []})  # a band is [lo, hi]
    with pytest.raises(ValidationError):
        ScenarioSummary.model_validate({"name": "x", "events_applied": [{"kind": "weather"}]})


def test_every_field_has_a_description_and_a_unit():
    for model in FRAME_MODELS:
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name}"
            assert isinstance(info.json_schema_extra, dict) and info.json_schema_extra.get("unit"), (
                f"{model.__name__}.{name}"
            )
    assert tuple(CoefficientValues.model_fields) == FORCE_COEFFICIENTS


def test_checked_in_schema_is_the_models():
    """docs/limits.schema.json is regenerated by `python -m core.estimator.frame > docs/limits.schema.json`."""
    checked_in = (ROOT / "docs" / "limits.schema.json").read_text()
    assert checked_in == schema_text()
    schema = json.loads(checked_in)
    assert schema["required"][0] == "schema" and not {"seq", "wall_time_s", "envelope_solve_s"} & set(
        schema["required"]
    )
    assert schema["properties"]["speed_tape"]["unit"] == "kt (IAS)"
