"""`sfe envelope` and `sfe db` through the installed console script (contract: docs/INTERFACES.md)."""
import json
import subprocess

import numpy as np
import pytest

from core.rcam.trim import trim_envelope
from core.rcam.parameters import load_rcam
from core.condition import AircraftCondition
from core.rcam.envelope import DEFAULT_GAMMA, DEFAULT_V, trim_margin
from core.rcam.vgamma import vgamma_model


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
    assert out["horizon_s"] == 5.0 and 0.0 < out["solve_s"] < 30.0


@pytest.mark.slow
def test_envelope_plot_side_by_side(tmp_path):
    png = tmp_path / "fig9.png"
    r = sfe("envelope", "--scenario", "icing_stall", "--V-mps", "45:150:36", "--gamma-deg", "-20:20:29",
            "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plot written" in r.stdout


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
    for cond, phi in ((AircraftCondition(), 0.0), (AircraftCondition(0.8, 1.2, np.radians(8.0)), 0.4),
                      (AircraftCondition(i_h_rad=np.radians(-8.0)), 0.0)):
        model = vgamma_model(load_rcam(), cond)
        assert np.array_equal(trim_margin(model, DEFAULT_V, DEFAULT_GAMMA, phi) <= 0,
                              trim_envelope(model, DEFAULT_V, DEFAULT_GAMMA, phi).safe_trim)
