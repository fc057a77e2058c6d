"""Offline side of the envelope database of seed 001 (Fig. 1): a resumable Dask build of a case list.

A database is a list of cases (anything with a `coords` dict, the case's key in the store), each
solved by a *case function* (any picklable callable `case -> CaseResult`) and kept in an
`EnvelopeStore` (core/envdb/store.py). `build` runs the pending cases through Dask: a
`dask.distributed.LocalCluster` by default, an existing cluster by its scheduler address, or
in-process ("serial"). A case whose function raises ValueError (e.g. no trim set to start from) is
reported as failed and stored as nothing. Cases already complete in the store are skipped, so an
interrupted build resumes where it stopped; results are written by the client as they arrive (one
writer, no locks), and a tqdm bar shows progress. The solver is deterministic cell by cell, so a
database built on a cluster equals the serial one bit for bit (tests/envdb/test_envelope_db_dask.py).
The Citation's cases and case function are in core/citation/cases.py.
"""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numba as nb

from core.envdb.store import CaseResult, EnvelopeStore, case_id
from core.runtime_env import configure_process


@dataclass
class BuildReport:
    computed: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # case id -> why (e.g. no trim set to start from)
    wall_s: float = 0.0
    scheduler: str = ""


def _run_case(case_function: Callable, case, threads: int) -> CaseResult:
    """Worker side: pin numba's thread count (no oversubscription of the cores), then solve."""
    if threads:
        nb.set_num_threads(max(1, min(threads, nb.config.NUMBA_NUM_THREADS)))
    result = case_function(case)
    if result.coords != case.coords:
        raise ValueError(f"case function returned coords {result.coords}, expected {case.coords}")
    return result.with_distances()


def build(
    store: EnvelopeStore,
    cases: Sequence,
    case_function: Callable,
    scheduler: str = "local",
    n_workers: int = 2,
    threads_per_case: int = 1,
    progress: bool = True,
) -> BuildReport:
    """Solve every case not yet complete in `store` (module docstring). `scheduler`: "local" (a
    LocalCluster of `n_workers` processes), "serial" (this process), or a scheduler address."""
    t0 = time.perf_counter()
    report = BuildReport(scheduler=scheduler)
    pending: list = []
    for case in cases:
        cid = case_id(case.coords)
        if store.has(cid):
            report.skipped.append(cid)
        else:
            pending.append(case)
    from tqdm import tqdm

    bar = tqdm(
        total=len(pending),
        desc=f"envelope cases ({len(report.skipped)} already stored)",
        unit="case",
        file=sys.stderr,
        disable=not progress,
    )
    try:
        if scheduler == "serial":
            for case in pending:
                try:
                    report.computed.append(store.write(_run_case(case_function, case, 0)))
                except ValueError as err:
                    report.failed[case_id(case.coords)] = str(err)
                bar.update(1)
        elif pending:
            _build_distributed(store, pending, case_function, scheduler, n_workers, threads_per_case, report, bar)
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - t0
    return report


def _build_distributed(store, pending, case_function, scheduler, n_workers, threads, report, bar):
    from dask.distributed import Client, LocalCluster, as_completed

    if scheduler == "local":
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        cluster, client = None, Client(scheduler)
    try:
        # the workers of a cluster started elsewhere did not inherit this process's numba / OpenMP
        # settings (core/runtime_env.py); a LocalCluster's did, and there this changes nothing
        client.run(configure_process)
        futures = [
            client.submit(_run_case, case_function, case, threads, pure=False, key=f"case-{case_id(case.coords)}")
            for case in pending
        ]
        by_key = {f.key: c for f, c in zip(futures, pending, strict=True)}
        for future in as_completed(futures):
            err = future.exception()
            if isinstance(err, ValueError):
                report.failed[case_id(by_key[future.key].coords)] = str(err)
            elif err is not None:
                raise err
            else:
                report.computed.append(store.write(future.result()))
            future.release()
            bar.update(1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
