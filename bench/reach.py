"""Benchmark of the 5 s forward + backward V-gamma tubes (issue 3, Performance).

Prints, per grid: wall time of the forward + backward pair (median and min of --repeat warm calls,
the same for every mode, numpy included) and this process's CPU time (median; it stays meaningful
on a machine loaded by other work, wall time does not) for
  * `numpy`:      the identical scheme in plain numpy, every cell, one direction after the other
                  (the in-process baseline; 101 x 101 only unless --numpy-all, it is ~40x slower),
  * `serial`:     the compiled kernel, every cell, one thread, one direction after the other,
  * `full`:       the compiled kernel, every cell, the two directions side by side on two cores,
  * `concurrent`: the product path (core.rcam.envelope): as `full` with the narrow band of
                  ENVELOPE_SETTINGS (solve_concurrently),
  * `parallel`:   both directions one after the other, each stage split over all cores (prange),
the cell updates per second (nodes x time steps / s, counting each direction), the wall time per
cell and Runge-Kutta stage (median pair / (2 nodes x steps x stages)) and the IoU of the masks
against a fine-grid reference (default 801 x 801, WENO5 + TVD-RK3, CFL 0.75, float64), sampled
at the coarse nodes. The product's speed-up over numpy is then split into its factors, one row
each: the kernel alone (numpy / serial), the second core alone (serial / full) and the band alone
(full / concurrent); their product is numpy / concurrent; then parallel against concurrent (both
cores on each tube against one core per tube). The reference solve takes minutes on 2
cores; it is cached in --reference-file and reused when its settings match.

Two domains: `product` (the envelope's own grid, V 45..150 m/s x gamma +-0.4 rad, the inscribed
rectangle target) and `peer` (the JAX level-set peer's grid of issue 19, V 30..110 m/s x gamma
+-25 deg, the trim envelope itself as target). For the peer's domain the product call
(core.rcam.envelope.maneuvering_envelope, target "trim") is also timed as a user sees it: warm
(median of --repeat calls) and in a new `python` process solving once, its kernel load included
(`new-process`: the first call's solve_s, its kernel load included; the ratio to the warm call on
its own row), and as the server's worker runs it (`env-allcore`: each tube on all cores).

    python bench/reach.py [--domains product peer] [--grids 101 201] [--reference 801] [--repeat 7] [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.hj import Grid, sets, solve  # noqa: E402
from core.hj.sets import iou  # noqa: E402
from core.hj.solver import solve_concurrently  # noqa: E402
from core.rcam.envelope import ENVELOPE_SETTINGS, rectangle_in, trim_margin  # noqa: E402
from core.rcam.hamiltonian import vgamma_hamiltonian  # noqa: E402
from core.rcam.parameters import load_rcam  # noqa: E402
from core.rcam.vgamma import vgamma_model  # noqa: E402
from core.runtime_env import configure_process  # noqa: E402

HORIZON = 5.0


@dataclass(frozen=True)
class Domain:
    """A bench problem: the V-gamma extent and the target (core.rcam.envelope.TARGETS)."""

    V: tuple[float, float]  # m/s
    gamma: tuple[float, float]  # rad
    target: str

    def grid(self, n: int) -> Grid:
        return Grid((self.gamma[0], self.V[0]), (self.gamma[1], self.V[1]), (n, n))


DOMAINS = {
    "product": Domain((45.0, 150.0), (-0.4, 0.4), "rectangle"),
    "peer": Domain((30.0, 110.0), (math.radians(-25.0), math.radians(25.0)), "trim"),
}


def problem(n: int, model, domain: Domain):
    grid = domain.grid(n)
    gamma, V = grid.axes
    if domain.target == "trim":  # the trim margin is a continuous function: the same set on every grid
        return grid, trim_margin(model, V, gamma)
    # the target rectangle is fixed from the 101 x 101 trim envelope so every grid solves the same problem
    coarse = domain.grid(101)
    lo, hi = rectangle_in(coarse, trim_margin(model, coarse.axes[1], coarse.axes[0]))
    return grid, sets.rectangle(grid, lo, hi)


# mode -> (settings changes against ENVELOPE_SETTINGS, directions side by side on two cores)
MODES = {
    "numpy": ({"backend": "numpy", "band_cells": 0}, False),
    "serial": ({"band_cells": 0, "parallel": False}, False),
    "full": ({"band_cells": 0}, True),
    "concurrent": ({}, True),
    "parallel": ({"parallel": True}, False),
}
FACTORS = (
    ("kernel alone", "numpy", "serial"),
    ("second core alone", "serial", "full"),
    ("band alone", "full", "concurrent"),
    ("product (all three)", "numpy", "concurrent"),
    ("all cores per tube", "concurrent", "parallel"),
)


def pair(grid, hamiltonian, target, settings, mode):
    changes, side_by_side = MODES[mode]
    settings = replace(settings, **changes)
    if side_by_side:
        return solve_concurrently([(grid, hamiltonian, target, HORIZON, d) for d in ("backward", "forward")], settings)
    return [solve(grid, hamiltonian, target, HORIZON, d, settings) for d in ("backward", "forward")]


def timed(repeat, f):
    """(median wall, min wall, median CPU time of this process, last result) of `repeat` calls
    after a first one; CPU time counts both threads of a side-by-side pair (and stays meaningful
    when other jobs load the machine, where wall time does not)."""
    f()  # first call: kernels loaded from numba's cache
    walls, cpus, out = [], [], None
    for _ in range(repeat):
        t, cpu = time.perf_counter(), time.process_time()
        out = f()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - cpu)
    return float(np.median(walls)), float(np.min(walls)), float(np.median(cpus)), out


def numerics(settings) -> str:
    """What decides the reference's masks (not how the kernel is run: backend, threads, loading)."""
    return repr([getattr(settings, k) for k in ("scheme", "order", "cfl", "n_outputs", "tube", "dtype", "band_cells")])


def reference(n_ref, model, hamiltonian, domain: Domain, path: Path):
    # hj_reachability's TVD-RK3 at CFL 0.75 whatever the product steps with (ENVELOPE_SETTINGS.order)
    settings = replace(ENVELOPE_SETTINGS, order=3, cfl=0.75, dtype="float64", n_outputs=1, band_cells=0)
    if path.exists():
        z = np.load(path)
        if int(z["n"]) == n_ref and str(z["settings"]) == numerics(settings) and str(z["domain"]) == repr(domain):
            return z["backward"], z["forward"], float(z["solve_s"])
    grid, target = problem(n_ref, model, domain)
    t = time.perf_counter()
    tubes = pair(grid, hamiltonian, target, settings, "parallel")
    solve_s = time.perf_counter() - t
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        n=n_ref,
        settings=numerics(settings),
        domain=repr(domain),
        backward=tubes[0].final <= 0,
        forward=tubes[1].final <= 0,
        solve_s=solve_s,
    )
    return tubes[0].final <= 0, tubes[1].final <= 0, solve_s


NEW_PROCESS = """
import json, sys, time
sys.path.insert(0, {root!r})
from core.runtime_env import configure_process
configure_process()
import numpy as np
from core.rcam.envelope import maneuvering_envelope
from core.rcam.parameters import load_rcam
from core.rcam.vgamma import vgamma_model
model = vgamma_model(load_rcam())
V, gamma = np.linspace({v0}, {v1}, {n}), np.linspace({g0}, {g1}, {n})
t, cpu = time.perf_counter(), time.process_time()
env = maneuvering_envelope(model, V, gamma, target={target!r})
print(json.dumps({{"wall": time.perf_counter() - t, "cpu": time.process_time() - cpu, "solve_s": env.solve_s}}))
"""


def envelope_call(model, domain: Domain, n: int, all_cores: bool = False):
    """The product call of the envelope: `sfe envelope`'s (all_cores False: the tubes side by side
    on the ahead-of-time kernels) or the server worker's (True: each tube on all cores)."""
    from core.rcam.envelope import maneuvering_envelope

    gamma, V = domain.grid(n).axes
    return maneuvering_envelope(model, V, gamma, horizon_s=HORIZON, target=domain.target, all_cores=all_cores)


def new_process_pair(domain: Domain, n: int) -> dict:
    """One envelope call in a fresh `python` (kernels loaded from the on-disk cache, not compiled:
    the warm calls of this process have compiled them if needed)."""
    code = NEW_PROCESS.format(
        root=str(Path(__file__).resolve().parents[1]),
        v0=domain.V[0],
        v1=domain.V[1],
        g0=domain.gamma[0],
        g1=domain.gamma[1],
        n=n,
        target=domain.target,
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def sampled_iou(tubes, ref, n_ref: int, n: int) -> str:
    """IoU of backward and forward masks against the reference sampled at the coarse nodes."""
    if ref is None or (n_ref - 1) % (n - 1):
        return ""
    k = (n_ref - 1) // (n - 1)
    return f"{iou(tubes[0] <= 0, ref[0][::k, ::k]):8.4f} {iou(tubes[1] <= 0, ref[1][::k, ::k]):8.4f}"


def bench_domain(name: str, args, model, hamiltonian) -> None:
    domain = DOMAINS[name]
    ref = None
    if args.reference:
        t = time.perf_counter()
        path = args.reference_file.with_name(f"{args.reference_file.stem}_{name}{args.reference_file.suffix}")
        ref = reference(args.reference, model, hamiltonian, domain, path)
        print(
            f"{name}: reference {args.reference}x{args.reference} (CFL 0.75, float64): solve {ref[2]:.1f} s "
            f"(obtained in {time.perf_counter() - t:.1f} s here)"
        )
    print(
        f"{name}: V {domain.V} m/s x gamma ({domain.gamma[0]:.4f}, {domain.gamma[1]:.4f}) rad, target {domain.target}"
    )
    print(
        f"{'grid':>5} {'mode':>11} {'pair median':>12} {'pair min':>9} {'CPU':>8} {'steps':>6} {'Mcell-upd/s':>12} "
        f"{'ns/c-stage':>10} {'IoU bwd':>8} {'IoU fwd':>8}"
    )
    for n in args.grids:
        grid, target = problem(n, model, domain)
        modes = [m for m in MODES if m != "numpy" or n == args.grids[0] or args.numpy_all]
        runs = {
            mode: timed(args.repeat, partial(pair, grid, hamiltonian, target, ENVELOPE_SETTINGS, mode))
            for mode in modes
        }
        for mode, (median, best, cpu, tubes) in runs.items():
            steps = tubes[0].steps
            rate = 2 * n * n * steps / median / 1e6
            stage_ns = median / (2 * n * n * steps * ENVELOPE_SETTINGS.order) * 1e9  # wall, per cell-stage
            acc = sampled_iou([t.final for t in tubes], ref, args.reference, n)
            print(
                f"{n:>5} {mode:>11} {median * 1e3:10.1f}ms {best * 1e3:7.1f}ms {cpu * 1e3:6.1f}ms {steps:>6} "
                f"{rate:12.1f} {stage_ns:10.2f} {acc}"
            )
        for label, slow, fast in FACTORS:
            if slow in runs:
                print(f"{n:>5} factor {label:>20}: {slow} / {fast} = {runs[slow][0] / runs[fast][0]:6.1f}x")
        if domain.target != "trim":
            continue
        # the product call as a user sees it, warm and from a new process (same grid, band, threads)
        median, best, cpu, env = timed(args.repeat, partial(envelope_call, model, domain, n))
        first = [new_process_pair(domain, n) for _ in range(args.new_processes)]
        first_solve, first_cpu = (float(np.median([f[k] for f in first])) for k in ("solve_s", "cpu"))
        acc = sampled_iou([env.backward_value, env.forward_value], ref, args.reference, n)
        blank = f"{'':>6} {'':>12} {'':>10}"
        print(f"{n:>5} {'envelope':>11} {median * 1e3:10.1f}ms {best * 1e3:7.1f}ms {cpu * 1e3:6.1f}ms {blank} {acc}")
        print(f"{n:>5} {'  solve_s':>11} {env.solve_s * 1e3:10.1f}ms (last warm call)")
        every = timed(args.repeat, partial(envelope_call, model, domain, n, all_cores=True))
        print(f"{n:>5} {'env-allcore':>11} {every[0] * 1e3:10.1f}ms {every[1] * 1e3:7.1f}ms {every[2] * 1e3:6.1f}ms")
        print(
            f"{n:>5} {'new-process':>11} {first_solve * 1e3:10.1f}ms {'':>9} {first_cpu * 1e3:6.1f}ms solve_s and "
            f"call CPU, median of {len(first)} processes"
        )
        print(
            f"{n:>5} factor {'first-call penalty':>20}: new-process / warm = {first_solve / env.solve_s:6.2f}x "
            f"solve_s, {first_cpu / cpu:6.2f}x CPU"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--domains", nargs="+", choices=sorted(DOMAINS), default=["product", "peer"])
    ap.add_argument("--grids", type=int, nargs="+", default=[101, 201])
    ap.add_argument("--reference", type=int, default=801, help="fine reference grid (0: skip accuracy)")
    ap.add_argument(
        "--reference-file",
        type=Path,
        default=Path(os.environ.get("SFE_BENCH_REF", Path.home() / ".cache" / "sfe" / "reach_reference.npz")),
        help="cache of the reference masks; one file per domain (the domain's name appended)",
    )
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--new-processes", type=int, default=3, help="fresh processes timed per grid (peer domain)")
    ap.add_argument("--numpy-all", action="store_true", help="run the numpy baseline on every grid")
    ap.add_argument("--quick", action="store_true", help="smoke run: 101 x 101 only, 1 timed call, no reference")
    args = ap.parse_args(argv)
    if args.quick:
        args.grids, args.repeat, args.reference, args.new_processes = [101], 1, 0, 1

    model = vgamma_model(load_rcam())
    hamiltonian = vgamma_hamiltonian(model)
    print(
        f"V-gamma RCAM nominal, horizon {HORIZON} s, WENO5 + TVD-RK{ENVELOPE_SETTINGS.order}, CFL {ENVELOPE_SETTINGS.cfl}, "
        f"{ENVELOPE_SETTINGS.dtype}, band {ENVELOPE_SETTINGS.band_cells} cells; {os.cpu_count()} cores"
    )
    for name in args.domains:
        bench_domain(name, args, model, hamiltonian)
    print(
        "goals (issue 19): peer 101 envelope warm <= 15 ms, new-process <= 20 ms at IoU >= 0.9853 / 0.9901; "
        "201 pair <= 60 ms"
    )
    return 0


if __name__ == "__main__":
    configure_process()  # numba / OpenMP settings before the first kernel (core/runtime_env.py)
    sys.exit(main())
