"""Every shipped scenario flown to its end as the crew's autopilot flies it (issue 16): above its
terrain, or ended by the ground-contact flag, never below it silently; altitude held within the
band each scenario states here (measured with seed 0, excitation on); a ground contact ends the
run with the flag, the time and a sensor log that says so."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from core.atmosphere import FPM_PER_MPS, FT_PER_M
from core.rcam.truth.simulator import Simulator
from core.scenario import list_scenarios, validate_scenario
from core.sensor_log import read_sensor_log
from server.cli import main

# Altitude band [ft] about the initial altitude over the whole flight. Measured: nominal -23/+36,
# icing -39/+50, stabilizer -6 deg -40/+42, -8 deg -45/+42, icing_stall -359/+50: at 45 s the
# stall angle drops to 8 deg below the 9-10 deg then flown, and the recovery (alpha protection,
# speed up to 98 m/s) costs altitude before the hold takes it back. airspeed_bias (a sensor
# fault: the autopilot flies on the truth) and thrust_limit_50 (level flight at 75 m/s needs less
# than half the thrust) fly as nominal: -23/+36 ft.
ALTITUDE_BAND_FT = {
    "nominal": 50.0,
    "airspeed_bias": 50.0,
    "thrust_limit_50": 50.0,
    "icing": 75.0,
    "stab_misalignment_6": 75.0,
    "stab_misalignment_8": 75.0,
    "icing_stall": 450.0,
}
MIN_VS_FPM = -3000.0  # measured worst: -2480 fpm (icing_stall recovery), nominal -799 fpm


@dataclass(frozen=True)
class Flight:
    altitude_m: np.ndarray  # every 0.1 s
    vs_mps: np.ndarray
    terrain_m: float
    initial_m: float
    ground_contact: bool
    end_s: float


def fly(scenario, seed: int = 0) -> Flight:
    sim = Simulator(scenario, seed=seed)
    h, vs = [], []
    while sim.t_s < scenario.duration_s - 1e-9 and not sim.ground_contact:
        sim.step(10)
        t = sim.truth()
        h.append(t.altitude_m)
        vs.append(t.vs_mps)
    return Flight(
        np.array(h),
        np.array(vs),
        scenario.terrain_elevation_m,
        scenario.initial.altitude_m,
        sim.ground_contact,
        sim.t_s,
    )


SHIPPED = [sc for sc in list_scenarios() if sc.aircraft == "rcam"]


@pytest.fixture(scope="module")
def flights() -> dict[str, Flight]:
    return {sc.name: fly(sc) for sc in SHIPPED}


def test_every_shipped_scenario_has_a_stated_band():
    assert {sc.name for sc in SHIPPED} == set(ALTITUDE_BAND_FT)
    assert all(sc.initial.altitude_m - sc.terrain_elevation_m >= 900.0 for sc in SHIPPED)  # 3000 ft and up


@pytest.mark.parametrize("name", sorted(ALTITUDE_BAND_FT))
def test_scenario_flies_to_its_end_above_terrain_within_its_band(flights, name):
    f = flights[name]
    dev_ft = (f.altitude_m - f.initial_m) * FT_PER_M
    print(
        f"{name}: altitude {dev_ft.min():+.0f}/{dev_ft.max():+.0f} ft about {f.initial_m * FT_PER_M:.0f} ft, "
        f"lowest {(f.altitude_m.min() - f.terrain_m) * FT_PER_M:.0f} ft above terrain, "
        f"vertical speed down to {f.vs_mps.min() * FPM_PER_MPS:.0f} fpm"
    )
    assert not f.ground_contact and f.end_s == pytest.approx(next(s.duration_s for s in SHIPPED if s.name == name))
    assert f.altitude_m.min() > f.terrain_m
    assert np.abs(dev_ft).max() < ALTITUDE_BAND_FT[name]
    assert f.vs_mps.min() * FPM_PER_MPS > MIN_VS_FPM


def _descent_into_terrain(**initial):
    return validate_scenario(
        {
            "name": "cfit",
            "duration_s": 60.0,
            "terrain_elevation_m": 300.0,
            "initial": {"tas_mps": 75.0, "altitude_m": 400.0, **initial},
            "events": [{"at_s": 1.0, "kind": "pilot", "gamma_deg": -5.0}],
        }
    )


def test_ground_contact_ends_the_run_with_the_flag_and_the_time():
    """-5 deg at 75 m/s from 100 m above the terrain: contact after about 100 / (75 sin 5 deg) =
    15 s plus the few seconds the flight-path loop takes to get there; the state stays at the
    contact (within one 10 ms step below the terrain), only the clock runs on."""
    sim = Simulator(_descent_into_terrain(), seed=0, excitation=False)
    sim.run_until(60.0)
    assert sim.ground_contact and 15.0 < sim.ground_contact_t_s < 25.0
    t = sim.truth()
    assert t.ground_contact
    step_m = 75.0 * math.sin(math.radians(5.5)) * sim.dt
    assert 300.0 - step_m <= t.altitude_m <= 300.0
    x = sim.x.copy()
    sim.step(100)
    np.testing.assert_array_equal(sim.x, x)
    assert sim.t_s == pytest.approx(61.0)
    rec = Simulator(_descent_into_terrain(), seed=0, excitation=False).record(60.0)
    assert rec.sensors.shape[0] == round(sim.ground_contact_t_s * 100)


def test_sfe_simulate_reports_the_ground_contact(tmp_path, capsys):
    scenario = tmp_path / "cfit.toml"
    scenario.write_text(
        'name = "cfit"\nduration_s = 60.0\nterrain_elevation_m = 300.0\n'
        "[initial]\ntas_mps = 75.0\naltitude_m = 400.0\n"
        '[[events]]\nat_s = 1.0\nkind = "pilot"\ngamma_deg = -5.0\n'
    )
    log = tmp_path / "cfit.csv"
    assert main(["simulate", "--scenario", str(scenario), "--out", str(log), "--no-excitation"]) == 0
    out = capsys.readouterr().out
    assert "GROUND CONTACT at t = " in out
    meta = read_sensor_log(log).metadata
    assert meta["ground_contact"] == "True" and 15.0 < float(meta["ground_contact_t_s"]) < 25.0
    assert meta["terrain_elevation_m"] == "300.0"


def test_a_start_at_or_below_the_terrain_is_an_error():
    with pytest.raises(ValueError, match="must lie above terrain_elevation_m"):
        validate_scenario({"name": "buried", "terrain_elevation_m": 500.0, "initial": {"altitude_m": 400.0}})
