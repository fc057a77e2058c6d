"""Benchmark of the 5 s forward + backward V-gamma tubes (issue 3, Performance).

Prints, per grid: wall time of the forward + backward pair (median of --repeat warm calls, the
same for every mode, numpy included) for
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
(full / concurrent); their product is numpy / concurrent. The reference solve takes minutes on 2
cores; it is cached in --reference-file and reused when its settings match.

    python bench/reach.py [--grids 101 201] [--reference 801] [--repeat 7] [--quick]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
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

V_RANGE, GAMMA_RANGE, HORIZON = (45.0, 150.0), (-0.4, 0.4), 5.0


def problem(n: int, model):
    grid = Grid((GAMMA_RANGE[0], V_RANGE[0]), (GAMMA_RANGE[1], V_RANGE[1]), (n, n))
    gamma, V = grid.axes
    # the target rectangle is fixed from the 101 x 101 trim envelope so every grid solves the same problem
    coarse = Grid((GAMMA_RANGE[0], V_RANGE[0]), (GAMMA_RANGE[1], V_RANGE[1]), (101, 101))
    lo, hi = rectangle_in(coarse, trim_margin(model, coarse.axes[1], coarse.axes[0]))
    return grid, sets.rectangle(grid, lo, hi), (lo, hi)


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
)


def pair(grid, hamiltonian, target, settings, mode):
    changes, side_by_side = MODES[mode]
    settings = replace(settings, **changes)
    if side_by_side:
        return solve_concurrently([(grid, hamiltonian, target, HORIZON, d) for d in ("backward", "forward")], settings)
    return [solve(grid, hamiltonian, target, HORIZON, d, settings) for d in ("backward", "forward")]


def timed(repeat, f):
    f()  # first call: kernels loaded from numba's cache
    walls, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        walls.append(time.perf_counter() - t)
    return float(np.median(walls)), float(np.min(walls)), out


def reference(n_ref, model, hamiltonian, path: Path):
    settings = replace(ENVELOPE_SETTINGS, cfl=0.75, dtype="float64", n_outputs=1, band_cells=0)
    if path.exists():
        z = np.load(path)
        if int(z["n"]) == n_ref and str(z["settings"]) == repr(settings):
            return z["backward"], z["forward"], float(z["solve_s"])
    grid, target, _ = problem(n_ref, model)
    t = time.perf_counter()
    tubes = pair(grid, hamiltonian, target, settings, "parallel")
    solve_s = time.perf_counter() - t
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        n=n_ref,
        settings=repr(settings),
        backward=tubes[0].final <= 0,
        forward=tubes[1].final <= 0,
        solve_s=solve_s,
    )
    return tubes[0].final <= 0, tubes[1].final <= 0, solve_s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grids", type=int, nargs="+", default=[101, 201])
    ap.add_argument("--reference", type=int, default=801, help="fine reference grid (0: skip accuracy)")
    ap.add_argument(
        "--reference-file",
        type=Path,
        default=Path(os.environ.get("SFE_BENCH_REF", Path.home() / ".cache" / "sfe" / "reach_reference.npz")),
    )
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--numpy-all", action="store_true", help="run the numpy baseline on every grid")
    ap.add_argument("--quick", action="store_true", help="smoke run: 101 x 101 only, 1 timed call, no reference")
    args = ap.parse_args(argv)
    if args.quick:
        args.grids, args.repeat, args.reference = [101], 1, 0

    model = vgamma_model(load_rcam())
    hamiltonian = vgamma_hamiltonian(model)
    print(
        f"V-gamma RCAM nominal, V {V_RANGE} m/s x gamma {GAMMA_RANGE} rad, horizon {HORIZON} s, "
        f"WENO5 + TVD-RK3, CFL {ENVELOPE_SETTINGS.cfl}, {ENVELOPE_SETTINGS.dtype}, band {ENVELOPE_SETTINGS.band_cells} cells; "
        f"{os.cpu_count()} cores"
    )
    ref = None
    if args.reference:
        t = time.perf_counter()
        ref = reference(args.reference, model, hamiltonian, args.reference_file)
        print(
            f"reference {args.reference}x{args.reference} (CFL 0.75, float64): solve {ref[2]:.1f} s "
            f"(obtained in {time.perf_counter() - t:.1f} s here)"
        )
    print(
        f"{'grid':>5} {'mode':>11} {'pair median':>12} {'pair min':>9} {'steps':>6} {'Mcell-upd/s':>12} "
        f"{'ns/c-stage':>10} {'IoU bwd':>8} {'IoU fwd':>8}"
    )
    for n in args.grids:
        grid, target, _ = problem(n, model)
        modes = [m for m in MODES if m != "numpy" or n == args.grids[0] or args.numpy_all]
        runs = {
            mode: timed(args.repeat, partial(pair, grid, hamiltonian, target, ENVELOPE_SETTINGS, mode))
            for mode in modes
        }
        for mode, (median, best, tubes) in runs.items():
            steps = tubes[0].steps
            rate = 2 * n * n * steps / median / 1e6
            stage_ns = median / (2 * n * n * steps * ENVELOPE_SETTINGS.order) * 1e9  # wall, per cell-stage
            acc = ""
            if ref is not None and (args.reference - 1) % (n - 1) == 0:
                k = (args.reference - 1) // (n - 1)
                acc = f"{iou(tubes[0].final <= 0, ref[0][::k, ::k]):8.4f} {iou(tubes[1].final <= 0, ref[1][::k, ::k]):8.4f}"
            print(
                f"{n:>5} {mode:>11} {median * 1e3:10.1f}ms {best * 1e3:7.1f}ms {steps:>6} {rate:12.1f} {stage_ns:10.2f} {acc}"
            )
        for label, slow, fast in FACTORS:
            if slow in runs:
                print(f"{n:>5} factor {label:>20}: {slow} / {fast} = {runs[slow][0] / runs[fast][0]:6.1f}x")
    print("goals (issue 3): 101 pair <= 80 ms, 201 pair <= 450 ms; peer IoU 0.983/0.988 (101), 0.993/0.993 (201)")
    return 0


if __name__ == "__main__":
    configure_process()  # numba / OpenMP settings before the first kernel (core/runtime_env.py)
    sys.exit(main())
