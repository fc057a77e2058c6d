"""The coarse first envelope of a fresh server (issue 16): the level-set scheme on the plain-numpy
backend with the Hamiltonian's own source run on arrays (core/rcam/hamiltonian.py `ARRAY_VALUES`),
31 x 31 nodes. It must compile nothing, give the same values as the compiled Hamiltonian field,
and a safe set close to the exact 101 x 101 one."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from core.hj import Grid, sets
from core.hj.solver import solve
from core.rcam.envelope import (
    COARSE_GAMMA,
    COARSE_SETTINGS,
    COARSE_V,
    coarse_envelope,
    maneuvering_envelope,
    target_function,
    trim_margin,
)
from core.rcam.hamiltonian import vgamma_hamiltonian
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model

REPO = Path(__file__).resolve().parents[2]
SIGMAS = {"nominal": None, "robust": np.diag([1e-5, 1e-4, 1e-3, 1e-4, 1e-3])}


@pytest.fixture(scope="module")
def model():
    return vgamma_model(load_rcam())


@pytest.mark.parametrize("name", SIGMAS)
def test_array_hamiltonian_equals_the_compiled_field(model, name):
    """One backward solve on the numpy backend, H from ARRAY_VALUES vs from the generated kernel's
    hamiltonian_field: the same source, so the same float32 values."""
    grid = Grid.from_axes(COARSE_GAMMA, COARSE_V)
    h = vgamma_hamiltonian(model, 0.3, 0.0, SIGMAS[name])
    target, _ = target_function(grid, trim_margin(model, COARSE_V, COARSE_GAMMA, 0.3))
    arrays = solve(grid, h, target, 5.0, "backward", COARSE_SETTINGS).final
    compiled = solve(grid, replace(h, array_value=None), target, 5.0, "backward", COARSE_SETTINGS).final
    np.testing.assert_allclose(arrays, compiled, rtol=0, atol=1e-6)
    assert (arrays <= 0).sum() > 100


@pytest.mark.parametrize("name", SIGMAS)
def test_coarse_safe_set_inside_and_close_to_the_exact_one(model, name):
    """At the coarse nodes the exact (101 x 101, narrow band) safe set has 367-374 nodes at 17 deg
    bank; the coarse one lies inside it, missing at most 6 % of it (measured IoU 0.948 / 0.957)."""
    sigma = SIGMAS[name]
    coarse = coarse_envelope(model, phi=0.3, sigma=sigma)
    exact = maneuvering_envelope(model, phi=0.3, sigma=sigma)
    nodes = np.stack(np.meshgrid(COARSE_GAMMA, COARSE_V, indexing="ij"), axis=-1)
    at = {
        k: RegularGridInterpolator((exact.gamma, exact.V), getattr(exact, k))(nodes)
        for k in ("forward_value", "backward_value")
    }
    exact_safe = (at["forward_value"] <= 0) & (at["backward_value"] <= 0)
    assert coarse.source == "coarse" and coarse.safe.shape == (31, 31)
    assert not (coarse.safe & ~exact_safe).any()
    assert sets.iou(coarse.safe, exact_safe) >= 0.94


def test_coarse_envelope_compiles_nothing(tmp_path):
    """In a process with empty numba and kernel caches the coarse envelope writes no cache file and
    generates no kernel module."""
    code = (
        "import json, sys; from core.rcam.envelope import coarse_envelope; "
        "from core.rcam.parameters import load_rcam; from core.rcam.vgamma import vgamma_model; "
        "env = coarse_envelope(vgamma_model(load_rcam()), phi=0.2); "
        "print(json.dumps({'safe': int(env.safe.sum()), "
        "'kernels': [m for m in sys.modules if m.startswith('sfe_hj')]}))"
    )
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
        "SFE_KERNEL_DIR": str(tmp_path / "kernels"),
        "PYTHONPATH": str(REPO),
    }
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["safe"] > 100 and result["kernels"] == []
    written = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert written == [], written


def test_the_coarse_envelope_spans_another_aircrafts_exact_grid():
    """The server solves another aircraft's envelopes on its own speed axis (server.runtime.speed_axis:
    54-246 m/s for JSBSim's 737); the coarse first envelope spans that axis too, so the 737's first
    envelopes are not cut at the RCAM's 150 m/s (the level-flight speeds of its safe set reach past it)."""
    from core.rcam.parameters import load_aircraft
    from server.runtime import speed_axis

    params = load_aircraft("737")
    V = speed_axis(params)
    env = coarse_envelope(vgamma_model(params), extent=((V[0], V[-1]), (-0.4, 0.4)))
    assert env.V.size == 31 and env.V[0] == V[0] and env.V[-1] == V[-1]
    level = env.safe[np.argmin(np.abs(env.gamma))]
    assert level.any() and env.V[level].max() > 160.0, env.V[level]
