"""Benchmark of issue 4: (1) one identification update on a 30 s window at 100 Hz, closed-form block
coordinate MAP against the same MAP by a general-purpose optimiser (scipy BFGS over c and the log
diagonals of S, S_a: the product's diagonal precisions); the same update on JSBSim's 737 (issue 18,
`--truth jsbsim:737`; skipped without the jsbsim package); (2) simulator speed in simulated seconds per wall second, fixed-step RK4 (numba)
against scipy.integrate.solve_ivp of the same 6-DOF model. Absolute times and ratios, same process.

Every row is timed the same way: one warm-up call, then the best of --repeat calls. BFGS gets
finite-difference gradients (scipy's default: no analytic gradient of this log posterior is
coded), so the bench also prints the BFGS time spent on objective calls and an estimate of BFGS
with a free gradient (its time less the finite-difference calls, each at the measured cost of one
objective call): the ratio's share that is the gradient's.

Run: python bench/ident.py [--repeat 3] [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from core.condition import AircraftCondition
from core.identification import (
    IdentificationPrior,
    OnlineIdentifier,
    block_stats,
    log_posterior,
    map_estimate,
    process_stats,
)
from core.rcam.parameters import load_aircraft, load_rcam
from core.rcam.truth.rcam6dof import derivative, environment, load_rcam6dof, rk4_integrate, trim
from core.rcam.truth.simulator import Simulator
from core.runtime_env import configure_process
from core.scenario import load_scenario

REPEAT = 3  # set by --repeat / --quick in main()


def best_of(fn):
    """(best seconds of REPEAT calls after one warm-up call, the last result)."""
    fn()
    times = []
    for _ in range(REPEAT):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def update_time(params, sensors: np.ndarray) -> tuple[float, object]:
    """(best time of one OnlineIdentifier.update on a 30 s window, its result)."""
    online = OnlineIdentifier(params, window_s=30.0)
    online.add_many(sensors)
    return best_of(online.update)


def jsbsim_737_sensors(duration_s: float = 30.0) -> np.ndarray | None:
    """Sensor samples of JSBSim's 737 flying 737_nominal (None without the jsbsim package)."""
    try:
        from core.jsbsim.truth import truth_simulator
    except ImportError:
        return None
    sim = truth_simulator("jsbsim:737", load_scenario("737_nominal"), seed=0)
    rows = []
    for _ in range(int(round(duration_s / sim.dt))):
        sim.step(1)
        rows.append(sim.sensor_row())
    return np.array(rows)


def bench_identification() -> None:
    rcam = load_rcam()
    rec = Simulator(load_scenario("nominal"), seed=0).record(30.0)
    t_update, result = update_time(rcam, rec.sensors)
    online = OnlineIdentifier(rcam, window_s=30.0)

    b = block_stats(rcam, rec.sensors, online.per_block)
    procs = [process_stats(b.state), process_stats(b.accel)]
    c0, L0 = IdentificationPrior().gaussian(rcam.theta)  # theta: eq. 6-7 and the tail's lift
    P = c0.size
    t_map, sol = best_of(lambda: map_estimate(procs, c0, L0, diagonal=[True, True]))
    sigma = np.sqrt(np.diag(sol.cov))

    # the same posterior (state S and accelerometer S_a diagonal, as the product) for a general optimiser
    def unpack(z):
        return z[:P] * sigma, [np.diag(np.exp(z[P : P + 2])), np.diag(np.exp(z[P + 2 : P + 4]))]

    def objective(z):
        c, S = unpack(z)
        return -log_posterior(procs, c, S, c0, L0)

    z0 = np.concatenate(
        [rcam.theta / sigma, np.log(procs[0].n / np.diag(procs[0].yy)), np.log(procs[1].n / np.diag(procs[1].yy))]
    )
    t_opt, res = best_of(lambda: minimize(objective, z0, method="BFGS", options={"gtol": 1e-8, "maxiter": 20000}))
    t_eval, _ = best_of(lambda: objective(res.x))
    t_free_gradient = t_opt - (res.nfev - res.nit - 1) * t_eval  # without the finite-difference calls
    c_opt, _ = unpack(res.x)
    gap = np.max(np.abs(c_opt - sol.theta) / sigma)
    lp_ours, lp_opt = log_posterior(procs, sol.theta, sol.precisions, c0, L0), -res.fun
    print(f"identification, 30 s window at 100 Hz ({result.n_samples} samples, {b.t_end.size} blocks)")
    print(f"  OnlineIdentifier.update (force + moment MAP, covariance, evidence): {t_update * 1e3:8.2f} ms")
    samples_737 = jsbsim_737_sensors()
    if samples_737 is None:
        print("  JSBSim 737: skipped (pip install jsbsim)")
    else:
        t_737, result_737 = update_time(load_aircraft("737"), samples_737)
        print(f"  the same on JSBSim's 737 ({result_737.n_samples} samples, 737 aircraft file):  {t_737 * 1e3:8.2f} ms")
    print(
        f"  block-coordinate MAP of c, diagonal S, S_a (closed-form steps, {sol.iterations} iterations): {t_map * 1e3:8.2f} ms"
    )
    print(
        f"  scipy.optimize BFGS, finite-difference gradient ({res.nit} iterations, {res.nfev} objective calls): "
        f"{t_opt * 1e3:8.2f} ms, of which objective calls {res.nfev * t_eval * 1e3:.2f} ms"
    )
    print(
        f"  BFGS estimate with a free gradient (less {res.nfev - res.nit - 1} finite-difference calls):       "
        f"{t_free_gradient * 1e3:8.2f} ms"
    )
    print(
        f"  ratio BFGS / block-coordinate: {t_opt / t_map:.0f}x as run, {t_free_gradient / t_map:.0f}x with a free "
        f"gradient; max |c_BFGS - c_MAP| = {gap:.3f} sigma; log posterior MAP {lp_ours:.4f} vs BFGS {lp_opt:.4f}"
    )


def bench_simulator() -> None:
    data = load_rcam6dof()
    cond = AircraftCondition()
    tp = trim(data, 75.0, 0.0, 0.0, 1.225, cond)
    x0 = tp.state.copy()
    x0[2] += 2.0  # off trim: a short-period and phugoid transient
    u = tp.controls.copy()
    env = environment(data, cond, 1.225)
    args = (data.packed, data.inertia_inv, data.inertia)
    T, dt = 60.0, 0.01
    rk4_integrate(x0, u, env, *args, dt, 10)  # compile outside the timing
    t_rk4, x_rk4 = best_of(lambda: rk4_integrate(x0, u, env, *args, dt, int(T / dt)))

    def f(t, x):  # the same compiled model, Python-called
        return derivative(x, u, env, *args)

    t_ivp, sol = best_of(lambda: solve_ivp(f, (0.0, T), x0, method="RK45", rtol=1e-8, atol=1e-10))
    t_ivp_loose, sol_loose = best_of(lambda: solve_ivp(f, (0.0, T), x0, method="RK45", rtol=1e-4, atol=1e-6))
    err = np.max(np.abs(x_rk4[:9] - sol.y[:9, -1]))

    # as a simulator steps: controls held per 10 ms sample, one integrator call per sample
    n_held = 1000  # 10 s of flight, scaled to T below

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

    t_held_rk4, xh = best_of(held_rk4)
    t_held_ivp, xi = best_of(held_ivp)
    held_s = n_held * dt

    sim = Simulator(load_scenario("nominal"), seed=0)
    sim.step(10)
    t_sim, _ = best_of(lambda: sim.step(int(T / dt)))
    print(f"simulator, {T:g} s of flight")
    print(f"  fixed-step RK4 at 100 Hz (numba):                    {t_rk4 * 1e3:8.2f} ms  -> {T / t_rk4:10.0f} sim-s/s")
    print(f"  full Simulator.step (RK4 + autopilot + sensors):     {t_sim * 1e3:8.2f} ms  -> {T / t_sim:10.0f} sim-s/s")
    print(
        f"  solve_ivp RK45 rtol 1e-8 ({sol.nfev} evaluations):      {t_ivp * 1e3:8.2f} ms  -> {T / t_ivp:10.0f} sim-s/s"
    )
    print(
        f"  solve_ivp RK45 rtol 1e-4 ({sol_loose.nfev} evaluations):       {t_ivp_loose * 1e3:8.2f} ms  -> {T / t_ivp_loose:10.0f} sim-s/s"
    )
    print(
        f"  ratio solve_ivp(1e-8) / RK4: {t_ivp / t_rk4:.2f}x; solve_ivp(1e-4) / RK4: {t_ivp_loose / t_rk4:.2f}x "
        f"(one smooth open-loop arc: the adaptive steps get long); max state difference RK4 vs "
        f"solve_ivp(1e-8) after {T:g} s: {err:.2e}"
    )
    print("  sample-and-hold at 100 Hz (one call per 10 ms sample, as the closed loop needs):")
    print(f"    RK4 step per sample:       {held_s / t_held_rk4:10.0f} sim-s/s")
    print(
        f"    solve_ivp per sample:      {held_s / t_held_ivp:10.0f} sim-s/s; ratio {t_held_ivp / t_held_rk4:.0f}x; "
        f"difference after {held_s:g} s: {np.max(np.abs(xh[:9] - xi[:9])):.2e}"
    )


def main() -> None:
    global REPEAT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed calls per row after one warm-up (default 3)")
    ap.add_argument("--quick", action="store_true", help="one timed call per row (smoke test)")
    args = ap.parse_args()
    REPEAT = 1 if args.quick else args.repeat
    print(f"best of {REPEAT} calls per row after one warm-up")
    bench_identification()
    bench_simulator()


if __name__ == "__main__":
    configure_process()  # numba / OpenMP settings before the first kernel (core/runtime_env.py)
    main()
