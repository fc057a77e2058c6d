"""The numba / OpenMP process settings are applied by the entry points, not by importing core, and
reach the worker processes (spawned: the server's exact-solve worker, Dask's local workers)."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numba

from core.runtime_env import configure_process

REPO = Path(__file__).resolve().parents[2]
NAMES = ("NUMBA_CPU_FEATURES", "OMP_WAIT_POLICY")


def test_importing_core_and_the_solver_sets_nothing_process_wide():
    env = {k: v for k, v in os.environ.items() if k not in NAMES}
    env["PYTHONPATH"] = str(REPO)
    code = (
        "import json, os, core, core.hj.solver, core.rcam.envelope, server.runtime; "
        f"print(json.dumps([name in os.environ for name in {list(NAMES)!r}]))"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == [False, False]


def test_defaults_are_set_and_given_to_an_imported_numba(monkeypatch):
    for name in NAMES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(numba.config, "CPU_FEATURES", None)
    configure_process()
    features = os.environ["NUMBA_CPU_FEATURES"]
    assert features.endswith(",-prefer-256-bit") and features.count(",") > 1
    assert numba.config.CPU_FEATURES == features
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"


def test_values_the_user_set_win(monkeypatch):
    monkeypatch.setenv("NUMBA_CPU_FEATURES", "+avx2")
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    monkeypatch.setattr(numba.config, "CPU_FEATURES", "+avx2")
    configure_process()
    assert (os.environ["NUMBA_CPU_FEATURES"], os.environ["OMP_WAIT_POLICY"]) == ("+avx2", "ACTIVE")
    assert numba.config.CPU_FEATURES == "+avx2"


def test_a_spawned_worker_inherits_the_settings():
    """server/runtime.py starts its exact-solve worker with the spawn context after `sfe` configured
    the process (conftest.py does the same here): the worker sees the same values."""
    configure_process()
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        seen = [pool.submit(os.getenv, name).result() for name in NAMES]
    assert seen == [os.environ[name] for name in NAMES]
