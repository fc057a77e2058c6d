"""bench/trim: the closed-form trim sweep (seed 000 eq. 19, L1) against numerical trims.

Same 5029-point (V, gamma) grid, same model, same checks afterwards (bounds, elevator eq. 32,
stability) and the same repetition policy for every row: one warm-up run, then the median of
--repeat runs. Two baselines separate the two effects in the ratio: a per-point
scipy.optimize.root trim (one Python-level solve per point, as optimisation-based trim tools do)
and a vectorised Newton iteration on all points at once (numerical, but without the interpreter
overhead per point). Prints each time, each ratio and whether the trimmable and stable sets are
identical. The paper: 5029 points in 21 ms on a 2.6 GHz laptop.

    python bench/trim.py [--repeat 5] [--quick]
"""

from __future__ import annotations

import argparse
import time

from core.runtime_env import configure_process

configure_process()  # numba / OpenMP settings before numba is imported (core/runtime_env.py)

import numpy as np  # noqa: E402
from scipy.optimize import root  # noqa: E402

from core.rcam.parameters import load_rcam  # noqa: E402
from core.rcam.trim import elevator_trim, trim_envelope, trim_stable  # noqa: E402
from core.rcam.vgamma import dynamics, vgamma_model  # noqa: E402

V_GRID = np.linspace(40.0, 160.0, 107)
GAMMA_GRID = np.radians(np.linspace(-15.0, 15.0, 47))  # 107 x 47 = 5029 points
THRUST_SCALE = 1e5  # N: T / 1e5 and alpha [rad] are both O(1)


def checked_sets(model, V, gamma, T, alpha, solved):
    """Trimmable and stable masks from solved (T, alpha): the sweep's bounds, eq. 32 and stability."""
    de = elevator_trim(model, V, alpha, T)
    ok = (
        solved
        & (model.T_min <= T)
        & (T <= model.T_max)
        & (model.alpha_min <= alpha)
        & (alpha <= model.alpha_max)
        & (model.elevator_min <= de)
        & (de <= model.elevator_max)
    )
    return ok, ok & trim_stable(model, V, gamma, alpha)


def per_point_trim(model, V, gamma):
    """scipy.optimize.root (Levenberg-Marquardt) for (T, alpha) at every grid point in turn."""
    T = np.full((gamma.size, V.size), np.nan)
    alpha = np.full_like(T, np.nan)
    for i, g in enumerate(gamma):
        for j, v in enumerate(V):
            sol = root(lambda u, v=v, g=g: dynamics(model, v, g, u[0] * THRUST_SCALE, u[1]), x0=[1.5, 0.1], method="lm")
            if sol.success:
                T[i, j], alpha[i, j] = sol.x[0] * THRUST_SCALE, sol.x[1]
    G, VV = np.meshgrid(gamma, V, indexing="ij")
    return checked_sets(model, VV, G, T, alpha, np.isfinite(T))


def vectorised_newton_trim(model, V, gamma, iterations=20, tol=1e-10):
    """Newton on f(T, alpha) = 0 for all points at once, forward-difference Jacobian (2 x 2 per point)."""
    G, VV = np.meshgrid(gamma, V, indexing="ij")
    u = np.stack([np.full(G.shape, 1.5), np.full(G.shape, 0.1)])

    def f(u):
        return dynamics(model, VV, G, u[0] * THRUST_SCALE, u[1])

    h = 1e-7
    for _ in range(iterations):
        r = f(u)
        J = np.stack([(f(u + h * e[:, None, None]) - r) / h for e in np.eye(2)], axis=1)  # J[i, k] = dr_i/du_k
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        u = u - np.stack([J[1, 1] * r[0] - J[0, 1] * r[1], J[0, 0] * r[1] - J[1, 0] * r[0]]) / det
    solved = np.all(np.abs(f(u)) < tol, axis=0)
    return checked_sets(model, VV, G, u[0] * THRUST_SCALE, u[1], solved)


def median_time(fn, repeat):
    """(last result, median seconds of `repeat` runs after one warm-up run)."""
    out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per row after one warm-up (default 5)")
    ap.add_argument("--quick", action="store_true", help="one timed run per row (smoke test)")
    args = ap.parse_args()
    repeat = 1 if args.quick else args.repeat
    model = vgamma_model(load_rcam())
    env, t_sweep = median_time(lambda: trim_envelope(model, V_GRID, GAMMA_GRID), repeat)
    rows = [
        ("per-point scipy.optimize.root", per_point_trim),
        ("vectorised Newton, all points", vectorised_newton_trim),
    ]
    print(
        f"grid: {V_GRID.size} x {GAMMA_GRID.size} = {V_GRID.size * GAMMA_GRID.size} points, "
        f"{int(env.trimmable.sum())} trimmable; median of {repeat} warm runs per row"
    )
    print(f"closed-form sweep (eq. 19 + eq. 32 + stability): {t_sweep * 1e3:9.3f} ms")
    for label, fn in rows:
        (trimmable, stable), t = median_time(lambda fn=fn: fn(model, V_GRID, GAMMA_GRID), repeat)
        same = np.array_equal(trimmable, env.trimmable) and np.array_equal(stable, env.stable)
        print(f"{label:48s} {t * 1e3:9.3f} ms  {t / t_sweep:7.0f}x the sweep  identical sets: {same}")


if __name__ == "__main__":
    main()
