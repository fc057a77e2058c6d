"""bench/citation_trim: the batched Citation II longitudinal trim (seed 001 eq. 18-20, Table 2)
against one Nelder-Mead minimisation per grid point (the paper's fminsearch approach).

Both minimise the same eq. 19 cost (W_alpha alphadot^2 + W_q qdot^2, thrust holding Vdot = 0)
over (flap, elevator) within their bounds on the same (alpha, theta) grid and accept a point by the
same eq. 20 tolerances. Prints both times, the ratio, and how often each one's cost is lower.

    python bench/citation_trim.py [--mach 0.4] [--altitude-m 0] [--tail-loss 0]
"""

from __future__ import annotations

import argparse
import time

from core.runtime_env import configure_process

configure_process()  # numba / OpenMP settings before numba is imported (core/runtime_env.py)

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from core.citation.dynamics import clipped_thrust, longitudinal_rates, thrust_for_constant_speed  # noqa: E402
from core.citation.model import citation_model  # noqa: E402
from core.citation.trim import longitudinal_trim_envelope  # noqa: E402


def per_point_trim(model, env):
    b, s = model.params.bounds, model.params.trim
    lo, hi = np.array([b.flap_min, b.elevator_min]), np.array([b.flap_max, b.elevator_max])
    tol = np.array([s.tol_Vdot, s.tol_alphadot, s.tol_qdot, s.tol_thetadot])
    trimmed = np.zeros_like(env.trimmed)
    cost = np.zeros(env.trimmed.shape)
    for i, th in enumerate(env.theta):
        for j, al in enumerate(env.alpha):
            T = clipped_thrust(model, thrust_for_constant_speed(model, al, th))

            def rates(u, al=al, th=th, T=T):
                flap, elev = np.clip(u, lo, hi)  # fminsearch has no bounds: clip, as users do
                return np.array(longitudinal_rates(model, al, th, 0.0, T, flap, elev), dtype=float)

            def eq19(u):
                r = rates(u)
                return s.W_alpha * r[1] ** 2 + s.W_q * r[2] ** 2

            res = minimize(
                eq19, x0=0.5 * (lo + hi), method="Nelder-Mead", options={"xatol": 1e-8, "fatol": 1e-14, "maxiter": 2000}
            )
            cost[i, j] = res.fun
            trimmed[i, j] = bool(np.all(np.abs(rates(res.x)) <= tol))
    return trimmed, cost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mach", type=float, default=0.4)
    ap.add_argument("--altitude-m", type=float, default=0.0)
    ap.add_argument("--tail-loss", type=float, default=0.0)
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    model = citation_model(args.tail_loss, args.mach, args.altitude_m)
    env = longitudinal_trim_envelope(model)
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        env = longitudinal_trim_envelope(model)
    t_batch = (time.perf_counter() - t0) / args.repeat
    s = model.params.trim
    batch_cost = s.W_alpha * env.alphadot**2 + s.W_q * env.qdot**2
    t0 = time.perf_counter()
    trimmed, cost = per_point_trim(model, env)
    t_point = time.perf_counter() - t0
    print(f"grid: {env.theta.size} theta x {env.alpha.size} alpha = {env.trimmed.size} points")
    print(f"batched bounded least squares: {t_batch * 1e3:.2f} ms, {env.count} trimmed")
    print(f"per-point Nelder-Mead baseline: {t_point * 1e3:.0f} ms, {int(trimmed.sum())} trimmed")
    print(
        f"ratio baseline / batched: {t_point / t_batch:.0f}x; batched cost lower or equal at "
        f"{np.mean(batch_cost <= cost + 1e-15) * 100:.1f} % of points; trimmed only by the batch: "
        f"{int((env.trimmed & ~trimmed).sum())}, only by Nelder-Mead: {int((trimmed & ~env.trimmed).sum())}"
    )


if __name__ == "__main__":
    main()
