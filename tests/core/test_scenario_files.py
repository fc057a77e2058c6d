"""Scenario files: the shipped ones load, bad ones fail with the file, field and allowed values."""

import math

import pytest

from core.scenario import ScenarioError, condition_at, list_scenarios, load_scenario

SHIPPED = {"nominal", "icing", "icing_stall", "stab_misalignment_6", "stab_misalignment_8"}


def test_shipped_scenarios_load():
    assert SHIPPED <= {s.name for s in list_scenarios()}


def test_condition_over_time_follows_events():
    icing = load_scenario("icing")
    assert condition_at(icing, 10.0).lift_scale == 1.0
    assert condition_at(icing, 25.0).lift_scale == pytest.approx(0.9)  # half-way up the 10 s ramp
    assert condition_at(icing, 25.0).drag_scale == pytest.approx(1.1)
    assert condition_at(icing).lift_scale == 0.8 and condition_at(icing).drag_scale == 1.2
    stall = condition_at(load_scenario("icing_stall"))
    assert math.degrees(stall.alpha_max_rad) == pytest.approx(8.0)
    assert math.degrees(condition_at(load_scenario("stab_misalignment_8")).i_h_rad) == pytest.approx(-8.0)


@pytest.mark.parametrize(
    "body, expected",
    [
        ('name = "x"\n[[events]]\nkind = "aero_scale"\nlift = 5.0\n', ["events.0.aero_scale.lift", "1.5"]),
        ('name = "x"\n[[events]]\nkind = "melting"\n', ["events.0", "allowed kinds", "aero_scale"]),
        ('name = "x"\ncolour = "red"\n', ["colour", "Extra inputs"]),
        ('name = "x"\n[[events]]\nkind = "stabilizer"\ni_h_deg = -8\nwobble = 1\n', ["events.0.stabilizer.wobble"]),
        ('name = "x"\n[[events]]\nkind = "tail_loss"\npercent = 50\n', ["tail_loss", "does not apply", "rcam"]),
        ('name = "x"\n[initial]\ntas_mps = 900\n', ["initial.tas_mps", "200"]),
        ('name = "x"\nduration_s = [\n', ["not valid TOML"]),
    ],
)
def test_bad_scenario_files_name_file_field_and_range(tmp_path, body, expected):
    path = tmp_path / "bad.toml"
    path.write_text(body)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg
    for part in expected:
        assert part in msg


def test_unknown_scenario_name_lists_the_known_ones():
    with pytest.raises(ScenarioError, match="icing_stall"):
        load_scenario("no_such_scenario")
