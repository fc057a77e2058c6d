"""Model problems with exact answers, used to prove the solver before any aircraft (tests, bench).

Each is a module-level jitted scalar Hamiltonian (the form `solver.Hamiltonian` asks for) plus its
dissipation bounds. Axis 0 is x_0, axis 1 is x_1.

* advection: dx/dt = a (constant, no input). Backward tube of a disk = the capsule swept by the disk
  moved by -a s, s in [0, T]; with a signed-distance target the exact value is the signed distance
  to that capsule.
* speed_ball (2-D or 3-D): dx/dt = u, |u| <= 1 (grows: the input reaches) or dx/dt = d, |d| <= 1 played by the
  adversary (shrinks). A disk of radius r becomes one of radius r + T (r - T), value |x - c| - r -+ T.
* double_integrator: dx_0/dt = x_1, dx_1/dt = u, |u| <= 1, target the slab |x_0| <= a. The tube
  up to T is, for each x_1, the interval x_0 in [-a + min(0, -x_1 T - T^2/2), a + max(0, T^2/2 - x_1 T)].
"""

from __future__ import annotations

from collections.abc import Callable

import numba as nb
import numpy as np

from core.hj.solver import Hamiltonian


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def advection_value(x0, x1, p0, p1, time_sign, prm):
    return time_sign * (p0 * prm[0] + p1 * prm[1])


def advection(velocity) -> Hamiltonian:
    a = np.asarray(velocity, dtype=float)
    return Hamiltonian(
        advection_value,
        a,
        lambda states: np.stack([np.full_like(states[0], abs(a[0])), np.full_like(states[0], abs(a[1]))]),
    )


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def speed_ball_value(x0, x1, p0, p1, time_sign, prm):
    # prm[0] = -1: the input minimises (min_u p.u = -|p|); +1: the adversary maximises (+|p|).
    # |time_sign * p| = |p|, so the sign of time does not enter.
    return prm[0] * np.sqrt(p0 * p0 + p1 * p1)


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def speed_ball_3d_value(x0, x1, x2, p0, p1, p2, time_sign, prm):
    return prm[0] * np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)


def speed_ball(grows: bool = True, ndim: int = 2) -> Hamiltonian:
    values: dict[int, Callable] = {2: speed_ball_value, 3: speed_ball_3d_value}
    value = values[ndim]
    return Hamiltonian(
        value, np.array([-1.0 if grows else 1.0]), lambda states: np.ones((ndim,) + states[0].shape), ndim=ndim
    )


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def double_integrator_value(x0, x1, p0, p1, time_sign, prm):
    return time_sign * p0 * x1 - prm[0] * abs(p1)


def double_integrator(u_max: float = 1.0) -> Hamiltonian:
    return Hamiltonian(
        double_integrator_value,
        np.array([u_max]),
        lambda states: np.stack([np.abs(states[1]), np.full_like(states[0], u_max)]),
    )


def double_integrator_tube_bounds(x1, half_width: float, horizon: float):
    """Exact x_0 interval of the double-integrator backward tube for each x_1 (module docstring)."""
    T = horizon
    lower = -half_width + np.minimum(0.0, -x1 * T - 0.5 * T * T)
    upper = half_width + np.maximum(0.0, 0.5 * T * T - x1 * T)
    return lower, upper
