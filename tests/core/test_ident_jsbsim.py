"""A foreign aircraft (issue 18): JSBSim's Boeing 737 flies a manoeuvre in the test, its output is
converted to the documented sensor-log CSV (README "Sensor logs") and `sfe identify --aircraft 737`
must reproduce a least-squares fit of JSBSim's own aerodynamic force coefficients over the flown
alpha range (the identification model's effective coefficients, core.identification.truth_fit: eq.
6-7 with the tail's lift, here the 737's elevator lift)."""

import csv
import functools
import json
import subprocess
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from core.identification import identify_samples, tail_regressors, truth_fit
from core.rcam.parameters import DATA_DIR, IDENTIFIED_FORCE_COEFFICIENTS, load_aircraft
from core.sensors import SAMPLE_FIELDS, SensorSuite
from tests.core.effective import identified_by, normalised_error

jsbsim = pytest.importorskip("jsbsim")

from core.jsbsim.definition import new_fdm  # noqa: E402
from core.jsbsim.forces import FT, LBF, SLUG, aero_coefficients, engine_count, mass_kg, sample_row, thrust_N  # noqa: E402
from core.jsbsim.trim import set_condition, trim  # noqa: E402

RATE_HZ = 100.0


def _manoeuvre(t: float, rng_phase: np.ndarray) -> tuple[float, float]:
    """Elevator (normalised) and throttle offsets: 3-2-1-1 elevator sequences and throttle steps,
    placed by the seed, exciting alpha over about 2-6 deg and the airspeed over +-15 m/s."""
    elevator = 0.0
    for start, sign in zip(rng_phase[:3], (1.0, -1.0, 1.0)):
        for a, b, s in ((0, 3, 1), (3, 5, -1), (5, 6, 1), (6, 7, -1)):
            if start + a <= t < start + b:
                elevator = 0.12 * sign * s
    throttle = (0.3 if rng_phase[3] <= t < rng_phase[3] + 20 else 0.0) - (
        0.3 if rng_phase[4] <= t < rng_phase[4] + 15 else 0.0
    )
    return elevator, throttle


@functools.cache  # both coverage tests fly the same 20 seeds (12 s each); the arrays are read-only
def fly_737(seed: int, duration_s: float = 60.0) -> dict[str, np.ndarray]:
    """JSBSim 737 trimmed at 140 m/s, 3000 m, clean, fuel frozen (the aircraft file's mass), then
    the seed's manoeuvre; every step's sensor values (SI) and JSBSim's own aerodynamic forces."""
    fdm = new_fdm("737", 1.0 / RATE_HZ)
    engines = engine_count(fdm)
    assert trim(fdm, 140.0, 0.0, 3000.0).method == "jsbsim"
    fdm["propulsion/fuel_freeze"] = 1
    de0, th0 = fdm["fcs/elevator-cmd-norm"], fdm["fcs/throttle-cmd-norm[0]"]
    rng = np.random.default_rng(seed)
    phase = np.concatenate(
        [np.sort(rng.uniform(2.0, 50.0, 3)) + [0.0, 1.0, 2.0], rng.uniform(5.0, 20.0, 1), rng.uniform(30.0, 42.0, 1)]
    )
    rows, coefficients = [], []
    for k in range(int(duration_s * RATE_HZ) + 1):
        elevator, throttle = _manoeuvre(k / RATE_HZ, phase)
        fdm["fcs/elevator-cmd-norm"] = de0 + elevator
        for e in range(engines):
            fdm[f"fcs/throttle-cmd-norm[{e}]"] = float(np.clip(th0 + throttle, 0.0, 1.0))
        fdm.run()
        rows.append(sample_row(fdm, engines))
        coefficients.append(aero_coefficients(fdm))
    assert mass_kg(fdm) == pytest.approx(load_aircraft("737").mass, rel=1e-4)  # the file's mass is the flown one
    out = dict(zip(SAMPLE_FIELDS, np.array(rows).T))
    out["CL"], out["CD"] = np.array(coefficients).T
    for column in out.values():
        column.flags.writeable = False
    return out


def measured(flight: dict[str, np.ndarray], seed: int) -> np.ndarray:
    """The project's sensor model (white noise of rcam_6dof.toml [sensors]) on JSBSim's values:
    samples (n, len(SAMPLE_FIELDS))."""
    config = tomllib.loads((DATA_DIR / "rcam_6dof.toml").read_text())["sensors"]
    suite = SensorSuite(config, np.random.default_rng(1000 + seed))
    return np.array([suite.measure(row) for row in np.stack([flight[f] for f in SAMPLE_FIELDS], 1)])


def write_csv(path, samples: np.ndarray) -> None:
    """The documented sensor-log format: a header naming the columns, one row per sample."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SAMPLE_FIELDS)
        w.writerows(samples.tolist())


def test_737_file_values_are_the_xml_ones():
    """core/data/aircraft/737.toml cites 737.xml: mass (empty + tank contents), geometry, inertia and
    thrust converted to SI."""
    root = Path(jsbsim.get_default_root_dir())
    xml = ET.parse(root / "aircraft/737/737.xml").getroot()
    num = lambda path: float(xml.find(path).text)  # noqa: E731
    p = load_aircraft("737")
    lbs = num("mass_balance/emptywt") + sum(float(t.find("contents").text) for t in xml.iter("tank"))
    assert p.mass == pytest.approx(lbs * 0.45359237, rel=1e-6)
    assert p.S == pytest.approx(num("metrics/wingarea") * FT**2, rel=1e-5)
    assert p.chord == pytest.approx(num("metrics/chord") * FT, rel=1e-5)
    assert p.span == pytest.approx(num("metrics/wingspan") * FT, rel=1e-5)
    np.testing.assert_allclose(
        np.diag(p.inertia), [num(f"mass_balance/i{a}{a}") * SLUG * FT**2 for a in "xyz"], rtol=1e-5
    )
    # thrust: the engines' full-throttle steady state at the 737 scenarios' 130 m/s, 3000 ft
    milthrust = float(ET.parse(root / "engine/CFM56.xml").getroot().find("milthrust").text)
    fdm = new_fdm("737", 0.01)
    fdm["propulsion/set-running"] = -1
    set_condition(fdm, 130.0, 0.0, 914.4)
    fdm["ic/alpha-rad"] = 0.05
    for e in range(engine_count(fdm)):
        fdm[f"fcs/throttle-cmd-norm[{e}]"] = 1.0
    fdm.set_trim_status(True)
    fdm.run_ic()
    assert p.T_max == pytest.approx(thrust_N(fdm, engine_count(fdm)), rel=2e-3)
    assert p.T_max / (len(xml.findall("propulsion/engine")) * milthrust * LBF) == pytest.approx(0.82, abs=0.005)


def truth_rows(flight: dict[str, np.ndarray]) -> np.ndarray:
    return np.stack([flight[f] for f in SAMPLE_FIELDS], 1)


def _curves(params, theta: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CL, CD of the force model theta at the flown samples (alpha, elevator, pitch rate, i_h)."""
    alpha = rows[:, SAMPLE_FIELDS.index("alpha_rad")]
    CL = theta[3] + theta[4] * alpha + tail_regressors(params, rows) @ theta[5:]
    return CL, theta[0] + theta[1] * alpha + theta[2] * alpha**2


def test_sfe_identify_737_matches_jsbsim_forces(tmp_path):
    flight = fly_737(seed=0)
    log = tmp_path / "737.csv"
    write_csv(log, measured(flight, seed=0))
    # one aircraft throughout: the change detector's threshold is the RCAM's, and the 737's elevator
    # lift (not in eq. 6-7) makes each elevator step look like a change to it
    r = subprocess.run(
        ["sfe", "identify", str(log), "--aircraft", "737", "--one-segment", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["change_points_s"] == [] and out["converged"]
    params, rows = load_aircraft("737"), truth_rows(flight)
    drag, lift = IDENTIFIED_FORCE_COEFFICIENTS[:3], IDENTIFIED_FORCE_COEFFICIENTS[3:]
    theta = np.array([out["c"][n] for n in drag] + [out["lift_model"][n] for n in lift])
    sigma = np.array([out["c_sigma"][n] for n in drag] + [out["lift_model_sigma"][n] for n in lift])
    fit = truth_fit(params, rows, flight["CL"], flight["CD"])
    (CL, CD), (CL_fit, CD_fit) = _curves(params, theta, rows), _curves(params, fit, rows)
    alpha = flight["alpha_rad"]
    print(
        "flown alpha",
        np.degrees([alpha.min(), alpha.max()]).round(2),
        "deg; identified",
        theta.round(4),
        "+-",
        sigma.round(4),
        "fit",
        fit.round(4),
        "; curve errors CL",
        np.abs(CL / CL_fit - 1).max().round(4),
        "CD",
        np.abs(CD / CD_fit - 1).max().round(4),
    )
    assert np.degrees(alpha.max() - alpha.min()) > 3.0  # the manoeuvre spans the polar
    assert np.abs(CL / CL_fit - 1).max() < 0.02
    assert np.abs(CD / CD_fit - 1).max() < 0.02
    keep = identified_by(params, rows)
    assert np.all(np.abs(theta - fit)[keep] < 2.0 * sigma[keep]), (theta - fit) / sigma


@pytest.mark.parametrize("noise", [False, True], ids=["exact", "sensor-noise"])
def test_737_coverage_over_seeded_manoeuvres(noise):
    """Each coefficient's 2-sigma interval covers JSBSim's own fit in >= 90 % of 20 seeded logs. The
    737's polar is not the reduced model's (piecewise-linear CD0 table, elevator lift): with exact
    sensors that model-structure error is all the residual holds, and the posterior must account for
    it (core.identification.posterior.structure_disagreements)."""
    params = load_aircraft("737")
    z = []
    for seed in range(20):
        flight = fly_737(seed)
        samples = measured(flight, seed) if noise else truth_rows(flight)
        res = identify_samples(params, samples)
        z.append(normalised_error(params, truth_rows(flight), flight["CL"], flight["CD"], res))
    names = list(z[0])
    z = np.array([[zi[n] for n in names] for zi in z])
    coverage = (np.abs(z) < 2.0).mean(axis=0)
    print("737 2-sigma coverage", dict(zip(names, coverage)), "|z| max", np.abs(z).max(0).round(2))
    assert np.all(coverage >= 0.9), coverage


def test_737_drag_within_2_sigma_under_either_state_precision():
    """The 737's elevator lift, regressed with the tail's terms, leaves no lift misfit in the gamma
    row to couple into the V row: a full 2x2 state precision and the default diagonal one both keep
    the drag coefficients within 2 sigma of JSBSim's fit (exact sensors, uncorrected posterior)."""
    params = load_aircraft("737")
    flight = fly_737(seed=1)
    samples = truth_rows(flight)
    fit = truth_fit(params, samples, flight["CL"], flight["CD"])
    z = {
        kind: (r.theta - fit) / r.theta_sigma
        for kind in ("full", "diagonal")
        for r in [identify_samples(params, samples, state_precision=kind, structure_error=False)]
    }
    print({k: v[:3].round(2) for k, v in z.items()})
    assert np.abs(z["full"][:3]).max() < 2.0, z
    assert np.abs(z["diagonal"][:3]).max() < 2.0, z
