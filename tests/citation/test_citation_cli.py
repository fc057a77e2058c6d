"""`sfe damage` through the installed console script (contract: docs/INTERFACES.md)."""
import json
import subprocess

import numpy as np
import pytest


def sfe(*args):
    return subprocess.run(["sfe", *args], capture_output=True, text=True, timeout=120)


def test_damage_json_contract():
    r = sfe("damage", "--tail-loss", "25", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["schema"] == "sfe/damage/v1"
    assert out["mass_kg"] == pytest.approx(5477, rel=1e-3)                       # N1
    assert set(out["J_kgm2"]) == {"xx", "yy", "zz", "zx"}
    assert out["J_kgm2"]["zx"] == pytest.approx(2301, rel=0.01)
    assert out["x_cg_m"] == pytest.approx(6.7518, rel=1e-3)
    assert out["z_cg_m"] == pytest.approx(-0.0502, rel=1e-2)
    assert out["thrust_arm_m"] == pytest.approx(0.6786, rel=1e-3)
    assert out["vt_tip_chord_m"] == pytest.approx(1.465)
    assert {"Cnb", "Cnr", "CYb", "Clb", "Clr", "CYr", "Cma", "Cndr"} <= set(out["derivatives"])
    lon, lat = out["trim"]["longitudinal"], out["trim"]["lateral"]
    trimmed = np.array(lon["trimmed"])
    assert trimmed.shape == (len(lon["theta_deg"]), len(lon["alpha_deg"])) == (20, 49)
    thrust = np.array(lon["thrust_N"], dtype=float)
    assert np.isnan(thrust[~trimmed]).all() and np.isfinite(thrust[trimmed]).all()
    assert lon["count"] == trimmed.sum() and not lon["pseudo_trim"]
    assert lat["beta_range_deg"][0] < 0 < lat["beta_range_deg"][1]


def test_damage_total_loss_and_plot(tmp_path):
    png = tmp_path / "damage.png"
    r = sfe("damage", "--tail-loss", "100", "--mach", "0.4", "--altitude-m", "10000", "--json", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["vt_tip_chord_m"] is None and out["mass_kg"] == pytest.approx(5299, rel=1e-3)
    assert out["trim"]["longitudinal"]["pseudo_trim"] and out["trim"]["longitudinal"]["count"] > 0
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("args, field", [(["--tail-loss", "120"], "--tail-loss"),
                                         (["--tail-loss", "10", "--mach", "0.95"], "--mach"),
                                         (["--tail-loss", "10", "--altitude-m", "-50"], "--altitude-m"),
                                         (["--tail-loss", "ten"], "--tail-loss"),
                                         ([], "--tail-loss")])
def test_damage_bad_input_exits_2(args, field):
    r = sfe("damage", *args)
    assert r.returncode == 2
    assert field in r.stderr
