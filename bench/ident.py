"""Benchmark of issue 4: (1) one identification update on a 30 s window at 100 Hz, closed-form block
coordinate MAP against the same MAP by a general-purpose optimiser (scipy BFGS over c and the Cholesky
factors of S, S_a); (2) simulator speed in simulated seconds per wall second, fixed-step RK4 (numba)
against scipy.integrate.solve_ivp of the same 6-DOF model. Absolute times and ratios, same process.

Run: python bench/ident.py
"""
from __future__ import annotations

import math
import time

from core.runtime_env import configure_process

configure_process()      # numba / OpenMP settings before numba is imported (core/runtime_env.py)

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from core.rcam.parameters import load_rcam  # noqa: E402
from core.condition import AircraftCondition  # noqa: E402
from core.identification import (IdentificationPrior, OnlineIdentifier, block_stats, log_posterior, map_estimate,  # noqa: E402
                                 process_stats)
from core.rcam.truth.rcam6dof import derivative, environment, load_rcam6dof, rk4_integrate, trim  # noqa: E402
from core.scenario import load_scenario  # noqa: E402
from core.rcam.truth.simulator import Simulator  # noqa: E402


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def bench_identification() -> None:
    rcam = load_rcam()
    rec = Simulator(load_scenario("nominal"), seed=0).record(30.0)
    online = OnlineIdentifier(rcam, window_s=30.0)
    online.add_many(rec.sensors)
    t_update, result = best_of(online.update, 20)

    b = block_stats(rcam, rec.sensors, online.per_block)
    procs = [process_stats(b.state), process_stats(b.accel)]
    c0, L0 = IdentificationPrior().gaussian(rcam.c)
    t_map, sol = best_of(lambda: map_estimate(procs, c0, L0, diagonal=[False, True]), 20)
    sigma = np.sqrt(np.diag(sol.cov))

    # the same posterior (state S full 2x2, accelerometer S_a diagonal) for a general optimiser
    def unpack(z):
        L = np.array([[math.exp(z[5]), 0.0], [z[6], math.exp(z[7])]])
        return z[:5] * sigma, [L @ L.T, np.diag(np.exp(z[8:10]))]

    def objective(z):
        c, S = unpack(z)
        return -log_posterior(procs, c, S, c0, L0)

    L = np.linalg.cholesky(np.diag(procs[0].n / np.diag(procs[0].yy)))
    z0 = np.concatenate([rcam.c / sigma, [math.log(L[0, 0]), 0.0, math.log(L[1, 1])],
                         np.log(procs[1].n / np.diag(procs[1].yy))])
    t_opt, res = best_of(lambda: minimize(objective, z0, method="BFGS", options={"gtol": 1e-8, "maxiter": 20000}), 3)
    c_opt, _ = unpack(res.x)
    gap = np.max(np.abs(c_opt - sol.theta) / sigma)
    lp_ours, lp_opt = log_posterior(procs, sol.theta, sol.precisions, c0, L0), -res.fun
    print(f"identification, 30 s window at 100 Hz ({result.n_samples} samples, {b.t_end.size} blocks)")
    print(f"  OnlineIdentifier.update (force + moment MAP, covariance, evidence): {t_update * 1e3:8.2f} ms")
    print(f"  block-coordinate MAP of c, S, S_a (closed-form steps, {sol.iterations} iterations): {t_map * 1e3:8.2f} ms")
    print(f"  scipy.optimize BFGS on the same log posterior ({res.nit} iterations):       {t_opt * 1e3:8.2f} ms")
    print(f"  ratio BFGS / block-coordinate: {t_opt / t_map:.0f}x; max |c_BFGS - c_MAP| = {gap:.3f} sigma; "
          f"log posterior MAP {lp_ours:.4f} vs BFGS {lp_opt:.4f}")


def bench_simulator() -> None:
    data = load_rcam6dof()
    cond = AircraftCondition()
    tp = trim(data, 75.0, 0.0, 0.0, 1.225, cond)
    x0 = tp.state.copy()
    x0[2] += 2.0                                     # off trim: a short-period and phugoid transient
    u = tp.controls.copy()
    env = environment(data, cond, 1.225)
    args = (data.packed, data.inertia_inv, data.inertia)
    T, dt = 60.0, 0.01
    rk4_integrate(x0, u, env, *args, dt, 10)          # compile outside the timing
    t_rk4, x_rk4 = best_of(lambda: rk4_integrate(x0, u, env, *args, dt, int(T / dt)), 5)

    f = lambda t, x: derivative(x, u, env, *args)    # noqa: E731  same compiled model, Python-called
    t_ivp, sol = best_of(lambda: solve_ivp(f, (0.0, T), x0, method="RK45", rtol=1e-8, atol=1e-10), 2)
    t_ivp_loose, sol_loose = best_of(lambda: solve_ivp(f, (0.0, T), x0, method="RK45", rtol=1e-4, atol=1e-6), 2)
    err = np.max(np.abs(x_rk4[:9] - sol.y[:9, -1]))

    # as a simulator steps: controls held per 10 ms sample, one integrator call per sample
    n_held = 1000                                     # 10 s of flight, scaled to T below
    def held_rk4():
        x = x0
        for _ in range(n_held):
            x = rk4_integrate(x, u, env, *args, dt, 1)
        return x

    def held_ivp():
        x = x0
        for k in range(n_held):
            x = solve_ivp(f, (k * dt, (k + 1) * dt), x, method="RK45", rtol=1e-8, atol=1e-10).y[:, -1]
        return x
    t_held_rk4, xh = best_of(held_rk4, 3)
    t_held_ivp, xi = best_of(held_ivp, 1)
    held_s = n_held * dt

    sim = Simulator(load_scenario("nominal"), seed=0)
    sim.step(10)
    t_sim, _ = best_of(lambda: sim.step(int(T / dt)), 3)
    print(f"simulator, {T:g} s of flight")
    print(f"  fixed-step RK4 at 100 Hz (numba):                    {t_rk4 * 1e3:8.2f} ms  -> {T / t_rk4:10.0f} sim-s/s")
    print(f"  full Simulator.step (RK4 + autopilot + sensors):     {t_sim * 1e3:8.2f} ms  -> {T / t_sim:10.0f} sim-s/s")
    print(f"  solve_ivp RK45 rtol 1e-8 ({sol.nfev} evaluations):      {t_ivp * 1e3:8.2f} ms  -> {T / t_ivp:10.0f} sim-s/s")
    print(f"  solve_ivp RK45 rtol 1e-4 ({sol_loose.nfev} evaluations):       {t_ivp_loose * 1e3:8.2f} ms  -> {T / t_ivp_loose:10.0f} sim-s/s")
    print(f"  ratio solve_ivp(1e-8) / RK4: {t_ivp / t_rk4:.2f}x; solve_ivp(1e-4) / RK4: {t_ivp_loose / t_rk4:.2f}x "
          f"(one smooth open-loop arc: the adaptive steps get long); max state difference RK4 vs "
          f"solve_ivp(1e-8) after {T:g} s: {err:.2e}")
    print("  sample-and-hold at 100 Hz (one call per 10 ms sample, as the closed loop needs):")
    print(f"    RK4 step per sample:       {held_s / t_held_rk4:10.0f} sim-s/s")
    print(f"    solve_ivp per sample:      {held_s / t_held_ivp:10.0f} sim-s/s; ratio {t_held_ivp / t_held_rk4:.0f}x; "
          f"difference after {held_s:g} s: {np.max(np.abs(xh[:9] - xi[:9])):.2e}")


if __name__ == "__main__":
    bench_identification()
    bench_simulator()
