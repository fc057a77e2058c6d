"""Benchmark: Citation II reachable sets at the paper's sizes (seed 001 Tables 3 and 6) and database
queries (issue 8).

* longitudinal alpha-theta-q, 100^3 nodes, T = 1 s, forward + backward (goal: pair <= 15 s);
* lateral beta-r, 200^2 nodes, T = 1 s, forward + backward (goal: pair <= 0.5 s);
* an interpolated database query on a 100^3 database (goal: <= 10 ms).

The product pair uses the database's settings (core.citation.cases.CitationCase: WENO5 + RK3, CFL 1.2,
a 16-cell narrow band); the every-cell solve of the same grid is the yardstick of its masks (IoU at
each output time) and gives the kernel's cost per cell-stage. Times are wall times after a warm-up
that compiles (or loads) the kernels; a pair runs its two directions side by side, one
single-threaded kernel each (core.citation.reach.envelopes); cell-updates/s counts every node x time
steps x Runge-Kutta stages (for a banded solve an effective rate: frozen nodes count too).
Baseline, in the same process and on the same grid: the plain-numpy backend of the identical
scheme (core/hj/solver.py `backend="numpy"`), every cell, one thread, one direction after the
other, warm (its first call is in the warm-up). The product's speed-up over it is printed as its
factors, one row each: the compiled kernel alone (numpy / compiled per cell-stage, both every cell,
one thread, one direction after the other, over the first KERNEL_HORIZON_S: numpy over the whole
second would take tens of minutes at 100^3), the second core alone (that / the two directions side
by side) and the band alone (every cell / the product's band), each pair timed alike (lateral:
medians of LATERAL_REPEATS; longitudinal: one run each); the product's factor is their product.

The coarse-to-fine pair (core/hj/refine.py: a coarse every-cell solve on about half the nodes per
axis is the far field of a fine axis-scaled narrow band, core/hj/axis_band.py) is timed alike,
with its factor over the product's 16-cell band on its own row and its IoU against the every-cell
solve and the refined reference beside the product's.

    python bench/citation_reach.py [--quick] [--longitudinal-only] [--no-numpy-factors] [--longitudinal-reference 2] [--lateral-reference 3]

--quick: 31^3 / 61^2, for a smoke run. The reference options score the masks against the grid
refined K times (grid convergence; cached in ~/.cache/sfe after the first, long, solve).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from core.runtime_env import configure_process  # noqa: E402

configure_process()  # numba / OpenMP settings before numba is imported (core/runtime_env.py)

import numba  # noqa: E402
import numpy as np  # noqa: E402

from core.citation import reach  # noqa: E402
from core.citation.cases import CitationCase  # noqa: E402
from core.citation.database import open_database  # noqa: E402
from core.citation.model import citation_model  # noqa: E402
from core.envdb.interpolate import Method  # noqa: E402
from core.envdb.store import CaseResult, EnvelopeStore  # noqa: E402
from core.hj import refine  # noqa: E402
from core.hj.sets import iou  # noqa: E402
from core.hj.solver import SolverSettings, solve, solve_concurrently  # noqa: E402


def solve_pair(model, motion, shape, settings, side_by_side=True, repeats=1, horizon_s=1.0):
    """Forward and backward tubes over `horizon_s`; wall time of one pair, the median of `repeats`."""
    system, target = reach.reduced_case(model, motion, shape)
    ham = system.hamiltonian()
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        if settings.backend == "numpy" or not side_by_side:
            tubes = {d: solve(system.grid, ham, target.values, horizon_s, d, settings) for d in ("forward", "backward")}
        else:  # the product path (core.citation.reach.envelopes): both directions side by side
            pair = solve_concurrently(
                [(system.grid, ham, target.values, horizon_s, d) for d in ("forward", "backward")], settings
            )
            tubes = dict(zip(("forward", "backward"), pair, strict=True))
        walls.append(time.perf_counter() - t0)
    wall = float(np.median(walls))
    cells = int(np.prod(shape))
    updates = sum(t.steps for t in tubes.values()) * cells * settings.order
    return system, target, tubes, wall, updates


def two_level_pair(model, shape, settings, level):
    """The coarse-to-fine pair (core/hj/refine.py) on the longitudinal grid `shape`; wall time of
    the solves alone (coarse and fine), as `solve_pair` times its own."""
    system, target = reach.reduced_case(model, "longitudinal", shape)
    coarse, coarse_target = reach.reduced_case(model, "longitudinal", level.coarse_grid(system.grid).shape)
    fine_job = (system.grid, system.hamiltonian(), target.values)
    coarse_job = (coarse.grid, coarse.hamiltonian(), coarse_target.values)
    t0 = time.perf_counter()
    forward, backward = refine.solve_pair(fine_job, coarse_job, 1.0, settings, level)
    wall = time.perf_counter() - t0
    updates = (forward.steps + backward.steps) * int(np.prod(shape)) * settings.order
    return {"forward": forward, "backward": backward}, wall, updates


LATERAL_REPEATS = 5
KERNEL_HORIZON_S = 0.1


def report(label, wall, updates, goal=None):
    goal_txt = "" if goal is None else f"  (goal <= {goal:g} s: {'met' if wall <= goal else 'NOT met'})"
    print(
        f"{label:52s} {wall:8.3f} s  {updates / wall / 1e6:8.1f} M cell-updates/s  "
        f"{1e9 * wall / updates:6.2f} ns/cell-stage{goal_txt}"
    )
    return 1e9 * wall / updates


def speed_up_factors(model, motion, shape, every, every_wall, product_wall, repeats=1):
    """The product's speed-up over the numpy baseline as its factors (module docstring), one row
    each, every time on `shape` with `repeats` as the product's rows."""
    one_thread = dataclasses.replace(every, parallel=False)
    kernel = {}
    for label, s in (("numpy", dataclasses.replace(one_thread, backend="numpy")), ("compiled", one_thread)):
        *_, wall, u = solve_pair(model, motion, shape, s, False, repeats, KERNEL_HORIZON_S)
        kernel[label] = report(
            f"  {label}, every cell, 1 thread, one direction after the other, {KERNEL_HORIZON_S:g} s", wall, u
        )
    *_, serial_wall, u = solve_pair(model, motion, shape, one_thread, False, repeats)
    report("  compiled, every cell, 1 thread, one direction after the other", serial_wall, u)
    factors = {
        "compiled kernel alone (per cell-stage)": kernel["numpy"] / kernel["compiled"],
        f"second core alone ({numba.get_num_threads()} threads)": serial_wall / every_wall,
        "band alone": every_wall / product_wall,
    }
    factors["product (all three)"] = float(np.prod(list(factors.values())))
    for label, factor in factors.items():
        print(f"  factor {label:40s} {factor:7.1f}x")


def masks_of(tubes) -> dict:
    """{direction: (n_times, *shape) masks v <= 0} of a pair of tubes."""
    return {d: t.values <= 0 for d, t in tubes.items()}


def agreement(tubes, masks) -> str:
    """IoU of the tubes' masks against `masks` (as `masks_of` gives) at each output time after 0."""
    return "   ".join(
        f"{d} " + " ".join(f"{iou(tubes[d].values[j] <= 0, masks[d][j]):.4f}" for j in range(1, len(tubes[d].times)))
        for d in ("forward", "backward")
    )


def variant_row(model, motion, shape, settings, label, every_masks, goal, repeats=1):
    """A pair with other settings than the product's, and its masks against the every-cell solve's
    (`every_masks`: masks_of that pair)."""
    _, _, tubes, wall, updates = solve_pair(model, motion, shape, settings, repeats=repeats)
    report(f"{motion} {shape} {label} pair", wall, updates, goal)
    print(
        f"  IoU vs every-cell solve at t = 0.25 .. 1 s: {agreement(tubes, every_masks)} "
        f"(steps {tubes['forward'].steps}/{tubes['backward'].steps})"
    )
    return tubes


def reference(model, motion, shape, refine: int, settings, path: Path):
    """Masks {v <= 0} of the tubes at the output times on the grid refined `refine` times (every
    coarse node is a fine node), every cell, with `settings`; cached at `path`."""
    n = tuple((k - 1) * refine + 1 for k in shape)
    if path.exists():
        z = np.load(path)
        if tuple(z["shape"]) == n:
            return {d: z[d] for d in ("forward", "backward")}, float(z["solve_s"])
    _, _, tubes, wall, _ = solve_pair(model, motion, n, dataclasses.replace(settings, band_cells=0, n_outputs=4))
    coarse = (slice(None),) + (slice(None, None, refine),) * len(n)
    masks = {d: m[coarse] for d, m in masks_of(tubes).items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, shape=n, solve_s=wall, **masks)
    return masks, wall


def score_against_reference(model, motion, shape, refine, settings, rows, note):
    """Print the IoU of each row's masks against the refined grid's at every output time."""
    path = Path.home() / ".cache" / "sfe" / f"citation_{motion}_reference_{shape[0]}x{refine}.npz"
    ref, ref_s = reference(model, motion, shape, refine, settings, path)
    times = next(iter(rows.values()))["forward"].times[1:]
    fine = "x".join(str((k - 1) * refine + 1) for k in shape)
    print(
        f"  IoU against the {fine} reference ({note}; solve {ref_s:.0f} s) at t = "
        f"{', '.join(f'{t:g}' for t in times)} s:"
    )
    for label, row in rows.items():
        print(f"    {label:22s} {agreement(row, ref)}")


def query_bench(system, target, tubes):
    """A 100^3 database of 6 cases: the solved case written under six lattice coordinates (the
    query cost does not depend on what the arrays hold), then timed queries."""
    with tempfile.TemporaryDirectory() as tmp:
        store = EnvelopeStore(Path(tmp) / "bench.zarr")
        result = CaseResult(
            coords={},
            grid=system.grid,
            axes=reach.LONGITUDINAL_AXES,
            units=reach.LONGITUDINAL_UNITS,
            horizons_s=tubes["forward"].times,
            target=target.values,
            forward=tubes["forward"].values,
            backward=tubes["backward"].values,
        )
        result.with_distances()
        for m, h, d in (
            (0.3, 0.0, 0.0),
            (0.4, 0.0, 0.0),
            (0.4, 5000.0, 0.0),
            (0.4, 0.0, 25.0),
            (0.4, 0.0, 50.0),
            (0.4, 0.0, 75.0),
        ):
            result.coords = {"motion": "longitudinal", "mach": m, "altitude_m": h, "tail_loss_percent": d}
            store.write(result)
        db = open_database("longitudinal", store)
        q = dict(mach=0.4, altitude_m=0.0, tail_loss_percent=40.0, horizon_s=1.0, method=Method(damage_degree=2))
        t0 = time.perf_counter()
        db.value("backward", **q)
        cold = time.perf_counter() - t0
        times = []
        for loss in (40.0, 60.0, 10.0, 40.0, 60.0):
            t0 = time.perf_counter()
            v = db.value("backward", 0.4, 0.0, loss, 1.0, Method(damage_degree=2))
            times.append(time.perf_counter() - t0)
        warm = float(np.median(times))
        t0 = time.perf_counter()
        for _ in range(20):
            db.value_at("backward", np.radians([[5.0], [3.0], [2.0]]), 0.4, 0.0, 40.0, 1.0)
        point = (time.perf_counter() - t0) / 20
        t0 = time.perf_counter()
        for _ in range(20):
            db.percent_inside("backward", **q)
        metric = (time.perf_counter() - t0) / 20
        print(
            f"query, 100^3 field, 3 cases (quadratic in loss): first (reads Zarr) {1e3 * cold:7.2f} ms, "
            f"cached {1e3 * warm:6.2f} ms (goal <= 10 ms: {'met' if warm <= 0.010 else 'NOT met'}), "
            f"{100 * np.count_nonzero(v <= 0) / v.size:.1f} % inside"
        )
        print(
            f"query, value at one state (40 % loss: 3 cases): {1e3 * point:.3f} ms; "
            f"size metric only: {1e3 * metric:.3f} ms"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="31^3 / 61^2 instead of 100^3 / 200^2")
    parser.add_argument("--longitudinal-only", action="store_true", help="skip the lateral rows and the query bench")
    parser.add_argument(
        "--no-numpy-factors",
        action="store_true",
        help="skip the factor rows over the numpy baseline (at 100^3 its 0.1 s take minutes on a loaded machine)",
    )
    parser.add_argument(
        "--longitudinal-reference",
        type=int,
        default=0,
        metavar="K",
        help="also score the longitudinal masks against the grid refined K times (K = 2: "
        "199^3 with the product's kernel every cell, about 15 min on 2 cores, cached); 0: skip",
    )
    parser.add_argument(
        "--lateral-reference",
        type=int,
        default=0,
        metavar="K",
        help="also score the lateral masks against the grid refined K times (K = 3: "
        "598^2, about 7 min on 2 cores, cached in ~/.cache/sfe); 0: skip",
    )
    args = parser.parse_args()
    lon_shape = (31,) * 3 if args.quick else reach.LONGITUDINAL_SHAPE
    lat_shape = (61,) * 2 if args.quick else reach.LATERAL_SHAPE
    lon_goal, lat_goal = (None, None) if args.quick else (15.0, 0.5)  # the goals are for the full sizes
    model = citation_model(0.0, 0.4, 0.0)
    print(f"numba threads: {numba.get_num_threads()}; Mach 0.4 sea level, nominal Citation II, T = 1 s")
    # the product's settings (core.citation.cases.CitationCase: WENO5 + RK3, CFL 1.2, 16-cell band)
    weno = dataclasses.replace(CitationCase("longitudinal", 0.4, 0.0, 0.0).solver_settings(), n_outputs=4)
    every = dataclasses.replace(weno, band_cells=0)
    eno = dataclasses.replace(every, scheme="eno2", order=2)
    print(f"product settings: {weno.scheme} RK{weno.order} CFL {weno.cfl:g}, {weno.band_cells}-cell band, {weno.dtype}")
    level = refine.TwoLevel()
    for motion, small in (("longitudinal", (15, 15, 15)), ("lateral", (21, 21))):  # compile / load kernels
        for s in (weno, eno, dataclasses.replace(every, parallel=False), dataclasses.replace(every, backend="numpy")):
            solve_pair(model, motion, small, s, side_by_side=False)
            solve_pair(model, motion, small, s)
    two_level_pair(model, (15, 15, 15), every, level)

    system, target, tubes, wall, updates = solve_pair(model, "longitudinal", lon_shape, weno)
    report(f"longitudinal {lon_shape} WENO5 + RK3 pair, {weno.band_cells}-cell band", wall, updates, lon_goal)
    print(
        f"  steps per direction {tubes['forward'].steps}/{tubes['backward'].steps}, forward "
        f"{reach.percent_inside(tubes['forward'].final):.1f} %, backward {reach.percent_inside(tubes['backward'].final):.1f} % "
        f"of the grid"
    )
    _, _, every_lon, w, u = solve_pair(model, "longitudinal", lon_shape, every)
    report("  every cell (no band)", w, u, lon_goal)
    every_lon_masks = masks_of(every_lon)
    print(f"  product vs every cell, IoU at t = 0.25 .. 1 s: {agreement(tubes, every_lon_masks)}")
    if not args.no_numpy_factors:
        speed_up_factors(model, "longitudinal", lon_shape, every, w, wall)
    two_lon, two_wall, two_updates = two_level_pair(model, lon_shape, every, level)
    coarse_shape = level.coarse_grid(system.grid).shape
    report(
        f"longitudinal {lon_shape} coarse-to-fine pair ({coarse_shape[0]}^3 every cell + axis band {level.band.period}"
        f"/{level.band.margin})",
        two_wall,
        two_updates,
        lon_goal,
    )
    print(f"  factor coarse-to-fine over the {weno.band_cells}-cell band {wall / two_wall:7.2f}x")
    print(
        f"  coarse-to-fine vs every cell, IoU at t = 0.25 .. 1 s: {agreement(two_lon, every_lon_masks)} "
        f"(steps {two_lon['forward'].steps}/{two_lon['backward'].steps})"
    )
    eno_lon = variant_row(model, "longitudinal", lon_shape, eno, "ENO2 + RK2, every cell", every_lon_masks, lon_goal)
    if args.longitudinal_reference:
        # float32 at CFL 1.2 (the product's kernel, every cell): float64 at CFL 0.75 would take ~45 min
        score_against_reference(
            model,
            "longitudinal",
            lon_shape,
            args.longitudinal_reference,
            every,
            {
                f"WENO5, {weno.band_cells}-cell band": tubes,
                "WENO5, coarse-to-fine": two_lon,
                "WENO5, every cell": every_lon,
                "ENO2, every cell": eno_lon,
            },
            "WENO5 + RK3, CFL 1.2, float32, every cell",
        )

    if args.longitudinal_only:
        return
    # the lateral pairs take a second or less: medians of LATERAL_REPEATS against the VM's noise
    _, _, lat_tubes, lat_wall, lat_updates = solve_pair(model, "lateral", lat_shape, weno, repeats=LATERAL_REPEATS)
    report(f"lateral {lat_shape} WENO5 + RK3 pair, {weno.band_cells}-cell band", lat_wall, lat_updates, lat_goal)
    print(f"  steps per direction {lat_tubes['forward'].steps}/{lat_tubes['backward'].steps}")
    _, _, every_lat, w, u = solve_pair(model, "lateral", lat_shape, every, repeats=LATERAL_REPEATS)
    report("  every cell (no band)", w, u, lat_goal)
    every_lat_masks = masks_of(every_lat)
    print(f"  product vs every cell, IoU at t = 0.25 .. 1 s: {agreement(lat_tubes, every_lat_masks)}")
    if not args.no_numpy_factors:
        speed_up_factors(model, "lateral", lat_shape, every, w, lat_wall, LATERAL_REPEATS)
    rows = {
        f"WENO5, {weno.band_cells}-cell band": lat_tubes,
        "WENO5, every cell": every_lat,
        "WENO5, 8-cell band": variant_row(
            model,
            "lateral",
            lat_shape,
            dataclasses.replace(weno, band_cells=8),
            "WENO5 + RK3, 8-cell band",
            every_lat_masks,
            lat_goal,
            LATERAL_REPEATS,
        ),
        "ENO2, every cell": variant_row(
            model, "lateral", lat_shape, eno, "ENO2 + RK2, every cell", every_lat_masks, lat_goal, LATERAL_REPEATS
        ),
    }
    if args.lateral_reference:
        score_against_reference(
            model,
            "lateral",
            lat_shape,
            args.lateral_reference,
            SolverSettings(cfl=0.75, dtype="float64"),
            rows,
            "CFL 0.75, float64, every cell",
        )

    query_bench(system, target, tubes)


if __name__ == "__main__":
    main()
