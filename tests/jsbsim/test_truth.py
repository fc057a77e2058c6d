"""JSBSim as a live truth (issue 18): the scaled copy of the aircraft's definition, the truth
simulator flying the 737 through the scenario events, and `sfe simulate --truth jsbsim:737`."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from core.identification.online import change_times
from core.rcam.parameters import load_aircraft
from core.scenario import load_scenario, validate_event
from core.sensor_log import read_sensor_log
from core.sensors import SAMPLE_FIELDS

pytest.importorskip("jsbsim")

from core.jsbsim.definition import DRAG_SCALE, LIFT_SCALE, new_fdm  # noqa: E402
from core.jsbsim.forces import aero_coefficients  # noqa: E402
from core.jsbsim.spec import nominal_scenario, truth_aircraft, truth_model  # noqa: E402
from core.jsbsim.trim import trim  # noqa: E402
from core.jsbsim.truth import truth_simulator  # noqa: E402

IX = {f: i for i, f in enumerate(SAMPLE_FIELDS)}


def test_scale_properties_scale_jsbsims_own_lift_and_drag():
    """Icing acts inside JSBSim: two models trimmed alike, one step on, the one with the scales set
    has the other's CL and CD times the factors (every LIFT and DRAG function carries them; the
    step's forces are evaluated at the common trimmed state)."""
    clean, iced = new_fdm("737", 0.01), new_fdm("737", 0.01)
    for fdm in (clean, iced):
        trim(fdm, 130.0, 0.0, 1000.0)
    iced[LIFT_SCALE], iced[DRAG_SCALE] = 0.8, 1.2
    clean.run()
    iced.run()
    (CL, CD), (CL_iced, CD_iced) = aero_coefficients(clean), aero_coefficients(iced)
    assert CL_iced / CL == pytest.approx(0.8, rel=1e-6) and CD_iced / CD == pytest.approx(1.2, rel=1e-6)


def fly(scenario, seconds: float, **kw):
    sim = truth_simulator("jsbsim:737", scenario, seed=0, **kw)
    rows, truth = [], []
    for _ in range(int(round(seconds * 100))):
        sim.step(1)
        rows.append(sim.sensor_row())
        truth.append(sim.truth_row())
    return sim, np.array(rows), np.array(truth)


def test_737_holds_altitude_and_speed_through_icing_and_the_change_detector_sees_only_the_icing():
    """The autopilot flies JSBSim's 737 level at 3000 ft, 130 m/s with the excitation on through the
    icing ramp (t = 20-30 s); the on-line identifier's change detector (product settings) finds no
    change in the nominal 20 s and the icing within its ramp (ALPHA_EXCITATION_SCALE)."""
    sim, rows, truth = fly(load_scenario("737_icing"), 60.0)
    h, V = truth[:, IX["altitude_m"]], truth[:, IX["tas_mps"]]
    alpha = np.degrees(truth[:, IX["alpha_rad"]])
    print(
        f"altitude {h.min():.1f}..{h.max():.1f} m, TAS {V.min():.2f}..{V.max():.2f} m/s, "
        f"alpha {alpha.min():.2f}..{alpha.max():.2f} deg"
    )
    assert np.abs(h - 914.4).max() < 40.0 and np.abs(V - 130.0).max() < 5.0
    assert alpha.max() - alpha.min() > 2.0  # the excitation spans the polar
    assert sim.condition().lift_scale == 0.8
    changes = change_times(load_aircraft("737"), rows)
    print("change points", np.round(changes, 2))
    assert changes and min(changes) >= 20.0 and max(changes) <= 32.0


def test_thrust_limit_bank_and_sensor_events_on_jsbsim():
    """thrust_limit caps the flown thrust (turbine: sqrt(fraction) of throttle), a pilot bank is
    held, a sensor bias shows in the samples only, and a stabilizer event is refused."""
    sc = load_scenario("737_nominal").model_copy(
        update={
            "events": [
                validate_event({"at_s": 2.0, "kind": "pilot", "phi_deg": 25.0}),
                validate_event({"at_s": 2.0, "kind": "thrust_limit", "max_fraction": 0.3}),
                validate_event({"at_s": 2.0, "kind": "sensor", "channel": "airspeed", "bias": 5.0}),
            ]
        }
    )
    sim, rows, truth = fly(sc, 30.0)
    late = slice(2000, None)
    assert np.degrees(truth[late, IX["phi_rad"]]) == pytest.approx(25.0, abs=2.0)
    assert np.mean(rows[late, IX["tas_mps"]] - truth[late, IX["tas_mps"]]) == pytest.approx(5.0, abs=0.1)
    assert sim._throttle.position <= np.sqrt(0.3) + 1e-12
    # the flown thrust follows the capped command (0.3 of the file's maximum) to 0.1 %
    assert truth[late, IX["thrust_N"]].max() <= 1.001 * 0.3 * load_aircraft("737").T_max
    with pytest.raises(ValueError, match="stabilizer"):
        sim.apply_event(validate_event({"kind": "stabilizer", "i_h_deg": -6.0}))


def test_sfe_simulate_jsbsim_writes_the_documented_log(tmp_path):
    out = tmp_path / "737.csv"
    r = subprocess.run(
        [
            "sfe",
            "simulate",
            "--truth",
            "jsbsim:737",
            "--scenario",
            "737_nominal",
            "--duration-s",
            "20",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    log = read_sensor_log(out)
    assert log.samples.shape == (2000, len(SAMPLE_FIELDS))
    assert log.metadata["source"] == "sfe simulate (jsbsim:737 truth)"
    assert np.abs(log.samples[:, IX["tas_mps"]] - 130.0).max() < 5.0
    bad = subprocess.run(
        ["sfe", "simulate", "--truth", "jsbsim:737", "--scenario", "nominal", "--out", str(tmp_path / "x.csv")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode != 0 and "no trim at 75 m/s" in bad.stderr


def test_truth_specs():
    assert truth_model("rcam") is None and truth_model("jsbsim:737") == "737"
    assert truth_aircraft("jsbsim:c172p") == "c172p" and truth_aircraft("rcam") == "rcam"
    assert nominal_scenario("jsbsim:737") == "737_nominal" and nominal_scenario("rcam") == "nominal"
    assert nominal_scenario("jsbsim:c172p") == "nominal"  # no c172p_nominal shipped
    assert truth_model("citation") is None and truth_aircraft("citation") == "citation"
    assert nominal_scenario("citation") == "citation_nominal"
    for bad in ("jsbsim:", "xplane:737", "RCAM"):
        with pytest.raises(ValueError, match="allowed are 'rcam', 'citation' and 'jsbsim:NAME'"):
            truth_model(bad)
    # the Citation's truth flies in its own server loop (server/citation_runtime.py), not here
    with pytest.raises(ValueError, match="flies in `sfe serve --aircraft citation` only"):
        truth_simulator("citation", load_scenario("citation_nominal"))
    with pytest.raises(ValueError, match="the RCAM truth flies the 'rcam' aircraft file"):
        truth_simulator("rcam", load_scenario("nominal"), aircraft="737")
    with pytest.raises(ValueError, match="JSBSim has no aircraft 'nosuch'"):
        truth_simulator("jsbsim:nosuch", load_scenario("737_nominal"), aircraft="737")
