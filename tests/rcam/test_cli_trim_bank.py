"""`sfe trim` and `sfe bank` through the installed console script (contract: docs/INTERFACES.md)."""

import json
import resource
import subprocess

import numpy as np
import pytest
from matplotlib.colors import to_hex
from matplotlib.contour import ContourSet

from core.rcam.parameters import load_rcam
from core.rcam.trim import trim_envelope
from core.rcam.vgamma import vgamma_model
from core.scenario import condition_at, load_scenario
from server.cli import main


def sfe(*args):
    return subprocess.run(["sfe", *args], capture_output=True, text=True, timeout=120)


def test_trim_json_contract():
    r = sfe("trim", "--json", "--V-mps", "50:90:41", "--gamma-deg", "-10:10:21")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["schema"] == "sfe/trim/v1"
    assert len(out["V_mps"]) == 41 and len(out["gamma_deg"]) == 21
    trim = np.array(out["trimmable"])
    assert trim.shape == (21, 41)
    alpha = np.array(out["alpha_deg"], dtype=float)  # null -> nan
    assert np.isnan(alpha[~trim]).all() and np.isfinite(alpha[trim]).all()
    level = out["gamma_deg"].index(0.0)
    speeds = np.array(out["V_mps"])[trim[level]]
    assert speeds.min() == pytest.approx(54.0) and speeds.max() == pytest.approx(83.0)  # 53.3..83.3 on a 1 m/s grid


def test_trim_plot_and_compare(tmp_path, saved_figures, capsys):
    """Fig. 8: the icing_stall envelope (blue) and the nominal one (red) on the command's default
    grid; each outline encloses exactly its trimmable nodes (half a cell outside the outermost), and
    the PNG shows each outline there inside the axes (within 2 px): icing_stall starts 16 m/s to the
    right of nominal (L8)."""
    png = tmp_path / "fig8.png"
    assert main(["trim", "--scenario", "icing_stall", "--compare", "nominal", "--plot", str(png)]) == 0
    assert f"plot written to {png}" in capsys.readouterr().out
    (saved,) = saved_figures
    (ax,) = saved.figure.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("V [m/s]", "gamma [deg]")
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["icing_stall", "nominal"]
    V, gamma = np.linspace(40.0, 160.0, 121), np.linspace(-15.0, 15.0, 61)  # `sfe trim` defaults
    outlines = [c for c in ax.collections if isinstance(c, ContourSet) and not c.filled]
    left = {}
    for name, colour, outline in zip(("icing_stall", "nominal"), ("tab:blue", "tab:red"), outlines, strict=True):
        env = trim_envelope(vgamma_model(load_rcam(), condition_at(load_scenario(name))), V, np.radians(gamma))
        G, VV = np.meshgrid(gamma, V, indexing="ij")
        assert to_hex(outline.get_edgecolor()[0]) == to_hex(colour)
        drawn = np.concatenate([path.vertices for path in outline.get_paths()])
        np.testing.assert_allclose(
            [drawn[:, 0].min(), drawn[:, 0].max(), drawn[:, 1].min(), drawn[:, 1].max()],
            [
                VV[env.trimmable].min() - 0.5,
                VV[env.trimmable].max() + 0.5,
                G[env.trimmable].min() - 0.25,
                G[env.trimmable].max() + 0.25,
            ],
        )
        np.testing.assert_allclose(saved.drawn_box(ax, colour), saved.data_box(ax, drawn[:, 0], drawn[:, 1]), atol=2.0)
        left[name] = drawn[:, 0].min()
    assert left["icing_stall"] - left["nominal"] == pytest.approx(16.0)


def test_bank_json_reproduces_table3_with_ice():
    """L6: with ice phi_max at 75 m/s is about 50 deg; capped at 35 deg."""
    out = json.loads(sfe("bank", "--V-mps", "75", "--scenario", "icing", "--json").stdout)
    assert out["schema"] == "sfe/bank/v1"
    assert out["phi_max_deg"] == pytest.approx(50.0, abs=1.0)
    assert out["phi_max_capped_deg"] == pytest.approx(35.0)


def test_offline_commands_use_sea_level_unless_an_altitude_is_given():
    """The nominal scenario flies at 3000 ft, but `sfe bank` evaluates at the parameter file's
    sea-level density (Table 2, L5: about 60 deg at 75 m/s); --altitude-m 914.4 asks for the
    thinner air there (eq. 29 with rho(914 m): 56.5 deg)."""
    sea = json.loads(sfe("bank", "--V-mps", "75", "--json").stdout)
    high = json.loads(sfe("bank", "--V-mps", "75", "--altitude-m", "914.4", "--json").stdout)
    assert sea["phi_max_deg"] == pytest.approx(60.0, abs=1.0)
    assert high["phi_max_deg"] == pytest.approx(56.5, abs=0.1)


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


@pytest.mark.parametrize("args", [("bank", "--V-mps", "70", "--json"), ("limits", "--help")])
def test_cheap_commands_start_without_the_numerics(args):
    """A command imports only its own module, and that module its numerics inside `run`
    (server/cli.py): `sfe bank` measured 0.45 s of CPU (2.5 s when every command's imports were
    paid), `sfe limits --help` 0.10 s (2.6 s). CPU time, not wall time: the host is shared."""
    before = _children_cpu_s()
    r = sfe(*args)
    cpu = _children_cpu_s() - before
    assert r.returncode == 0, r.stderr
    assert cpu < (1.0 if args[0] == "bank" else 0.5), f"sfe {' '.join(args)}: {cpu:.2f} s CPU"


@pytest.mark.parametrize(
    "args, needle",
    [
        (["trim", "--V-mps", "90:50:10"], "LO < HI"),
        (["trim", "--V-mps", "fast"], "LO:HI:N"),
        (["trim", "--phi-deg", "95"], "[-80, 80]"),
        (["bank", "--V-mps", "75", "--scenario", "nope"], "unknown scenario"),
        (["bank"], "--V-mps"),
        (["trim", "--compare", "icing"], "--compare needs --plot"),
    ],
)
def test_bad_arguments_exit_2_with_a_clear_message(args, needle):
    r = sfe(*args)
    assert r.returncode == 2
    assert needle in r.stderr
