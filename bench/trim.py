"""bench/trim: the closed-form trim sweep (seed 000 eq. 19, L1) against a per-point numerical trim.

Same 5029-point (V, gamma) grid, same model; the baseline solves f(x, u) = 0 for (T, alpha) with
scipy.optimize.root at every grid point (as optimisation-based trim tools do), then applies the
same bounds, elevator (eq. 32) and stability checks. Prints both times, the ratio and whether the
trimmable and stable sets are identical. The paper: 5029 points in 21 ms on a 2.6 GHz laptop.

    python bench/trim.py [--repeat 200]
"""
from __future__ import annotations

import argparse
import time

from core.runtime_env import configure_process

configure_process()      # numba / OpenMP settings before numba is imported (core/runtime_env.py)

import numpy as np  # noqa: E402
from scipy.optimize import root  # noqa: E402

from core.rcam.parameters import load_rcam  # noqa: E402
from core.rcam.trim import elevator_trim, trim_envelope, trim_stable  # noqa: E402
from core.rcam.vgamma import dynamics, vgamma_model  # noqa: E402

V_GRID = np.linspace(40.0, 160.0, 107)
GAMMA_GRID = np.radians(np.linspace(-15.0, 15.0, 47))      # 107 x 47 = 5029 points


def per_point_trim(model, V, gamma):
    trimmable = np.zeros((gamma.size, V.size), bool)
    stable = np.zeros_like(trimmable)
    for i, g in enumerate(gamma):
        for j, v in enumerate(V):
            sol = root(lambda u: dynamics(model, v, g, u[0] * 1e5, u[1]), x0=[1.5, 0.1], method="lm")
            if not sol.success:
                continue
            T, alpha = sol.x[0] * 1e5, sol.x[1]
            de = elevator_trim(model, v, alpha, T)
            ok = (model.T_min <= T <= model.T_max and model.alpha_min <= alpha <= model.alpha_max
                  and model.elevator_min <= de <= model.elevator_max)
            trimmable[i, j] = ok
            stable[i, j] = ok and bool(trim_stable(model, v, g, alpha))
    return trimmable, stable


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args()
    model = vgamma_model(load_rcam())
    trim_envelope(model, V_GRID, GAMMA_GRID)                  # warm caches
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        env = trim_envelope(model, V_GRID, GAMMA_GRID)
    t_sweep = (time.perf_counter() - t0) / args.repeat
    t0 = time.perf_counter()
    trimmable, stable = per_point_trim(model, V_GRID, GAMMA_GRID)
    t_point = time.perf_counter() - t0
    same = np.array_equal(trimmable, env.trimmable) and np.array_equal(stable, env.stable)
    print(f"grid: {V_GRID.size} x {GAMMA_GRID.size} = {V_GRID.size * GAMMA_GRID.size} points, "
          f"{int(env.trimmable.sum())} trimmable")
    print(f"closed-form sweep (eq. 19 + eq. 32 + stability): {t_sweep * 1e3:.3f} ms (mean of {args.repeat})")
    print(f"per-point scipy.optimize.root baseline:        {t_point * 1e3:.1f} ms")
    print(f"ratio baseline / sweep: {t_point / t_sweep:.0f}x   identical trimmable and stable sets: {same}")


if __name__ == "__main__":
    main()
