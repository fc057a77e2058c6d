"""Aircraft files (core.aircraft): the documented minimum identifies a log, errors name the field,
the RCAM's parameters come from core/data/rcam.toml through the same model."""

import json

import numpy as np
import pytest

from core.aircraft import THRUST_TO_WEIGHT, aircraft_path, load_aircraft_file
from core.identification import identify_samples
from core.rcam.parameters import load_aircraft, load_rcam
from core.rcam.truth.simulator import Simulator
from core.scenario import load_scenario
from server.cli import main

MINIMAL = """name = "rcam-minimal"
[airframe]
mass_kg = 120000.0
wing_area_m2 = 260.0
mean_chord_m = 6.6
span_m = 44.8
Iyy_kgm2 = 7680000.0
"""


def test_rcam_is_read_from_rcam_toml():
    rcam = load_aircraft("rcam")
    assert rcam is load_rcam() and aircraft_path("rcam").name == "rcam.toml"
    assert (rcam.mass, rcam.S, rcam.chord, rcam.T_max, rcam.d_eng) == (120000.0, 260.0, 6.6, 410920.0, 2.56)
    np.testing.assert_array_equal(rcam.c, [0.1599, 0.5035, 2.1175, 1.0656, 6.0723])
    assert rcam.inertia[0, 2] == -251076.0


def test_minimal_file_gets_generic_defaults(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text(MINIMAL)
    ac = load_aircraft_file(path)
    assert "force.CLa" in ac.defaulted and "engines.thrust_max_N" in ac.defaulted
    p = load_aircraft(str(path))
    A = 44.8**2 / 260.0
    assert p.c[4] == pytest.approx(2 * np.pi * A / (2 + np.sqrt(4 + A**2)))  # Helmbold lift slope
    assert p.T_max == pytest.approx(THRUST_TO_WEIGHT * 120000.0 * 9.81)
    assert p.inertia[0, 0] == p.inertia[2, 2] and p.inertia[0, 2] == 0.0  # coupling term dropped


def test_minimal_file_identifies_like_the_full_one(tmp_path):
    """The broad default priors do not hold the estimate: from a 60 s nominal RCAM log, the minimal
    file's identified force coefficients agree with the full file's within a quarter sigma (the
    default priors are 1-sigma max(|c|, 1) wide, about 1 % of the data's information on CDa2)."""
    path = tmp_path / "a.toml"
    path.write_text(MINIMAL)
    rec = Simulator(load_scenario("nominal"), seed=3).record(60.0)
    full, minimal = identify_samples(load_rcam(), rec.sensors), identify_samples(load_aircraft(str(path)), rec.sensors)
    assert np.all(np.abs(minimal.c - full.c) < 0.25 * full.c_sigma), (minimal.c - full.c) / full.c_sigma


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (MINIMAL.replace("mass_kg = 120000.0", "mass_kg = -1.0"), "airframe.mass_kg: Input should be greater than 0"),
        (MINIMAL.replace("span_m = 44.8\n", ""), "airframe.span_m: Field required"),
        (MINIMAL + "[limits]\nalpha_min_deg = 20.0\n", "alpha_min_deg must be below alpha_max_deg"),
        (MINIMAL + "[engines]\nthrust_max_nm = 1.0\n", "engines.thrust_max_nm: Extra inputs are not permitted"),
        ("name = ", "not valid TOML"),
    ],
)
def test_invalid_files_name_the_field(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match="bad.toml") as err:
        load_aircraft_file(path)
    assert message in str(err.value)
    assert main(["trim", "--aircraft", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_unknown_name_lists_the_shipped_aircraft(capsys):
    assert main(["trim", "--aircraft", "a380"]) == 2
    assert "unknown aircraft 'a380': shipped are 737, rcam" in capsys.readouterr().err


def test_trim_flies_the_named_aircraft(capsys):
    """`sfe trim --aircraft 737`: the slowest level trim is the 737's speed at alpha_max,
    sqrt(2 m g / (rho S CL(alpha_max))) (eq. 9 takes the thrust along the path), to the 0.1 m/s grid;
    the RCAM's is 53.3 m/s (tests/rcam/test_cli_trim_bank.py)."""
    assert main(["trim", "--aircraft", "737", "--json", "--V-mps", "60:120:601", "--gamma-deg", "-1:1:3"]) == 0
    out = json.loads(capsys.readouterr().out)
    level = np.array(out["V_mps"])[np.array(out["trimmable"])[1]]
    p = load_aircraft("737")
    stall = np.sqrt(2 * p.weight / (p.rho0 * p.S * (p.c[3] + p.c[4] * p.alpha_max)))
    assert stall <= level.min() < stall + 0.1
