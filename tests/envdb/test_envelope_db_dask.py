"""A Citation envelope database built through Dask equals the same database built serially (issue 8),
both on the default LocalCluster and on an existing cluster reached by its scheduler address."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from core.citation.cases import paper_cases, solve_citation_case
from core.envdb.build import build
from core.envdb.store import FIELDS, EnvelopeStore

pytestmark = pytest.mark.slow

CASES = paper_cases(
    "lateral", losses=(0.0, 50.0), flight_conditions=[(0.3, 0.0), (0.4, 5000.0)], shape=(41, 41), horizon_s=0.5
)


def assert_same_database(a: EnvelopeStore, b: EnvelopeStore) -> None:
    assert a.case_ids() == b.case_ids() and len(a.case_ids()) == len(CASES)
    for cid in a.case_ids():
        x, y = a.read(cid), b.read(cid)
        for name in FIELDS:
            np.testing.assert_array_equal(x.array(name)[...], y.array(name)[...], err_msg=f"{cid} {name}")
        keep = lambda attrs: {k: v for k, v in attrs.items() if k != "solve_s"}  # noqa: E731
        assert keep(x.attrs) == keep(y.attrs)


def test_local_cluster_and_scheduler_address_equal_serial(tmp_path):
    from dask.distributed import LocalCluster

    serial = EnvelopeStore(tmp_path / "serial.zarr")
    report = build(serial, CASES, solve_citation_case, scheduler="serial", progress=False)
    assert len(report.computed) == len(CASES) and not report.failed

    local = EnvelopeStore(tmp_path / "local.zarr")
    report = build(local, CASES, solve_citation_case, scheduler="local", n_workers=2, progress=False)
    assert sorted(report.computed) == sorted(serial.case_ids())
    assert_same_database(serial, local)

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        remote = EnvelopeStore(tmp_path / "remote.zarr")
        build(remote, CASES[:2], solve_citation_case, scheduler=cluster.scheduler_address, progress=False)
        # resumed on the cluster: only the missing cases are solved
        report = build(remote, CASES, solve_citation_case, scheduler=cluster.scheduler_address, progress=False)
        assert len(report.computed) == len(CASES) - 2 and len(report.skipped) == 2
    assert_same_database(serial, remote)
