"""`sfe damage` through the installed console script (contract: docs/INTERFACES.md)."""

import json
import subprocess

import numpy as np
import pytest

from server.cli import main


def sfe(*args):
    return subprocess.run(["sfe", *args], capture_output=True, text=True, timeout=120)


def test_damage_json_contract():
    r = sfe("damage", "--tail-loss", "25", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["schema"] == "sfe/damage/v1"
    assert out["mass_kg"] == pytest.approx(5477, rel=1e-3)  # N1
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


def test_damage_total_loss_and_plot(tmp_path, saved_figures, capsys):
    """100 % loss at Mach 0.4, 10000 m: the JSON, and the figure's three panels. Fig. 11 panel: each
    derivative's curve (and its 100 % star) where its values put it in the PNG (within the star's
    8 px), Cnbeta crossing zero between 50 and 55 % (N2); Fig. 15 panel: the 18 pseudo-trim points
    (N5) coloured, nowhere else in the panel; lateral panel: nothing trims."""
    png = tmp_path / "damage.png"
    assert (
        main(["damage", "--tail-loss", "100", "--mach", "0.4", "--altitude-m", "10000", "--json", "--plot", str(png)])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["vt_tip_chord_m"] is None and out["mass_kg"] == pytest.approx(5299, rel=1e-3)
    lon = out["trim"]["longitudinal"]
    assert lon["pseudo_trim"] and lon["count"] == 18
    (saved,) = saved_figures
    derivatives, trim, lateral = saved.figure.axes[:3]
    assert [ax.get_title() for ax in (derivatives, trim, lateral)] == [
        "derivatives (Fig. 11, alpha = 0)",
        "pseudo-trim envelope, 18 points",
        "lateral trim set, 0 points",
    ]
    curves = {}
    for line in derivatives.get_lines():
        curves.setdefault(line.get_color(), []).append(line)
    labelled = {lines[0].get_label(): lines for lines in curves.values() if len(lines) == 2}
    assert sorted(labelled) == sorted(("Cnb", "Cnr", "CYb", "Clb", "Clr", "Cma"))
    for name, lines in labelled.items():
        x, y = (np.concatenate([getattr(line, f"get_{a}data")() for line in lines]) for a in "xy")
        np.testing.assert_allclose(
            saved.drawn_box(derivatives, lines[0].get_color()),
            saved.data_box(derivatives, x, y),
            atol=8.0,
            err_msg=name,
        )
    loss, cnb = labelled["Cnb"][0].get_data()
    assert loss[cnb > 0].max() == 50.0 and loss[cnb < 0].min() == 55.0
    alpha, theta = np.array(lon["alpha_deg"]), np.array(lon["theta_deg"])
    A, TH = np.meshgrid(alpha, theta)
    trimmed = np.array(lon["trimmed"])
    half = np.array([np.diff(alpha).mean(), np.diff(theta).mean()]) / 2
    cells = saved.data_box(
        trim, np.r_[A[trimmed] - half[0], A[trimmed] + half[0]], np.r_[TH[trimmed] - half[1], TH[trimmed] + half[1]]
    )
    np.testing.assert_allclose(saved.drawn_box(trim, None), cells, atol=2.0)
    assert [t.get_text() for t in lateral.texts] == ["no trimmed sideslip"]


@pytest.mark.parametrize(
    "args, field",
    [
        (["--tail-loss", "120"], "--tail-loss"),
        (["--tail-loss", "10", "--mach", "0.95"], "--mach"),
        (["--tail-loss", "10", "--altitude-m", "-50"], "--altitude-m"),
        (["--tail-loss", "ten"], "--tail-loss"),
        ([], "--tail-loss"),
    ],
)
def test_damage_bad_input_exits_2(args, field):
    r = sfe("damage", *args)
    assert r.returncode == 2
    assert field in r.stderr
