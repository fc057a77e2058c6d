"""Robust V-gamma Hamiltonian of seed 000 (Sec. 2.3, eq. 25) for the generic level-set solver, and
the non-simplified point-mass model used to check the sets by Monte Carlo (Sec. 4.1.2, L11).

State axes follow the envelope arrays: axis 0 = gamma [rad], axis 1 = V [m/s]. With f = f0 + G c
(seed 000 eq. 9, core/rcam/vgamma.py) and the coefficient uncertainty as the adversary inside the
ellipsoid (c - c_hat)^T Sigma^-1 (c - c_hat) <= kappa^2 (literature 1.4),

    H(x, p) = min_{T, alpha} max_c  q . f = min_{T, alpha} [ q.f0 + q.G c_hat + kappa sqrt(q^T G Sigma G^T q) ],

with q = time_sign * p (time_sign = -1 gives the time-reversed system of the forward tube). The
inner max is closed form (Cauchy-Schwarz on the ellipsoid). Thrust enters f0 linearly, q_V T / m:
bang-bang, T_min if q_V > 0 else T_max. Alpha enters through G: for Sigma = 0 the alpha-dependent part
is a parabola, so the minimum over [alpha_min, alpha_max] is at a bound or at the clipped vertex
alpha* = (q_gamma cos(phi) CLa / V - q_V CDa) / (2 q_V CDa2) (literature 2.3); the robust term is
evaluated at the same three candidates and the smallest total is taken (issue 3). Bank phi and
sideslip beta are frozen parameters (Sec. 2.2).
"""

from __future__ import annotations

import types

import numba as nb
import numpy as np

from core.hj.solver import Hamiltonian
from core.rcam.vgamma import VGammaModel

# Layout of the parameter vector handed to the compiled Hamiltonian.
_K, _G, _MASS, _TMIN, _TMAX, _AMIN, _AMAX, _COSPHI, _SIDE, _KAPPA = range(10)
_C = 10  # c_hat: CD0, CDa, CDa2, CL0, CLa
_QUAD = 15  # robust-term polynomial coefficients in alpha, see `_robust_polynomials`
_ACC_MIN, _ACC_MAX = 27, 28  # T_min / m, T_max / m
N_PARAMS = 29


def _robust_polynomials(sig: np.ndarray) -> np.ndarray:
    """q^T G Sigma G^T q as polynomials in alpha.

    With w = G^T q = (w0, w0 a, w0 a^2, w3, w3 a), w0 = -q_V k V^2, w3 = q_gamma k V cos(phi):
        w^T Sigma w = w0^2 A(a) + 2 w0 w3 B(a) + w3^2 C(a),
    A = S00 + 2 S01 a + (2 S02 + S11) a^2 + 2 S12 a^3 + S22 a^4,
    B = S03 + (S04 + S13) a + (S14 + S23) a^2 + S24 a^3,
    C = S33 + 2 S34 a + S44 a^2.
    Written out so the compiled Hamiltonian has no loops or branches (it vectorises)."""
    S = sig
    return np.array(
        [
            S[0, 0],
            2 * S[0, 1],
            2 * S[0, 2] + S[1, 1],
            2 * S[1, 2],
            S[2, 2],
            S[0, 3],
            S[0, 4] + S[1, 3],
            S[1, 4] + S[2, 3],
            S[2, 4],
            S[3, 3],
            2 * S[3, 4],
            S[4, 4],
        ]
    )


def hamiltonian_params(
    model: VGammaModel, phi: float = 0.0, beta: float = 0.0, sigma=None, kappa: float = 2.0
) -> np.ndarray:
    """Parameter vector of `vgamma_value` for a model, bank phi, sideslip beta [rad] and covariance."""
    sig = np.zeros((5, 5)) if sigma is None else np.asarray(sigma, dtype=float)
    if sig.shape != (5, 5):
        raise ValueError(f"sigma: expected a 5x5 covariance of [CD0, CDa, CDa2, CL0, CLa], got shape {sig.shape}")
    if not np.allclose(sig, sig.T) or np.linalg.eigvalsh(0.5 * (sig + sig.T)).min() < -1e-12 * max(
        1.0, np.abs(sig).max()
    ):
        raise ValueError("sigma: must be symmetric positive semi-definite")
    if kappa < 0:
        raise ValueError(f"kappa: {kappa} must be >= 0")
    prm = np.zeros(N_PARAMS)
    prm[:_C] = [
        model.k,
        model.g,
        model.mass,
        model.T_min,
        model.T_max,
        model.alpha_min,
        model.alpha_max,
        np.cos(phi),
        -model.k * model.CYb * beta * np.sin(phi),
        kappa if sigma is not None else 0.0,
    ]
    prm[_C:_QUAD] = model.c
    prm[_QUAD:_ACC_MIN] = _robust_polynomials(sig)
    prm[_ACC_MIN:] = model.T_min / model.mass, model.T_max / model.mass
    return prm


def node_fields(prm: np.ndarray, states) -> np.ndarray:
    """The parts of f that depend on x alone, per node, in the order `vgamma_value` takes them
    (solver per-node fields, evaluated once per solve so no stage recomputes sin, cos or 1/V):
    gammadot drift -g cos(gamma) / V + side V, Vdot drift -g sin(gamma), k V^2, k V cos(phi) and
    cos(phi) CLa / V (the lift slope over V in the alpha vertex)."""
    gamma, V = states
    return np.stack(
        [
            -prm[_G] / V * np.cos(gamma) + prm[_SIDE] * V,
            -prm[_G] * np.sin(gamma),
            prm[_K] * V * V,
            prm[_K] * V * prm[_COSPHI],
            prm[_COSPHI] * prm[_C + 4] / V,
        ]
    )


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def _lesser(a, b):
    # explicit select: nested builtin min/max keep numba's kernels from vectorising
    return a if a < b else b


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def _greater(a, b):
    return a if a > b else b


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def _select(condition, a, b):
    return a if condition else b


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def _alpha_part(alpha, kv2, kvc, qg, qV, prm, robust):
    """q . G(alpha) c_hat (+ kappa sqrt(q^T G Sigma G^T q) if robust) at one alpha; kv2 = k V^2,
    kvc = k V cos(phi). Constants are of prm's type, so a float32 solve stays float32."""
    T = prm.dtype.type
    cd = prm[_C] + alpha * (prm[_C + 1] + alpha * prm[_C + 2])
    cl = prm[_C + 3] + prm[_C + 4] * alpha
    w0 = -qV * kv2
    w3 = qg * kvc
    if not robust:
        return w0 * cd + w3 * cl
    a = prm[_QUAD] + alpha * (
        prm[_QUAD + 1] + alpha * (prm[_QUAD + 2] + alpha * (prm[_QUAD + 3] + alpha * prm[_QUAD + 4]))
    )
    b = prm[_QUAD + 5] + alpha * (prm[_QUAD + 6] + alpha * (prm[_QUAD + 7] + alpha * prm[_QUAD + 8]))
    c = prm[_QUAD + 9] + alpha * (prm[_QUAD + 10] + alpha * prm[_QUAD + 11])
    quad = w0 * w0 * a + T(2) * w0 * w3 * b + w3 * w3 * c
    return w0 * cd + w3 * cl + prm[_KAPPA] * np.sqrt(_greater(quad, T(0)))


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def _hamiltonian(p_gamma, p_V, time_sign, prm, g_drift, v_drift, kv2, kvc, lift_v, robust):
    """min_{T, alpha} max_c (time_sign p) . f(x, u, c) at a node with the `node_fields` given; see
    the module docstring."""
    T = prm.dtype.type
    qg = time_sign * p_gamma
    qV = time_sign * p_V
    acc = _select(qV > 0, prm[_ACC_MIN], prm[_ACC_MAX])
    drift = qV * (acc + v_drift) + qg * g_drift
    a_lo = prm[_AMIN]
    a_hi = prm[_AMAX]
    # stationary point of the nominal parabola, clipped to the bounds. Where q_V = 0 the division
    # is by 1 instead: any admissible alpha is a valid extra candidate (H is a minimum over inputs),
    # and keeping the expression branch-free lets the kernel vectorise.
    denom = T(2) * qV * prm[_C + 2]
    vertex = (qg * lift_v - qV * prm[_C + 1]) / (denom + T(denom == T(0)))
    vertex = _lesser(_greater(vertex, a_lo), a_hi)
    best = _lesser(_alpha_part(a_lo, kv2, kvc, qg, qV, prm, robust), _alpha_part(a_hi, kv2, kvc, qg, qV, prm, robust))
    return drift + _lesser(best, _alpha_part(vertex, kv2, kvc, qg, qV, prm, robust))


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def vgamma_value(gamma, V, p_gamma, p_V, time_sign, prm, g_drift, v_drift, kv2, kvc, lift_v):
    """Robust Hamiltonian (coefficient ellipsoid of prm); x enters through the `node_fields`."""
    return _hamiltonian(p_gamma, p_V, time_sign, prm, g_drift, v_drift, kv2, kvc, lift_v, True)


@nb.njit(fastmath=True, cache=True, inline="always", error_model="numpy")
def vgamma_value_nominal(gamma, V, p_gamma, p_V, time_sign, prm, g_drift, v_drift, kv2, kvc, lift_v):
    """Nominal Hamiltonian (c = c_hat): the same function with the robust term compiled out."""
    return _hamiltonian(p_gamma, p_V, time_sign, prm, g_drift, v_drift, kv2, kvc, lift_v, False)


def _on_arrays(jitted, namespace: dict):
    """The Python source of a jitted scalar function, run on whole numpy arrays: the same code
    object with the scalar helpers (`_lesser`, `_greater`, `_select`) swapped for their elementwise
    numpy counterparts. One formula of the Hamiltonian serves both the compiled kernel and the
    solver's numpy backend, which then needs no compilation (the server's first envelope)."""
    return types.FunctionType(jitted.py_func.__code__, namespace, jitted.py_func.__name__)


_ARRAY_NAMESPACE = {**globals(), "_lesser": np.minimum, "_greater": np.maximum, "_select": np.where}
for _name in ("_alpha_part", "_hamiltonian"):
    _ARRAY_NAMESPACE[_name] = _on_arrays(globals()[_name], _ARRAY_NAMESPACE)
ARRAY_VALUES = {fn: _on_arrays(fn, _ARRAY_NAMESPACE) for fn in (vgamma_value, vgamma_value_nominal)}


def dissipation_bounds(prm: np.ndarray, states) -> np.ndarray:
    """a_gamma(x), a_V(x) >= max over T, alpha, c of |gammadot|, |Vdot| (Lax-Friedrichs bounds).

    Vdot is linear in the drag coefficient, a parabola in alpha, and gammadot is linear in alpha, so
    both are extreme at the alpha bounds or the drag vertex: those three alphas give the exact
    nominal bounds. The robust spread kappa * sqrt(e_i^T G Sigma G^T e_i) is maximised over a dense
    alpha sample and given 5 % margin, since an LF bound may exceed the true maximum but must not
    fall short.
    """
    gamma, V = states
    k, g, m = prm[_K], prm[_G], prm[_MASS]
    c, kappa = prm[_C:_QUAD], prm[_KAPPA]
    a_lo, a_hi = prm[_AMIN], prm[_AMAX]
    extremes = np.array([a_lo, a_hi, np.clip(-c[1] / (2 * c[2]), a_lo, a_hi)]).reshape((-1,) + (1,) * gamma.ndim)
    kv2, kvc = k * V**2, k * V * prm[_COSPHI]
    drag = kv2 * (c[0] + c[1] * extremes + c[2] * extremes**2)
    weight = g * np.sin(gamma)
    vdot = np.maximum(np.abs(prm[_TMAX] / m - weight - drag), np.abs(prm[_TMIN] / m - weight - drag)).max(axis=0)
    gdot = np.abs(-g / V * np.cos(gamma) + prm[_SIDE] * V + kvc * (c[3] + c[4] * extremes)).max(axis=0)
    if kappa > 0:
        # e_V^T G Sigma G^T e_V = (k V^2)^2 A(alpha) and e_gamma^T G Sigma G^T e_gamma = (k V cos phi)^2
        # C(alpha) (`_robust_polynomials`): the alpha maximum is one number per polynomial
        alphas = np.append(np.linspace(a_lo, a_hi, 17), extremes[2])
        quad = prm[_QUAD:_ACC_MIN]
        drag_spread = np.sqrt(max(np.polyval(quad[4::-1], alphas).max(), 0.0))
        lift_spread = np.sqrt(max(np.polyval(quad[11:8:-1], alphas).max(), 0.0))
        vdot = vdot + 1.05 * kappa * np.abs(kv2) * drag_spread
        gdot = gdot + 1.05 * kappa * np.abs(kvc) * lift_spread
    return np.stack([gdot, vdot])


def vgamma_hamiltonian(
    model: VGammaModel, phi: float = 0.0, beta: float = 0.0, sigma=None, kappa: float = 2.0
) -> Hamiltonian:
    """The robust Hamiltonian; sigma=None compiles the nominal one (sigma = 0 gives the same sets,
    tests/rcam/test_envelope_vgamma.py)."""
    prm = hamiltonian_params(model, phi, beta, sigma, kappa)
    value = vgamma_value_nominal if sigma is None else vgamma_value
    return Hamiltonian(
        value,
        prm,
        lambda states: dissipation_bounds(prm, states),
        fields=lambda states: node_fields(prm, states),
        array_value=ARRAY_VALUES[value],
    )


# ----------------------------------------------------------------------------- Monte Carlo model


def full_dynamics(model: VGammaModel, gamma, V, thrust, alpha, phi=0.0, beta=0.0, c=None, small_angle=False):
    """Point-mass wind-axes equations without the small-angle simplifications of eq. 9.

    The thrust acts along the body x-axis, so it has components T cos(alpha) cos(beta) along the
    velocity, T sin(alpha) along the lift direction and -T cos(alpha) sin(beta) sideways:

        m Vdot         = T cos(alpha) cos(beta) - D - m g sin(gamma)
        m V gammadot   = (L + T sin(alpha)) cos(phi) - (Y - T cos(alpha) sin(beta)) sin(phi) - m g cos(gamma)

    with D, L, Y = qbar S (CD, CL, CYb beta). Eq. 9 is this with cos(alpha) = cos(beta) = 1 and
    sin(alpha) = 0 in the thrust terms (`small_angle=True` reproduces it, as a cross-check).
    Returns (gammadot, Vdot) in the state-axis order.
    """
    c = model.c if c is None else np.asarray(c, dtype=float)
    ta = np.zeros_like(alpha) if small_angle else alpha  # angles as the thrust terms see them
    tb = np.zeros_like(beta) if small_angle else beta
    qS = 0.5 * model.rho * V**2 * model.S
    drag = qS * (c[0] + c[1] * alpha + c[2] * alpha**2)
    lift = qS * (c[3] + c[4] * alpha)
    side = qS * model.CYb * beta
    vdot = (thrust * np.cos(ta) * np.cos(tb) - drag) / model.mass - model.g * np.sin(gamma)
    gdot = ((lift + thrust * np.sin(ta)) * np.cos(phi) - (side - thrust * np.cos(ta) * np.sin(tb)) * np.sin(phi)) / (
        model.mass * V
    ) - model.g * np.cos(gamma) / V
    return np.stack([gdot, vdot])


def box_contains(box, gamma, V) -> np.ndarray:
    """Whether states lie in the rectangle ((gamma_lo, V_lo), (gamma_hi, V_hi))."""
    (g_lo, v_lo), (g_hi, v_hi) = box
    return (gamma >= g_lo) & (gamma <= g_hi) & (V >= v_lo) & (V <= v_hi)


def min_time_feedback(tube, model: VGammaModel, gamma, V, phi=0.0, beta=0.0, time_sign=1.0, n_alpha: int = 15):
    """Minimum-time feedback from a reach tube's snapshots (issue 3, the plateau remedy).

    For each state take the smallest horizon tau_k at which it is inside (v_k <= 0; the largest
    horizon if it is inside none), and choose the input that decreases v_k fastest on the *full*
    model: argmin over T in {T_min, T_max} and a grid of alpha of grad v_k . (time_sign * f).
    The final tube's value is flat deep inside the set, so its gradient would stall there; the
    intermediate snapshots keep pulling towards the target. Returns (thrust, alpha) arrays.
    """
    grid = tube.grid
    points = np.stack([gamma, V])
    inside = grid.interpolate(tube.values, points) <= 0  # (K, n)
    k = np.where(inside.any(axis=0), inside.argmax(axis=0), len(tube.values) - 1)
    grad = np.zeros((2,) + np.shape(gamma))
    for level in np.unique(k):
        sel = k == level
        grad[:, sel] = grid.interpolate(tube.gradients[level], points[:, sel])
    grad = np.nan_to_num(grad)
    thrusts = np.array([model.T_min, model.T_max])
    alphas = np.linspace(model.alpha_min, model.alpha_max, n_alpha)
    T, A = np.meshgrid(thrusts, alphas, indexing="ij")
    T, A = T.ravel()[:, None], A.ravel()[:, None]
    rate = time_sign * full_dynamics(model, gamma[None], V[None], T, A, phi, beta)  # (2, n_u, n)
    best = np.argmin(grad[0][None] * rate[0] + grad[1][None] * rate[1], axis=0)
    return T[best, 0], A[best, 0]


def simulate_to_target(
    model: VGammaModel,
    box,
    gamma,
    V,
    controller,
    horizon: float = 5.0,
    dt: float = 0.01,
    phi=0.0,
    beta=0.0,
    time_sign=1.0,
    small_angle=False,
):
    """Integrate the full model (RK4, input held over each step) from many states at once.

    controller(t, gamma, V) -> (thrust, alpha). time_sign = -1 integrates backwards in time (the
    forward-set check: a state is forward reachable iff the reversed flow reaches the target).
    Returns the boolean array of states that entered `box` within `horizon`.
    """
    gamma, V = np.array(gamma, dtype=float), np.array(V, dtype=float)
    hit = box_contains(box, gamma, V)
    steps = int(round(horizon / dt))

    def f(g, v, T, a):
        return time_sign * full_dynamics(model, g, v, T, a, phi, beta, small_angle=small_angle)

    for n in range(steps):
        T, a = controller(n * dt, gamma, V)
        k1 = f(gamma, V, T, a)
        k2 = f(gamma + 0.5 * dt * k1[0], V + 0.5 * dt * k1[1], T, a)
        k3 = f(gamma + 0.5 * dt * k2[0], V + 0.5 * dt * k2[1], T, a)
        k4 = f(gamma + dt * k3[0], V + dt * k3[1], T, a)
        gamma = gamma + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        V = np.maximum(V + dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]), 1.0)
        hit |= box_contains(box, gamma, V)
    return hit
