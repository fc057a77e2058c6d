"""`sfe db build|query --aircraft citation` (server/commands/citation_db.py): the stand-alone entry
point, the hook that `sfe db` installs, and bad input."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import pytest

from server.commands import citation_db


def run(*argv, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "server.commands.citation_db", *argv], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.slow
def test_build_resume_and_query(tmp_path):
    store = str(tmp_path / "cit.zarr")
    common = ["--store", store, "--motion", "lateral", "--nodes", "31", "--horizon-s", "0.5", "--tail-losses", "0,50"]
    first = run("build", *common, "--scheduler", "serial", "--json", "--no-progress")
    assert first.returncode == 0, first.stderr
    out = json.loads(first.stdout)
    assert out["schema"] == "sfe/db-build/v1" and len(out["computed"]) == 10 and not out["failed"]
    again = run("build", *common, "--scheduler", "serial", "--json", "--no-progress")
    resumed = json.loads(again.stdout)
    assert not resumed["computed"] and sorted(resumed["skipped"]) == sorted(out["computed"])
    q = run(
        "query",
        "--store",
        store,
        "--motion",
        "lateral",
        "--mach",
        "0.35",
        "--tail-loss",
        "25",
        "--horizon-s",
        "0.5",
        "--damage-degree",
        "1",
        "--json",
    )
    assert q.returncode == 0, q.stderr
    res = json.loads(q.stdout)
    assert res["schema"] == "sfe/db-query/v1"
    assert sum(c["weight"] for c in res["cases"]) == pytest.approx(1.0)
    assert {(c["mach"], c["tail_loss_percent"]) for c in res["cases"]} == {
        (0.3, 0.0),
        (0.3, 50.0),
        (0.4, 0.0),
        (0.4, 50.0),
    }
    assert (
        0.0 < res["backward_percent_inside"] < 100.0 and res["backward_query_s"] >= 0.0
    )  # wall time: reported, not judged
    bad = run("query", "--store", store, "--motion", "lateral", "--mach", "0.5", "--json")
    assert bad.returncode == 2 and "mach 0.5 is outside the database range [0.2, 0.4]" in bad.stderr


def test_bad_arguments_exit_2(tmp_path):
    r = run("build", "--tail-losses", "0,120", "--store", str(tmp_path / "x.zarr"))
    assert r.returncode == 2 and "--tail-losses" in r.stderr
    r = run("query", "--store", str(tmp_path / "missing.zarr"))
    assert r.returncode == 2 and "no such envelope store" in r.stderr
    for cells, message in (("3", "must be 0 (off) or in [5, 64]"), ("1.5", "is not a whole number of cells")):
        r = run("build", "--band-cells", cells, "--store", str(tmp_path / "x.zarr"))
        assert r.returncode == 2 and "--band-cells" in r.stderr and message in r.stderr
    assert not (tmp_path / "x.zarr").exists()


def test_install_hook_routes_citation_and_keeps_the_rcam_command(monkeypatch):
    """What `sfe db` does: its own build parser (with its own --horizon-s default), then
    citation_db.install(build_parser, verbs); each aircraft keeps its own horizon default."""
    seen = {}
    monkeypatch.setattr(citation_db, "run_build", lambda args: seen.update(vars(args)) or "citation build")
    parser = argparse.ArgumentParser(prog="sfe db")
    verbs = parser.add_subparsers(dest="db_command")
    build_p = verbs.add_parser("build")
    build_p.add_argument("--horizon-s", type=float, default=5.0)
    build_p.set_defaults(func=lambda args: ("rcam build", args.horizon_s))
    citation_db.install(build_p, verbs)
    args = parser.parse_args(["build"])
    assert args.func(args) == ("rcam build", 5.0)
    args = parser.parse_args(["build", "--horizon-s", "2"])
    assert args.func(args) == ("rcam build", 2.0)
    args = parser.parse_args(["build", "--aircraft", "citation", "--nodes", "21", "--scheduler", "tcp://10.0.0.1:8786"])
    assert args.func(args) == "citation build"
    assert seen["horizon_s"] == 1.5 and seen["nodes"] == 21 and seen["scheduler"] == "tcp://10.0.0.1:8786"
    args = parser.parse_args(["query", "--mach", "0.35"])
    assert args.aircraft == "citation" and args.mach == 0.35
