"""`sfe envelope` and `sfe db` through the installed console script (contract: docs/INTERFACES.md)."""

import json
import subprocess
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.colors import to_hex
from matplotlib.contour import ContourSet

from core.condition import AircraftCondition
from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, maneuvering_envelope, trim_margin
from core.rcam.parameters import load_rcam
from core.rcam.trim import trim_envelope
from core.rcam.vgamma import vgamma_model
from core.scenario import condition_at, load_scenario
from server.cli import main
from server.commands.envelope import SETS, edge_warnings, grid_edges_touched


def sfe(*args, env=None):
    return subprocess.run(["sfe", *args], capture_output=True, text=True, timeout=300, env=env)


@pytest.mark.slow
def test_envelope_json_contract():
    r = sfe("envelope", "--json", "--scenario", "icing", "--V-mps", "45:150:36", "--gamma-deg", "-20:20:29")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["schema"] == "sfe/envelope/v1"
    assert len(out["V_mps"]) == 36 and len(out["gamma_deg"]) == 29
    for key in ("target", "trim", "forward", "backward", "safe"):
        assert np.array(out[key]).shape == (29, 36), key
    safe, fwd, bwd = (np.array(out[k]) for k in ("safe", "forward", "backward"))
    assert np.array_equal(safe, fwd & bwd) and safe.any()
    assert out["horizon_s"] == 5.0 and out["solve_s"] >= 0.0  # a wall time: reported, not judged


FIG9_LAYERS = {
    "backward": "tab:orange",
    "forward": "tab:green",
    "safe": "tab:purple",
    "trim": "tab:gray",
    "target": "tab:blue",
}


def test_envelope_plot_side_by_side(tmp_path, saved_figures, capsys):
    """Fig. 9: one panel per scenario (--compare nominal, then --scenario), each set's zero contour
    in its colour, within one cell of the set's nodes; in the PNG each outline sits where its data
    puts it inside the panel (within 3 px). The forward outline is mostly under the safe one
    (safe = forward & backward and forward lies almost inside backward): only its pixels' presence,
    inside its own box, is checked."""
    png = tmp_path / "fig9.png"
    V, gamma = np.linspace(45.0, 150.0, 36), np.radians(np.linspace(-20.0, 20.0, 29))
    assert (
        main(
            [
                "envelope",
                "--scenario",
                "icing_stall",
                "--V-mps",
                "45:150:36",
                "--gamma-deg",
                "-20:20:29",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    assert f"plot written to {png}" in capsys.readouterr().out
    (saved,) = saved_figures
    assert [ax.get_title() for ax in saved.figure.axes] == ["nominal: 5 s envelope", "icing_stall: 5 s envelope"]
    assert saved.figure.axes[0].get_ylabel() == "gamma [deg]"
    dV, dg = V[1] - V[0], np.degrees(gamma[1] - gamma[0])
    for ax, name in zip(saved.figure.axes, ("nominal", "icing_stall"), strict=True):
        assert ax.get_xlabel() == "V [m/s]"
        env = maneuvering_envelope(vgamma_model(load_rcam(), condition_at(load_scenario(name))), V, gamma)
        G, VV = np.meshgrid(np.degrees(env.gamma), env.V, indexing="ij")
        outlines = {
            to_hex(c.get_edgecolor()[0]): c for c in ax.collections if isinstance(c, ContourSet) and not c.filled
        }
        for key, colour in FIG9_LAYERS.items():
            drawn = np.concatenate([path.vertices for path in outlines[to_hex(colour)].get_paths()])
            mask = getattr(env, key)
            np.testing.assert_allclose(
                [drawn[:, 0].min(), drawn[:, 0].max()], [VV[mask].min(), VV[mask].max()], atol=dV
            )
            np.testing.assert_allclose([drawn[:, 1].min(), drawn[:, 1].max()], [G[mask].min(), G[mask].max()], atol=dg)
            expected, pixels = saved.data_box(ax, drawn[:, 0], drawn[:, 1]), saved.drawn_box(ax, colour)
            if key == "forward":
                assert np.all(pixels[[0, 2]] >= expected[[0, 2]] - 3) and np.all(pixels[[1, 3]] <= expected[[1, 3]] + 3)
            else:
                np.testing.assert_allclose(pixels, expected, atol=3.0, err_msg=f"{name} {key}")


@pytest.mark.slow
def test_envelope_warns_when_a_set_touches_the_grid_edge():
    """On -20..20 deg the nominal backward, forward and safe sets run into both gamma edges and the
    45 m/s edge (the issue's "V 45.0..94.3, gamma -22.9..22.9"): a warning per set on stderr and in
    the JSON; on 30..200 m/s, -60..60 deg every set lies inside and nothing is said."""
    r = sfe("envelope", "--json", "--V-mps", "45:150:36", "--gamma-deg", "-20:20:29")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["touches_grid_edge"] == {"trim": False, "target": False, "backward": True, "forward": True, "safe": True}
    assert len(out["warnings"]) == 3 and all(w in r.stderr for w in out["warnings"])
    assert "safe set touches the grid edge at V = 45 m/s, gamma = -20.0 deg, gamma = 20.0 deg" in r.stderr
    r = sfe("envelope", "--json", "--V-mps", "30:200:35", "--gamma-deg", "-60:60:25")
    out = json.loads(r.stdout)
    assert not any(out["touches_grid_edge"].values()) and out["warnings"] == [] and "warning" not in r.stderr


def test_grid_edges_touched_names_each_edge():
    m = np.zeros((5, 7), dtype=bool)
    m[1:4, 2:5] = True
    assert grid_edges_touched(m) == []
    m[0, 3] = m[2, 6] = True
    assert grid_edges_touched(m) == ["V_max", "gamma_min"]
    m[4, 0] = True
    assert grid_edges_touched(m) == ["V_min", "V_max", "gamma_min", "gamma_max"]
    env = SimpleNamespace(
        V=np.linspace(40.0, 100.0, 7),
        gamma=np.radians(np.linspace(-10.0, 10.0, 5)),
        **{k: np.zeros((5, 7), dtype=bool) for k in SETS},
    )
    env.forward = m
    touches, warnings = edge_warnings(env)
    assert touches == {k: k == "forward" for k in SETS}
    assert warnings == [
        "forward set touches the grid edge at V = 40 m/s, V = 100 m/s, gamma = -10.0 deg, "
        "gamma = 10.0 deg: it may extend beyond the grid (widen --V-mps / --gamma-deg)"
    ]


def test_envelope_bad_input_exits_2():
    r = sfe("envelope", "--horizon-s", "100")
    assert r.returncode == 2 and "horizon" in r.stderr
    r = sfe("envelope", "--V-mps", "45:150:5")
    assert r.returncode == 2 and "--V-mps" in r.stderr


def test_db_info_of_missing_file_exits_2(tmp_path):
    r = sfe("db", "info", str(tmp_path / "none.npz"))
    assert r.returncode == 2 and "sfe db build" in r.stderr


def test_trim_margin_sign_is_the_stable_trim_envelope():
    """The implicit trim function marks exactly the nodes core/rcam/trim.py calls stable and trimmable."""
    for cond, phi in (
        (AircraftCondition(), 0.0),
        (AircraftCondition(0.8, 1.2, np.radians(8.0)), 0.4),
        (AircraftCondition(i_h_rad=np.radians(-8.0)), 0.0),
    ):
        model = vgamma_model(load_rcam(), cond)
        assert np.array_equal(
            trim_margin(model, DEFAULT_V, DEFAULT_GAMMA, phi) <= 0,
            trim_envelope(model, DEFAULT_V, DEFAULT_GAMMA, phi).safe_trim,
        )
