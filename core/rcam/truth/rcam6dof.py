"""Rigid-body six-degree-of-freedom GARTEUR RCAM: the truth the estimator never sees.

Equations as in RCAM_model.m (literature section 3), without small-angle simplifications:

    body velocity   d/dt [u v w] = (F_aero + F_engine)/m + g_body - omega x [u v w]
    angular rates   d/dt omega   = I^-1 (M_cg - omega x I omega)
    Euler angles    phi' = p + tan(theta)(q sin(phi) + r cos(phi)), theta' = q cos(phi) - r sin(phi),
                    psi' = (q sin(phi) + r cos(phi)) / cos(theta)
    position        d/dt [north east -h] = C_nb [u v w]

Aerodynamics are RCAM's (literature 3.2-3.3), with the paper's elevator/stabilizer split: the tail
angle is alpha_t = alpha - epsilon + delta_e + k_ih i_h + 1.3 q l_t / V, where delta_e has RCAM's
tailplane effectiveness and k_ih = Cm_ih / Cm_tail makes the stabilizer move Cm about the AC by Cm_ih
per rad (rcam.toml). Icing multiplies the total CL and CD (every term, tail included). Above the
switch angle (alpha_max) the wing-body lift follows RCAM's post-stall cubic, shifted so that lift is
continuous at the switch: moving alpha_max moves the stall.

State x = [u, v, w, p, q, r, phi, theta, psi, north, east, h] (SI, rad).
Controls u = [aileron, elevator, rudder, thrust_N]; environment e = [i_h, lift_scale, drag_scale,
alpha_switch, rho, gust_u, gust_v, gust_w] (gusts: air velocity in body axes).
The derivative and the fixed-step RK4 are numba-compiled (no Python per stage) for the offline
flights, which run far faster than real time. numba compiles them at their first call and caches the
machine code beside these sources: a checkout that never ran them pays 3-40 s (by the load) before
its first step. `interpreted_kernels` runs the same functions in the interpreter instead (their own
Python, nothing compiled, ~4x the CPU per step): what the display server flies one aircraft in real
time with (server/runtime.py), so that a fresh checkout shows its first frame within seconds.
"""

from __future__ import annotations

import math
import tomllib
import types
from collections.abc import Callable
from dataclasses import dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit
from scipy.optimize import least_squares

from core.rcam.parameters import DATA_DIR, RcamParameters, load_rcam

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "north", "east", "h")
N_STATE = 12
# Packed constants for the compiled functions; the order is the contract between pack() and _unpack.
_PARAM_NAMES = (
    "mass",
    "g",
    "S",
    "cbar",
    "lt",
    "St",
    "xcg",
    "ycg",
    "zcg",
    "xac",
    "yac",
    "zac",
    "eng_x",
    "eng_y",
    "eng_z",
    "n",
    "aL0",
    "a_sw0",
    "a3",
    "a2",
    "a1",
    "a0",
    "deps",
    "tail_slope",
    "tail_rate",
    "cd_min",
    "cd_k",
    "cd_slope",
    "cd_off",
    "CYb",
    "CYdr",
    "Cl_beta",
    "Cm_ac0",
    "Cn_b0",
    "Cn_b_adeg",
    "Cl_p",
    "Cl_r",
    "Cn_p",
    "Cn_r",
    "tail_rate_pitch",
    "Cl_da",
    "Cl_dr",
    "Cn_dr",
    "k_ih",
)
PARAM_INDEX = {name: i for i, name in enumerate(_PARAM_NAMES)}
# Indices into the packed constant vector (compile-time constants for numba).
_MASS = 0
_G = 1
_S = 2
_CBAR = 3
_LT = 4
_ST = 5
_XCG = 6
_YCG = 7
_ZCG = 8
_XAC = 9
_YAC = 10
_ZAC = 11
_ENG_X = 12
_ENG_Y = 13
_ENG_Z = 14
_N = 15
_AL0 = 16
_A_SW0 = 17
_A3 = 18
_A2 = 19
_A1 = 20
_A0 = 21
_DEPS = 22
_TAIL_SLOPE = 23
_TAIL_RATE = 24
_CD_MIN = 25
_CD_K = 26
_CD_SLOPE = 27
_CD_OFF = 28
_CYB = 29
_CYDR = 30
_CL_BETA = 31
_CM_AC0 = 32
_CN_B0 = 33
_CN_B_ADEG = 34
_CL_P = 35
_CL_R = 36
_CN_P = 37
_CN_R = 38
_TAIL_RATE_PITCH = 39
_CL_DA = 40
_CL_DR = 41
_CN_DR = 42
_K_IH = 43


@dataclass(frozen=True)
class Rcam6dofData:
    """Everything the truth model needs: rcam.toml (shared with the estimator) + rcam_6dof.toml."""

    params: RcamParameters
    packed: np.ndarray  # constants in _PARAM_NAMES order
    inertia: np.ndarray  # 3x3 tensor
    inertia_inv: np.ndarray
    aileron_limits: tuple[float, float]
    rudder_limits: tuple[float, float]
    raw: dict  # the parsed rcam_6dof.toml (sensors, autopilot, excitation, turbulence)

    def value(self, name: str) -> float:
        return float(self.packed[PARAM_INDEX[name]])

    @property
    def cm_tail(self) -> float:
        """Tail pitching-moment slope per rad of tail angle, -3.1 S_t l_t / (S c-bar) = -2.8673."""
        return -self.value("tail_slope") * self.value("St") * self.value("lt") / (self.value("S") * self.value("cbar"))


@lru_cache(maxsize=2)
def load_rcam6dof(path: str | None = None) -> Rcam6dofData:
    raw = tomllib.loads(Path(path or DATA_DIR / "rcam_6dof.toml").read_text())
    p = load_rcam()
    geo, lift, drag, side, mom, ctl = (raw[k] for k in ("geometry", "lift", "drag", "side_force", "moment", "controls"))
    values = dict(
        mass=p.mass,
        g=p.g,
        S=p.S,
        cbar=p.chord,
        lt=geo["tail_arm_m"],
        St=geo["tail_area_m2"],
        xcg=geo["x_cg_m"],
        ycg=geo["y_cg_m"],
        zcg=geo["z_cg_m"],
        xac=geo["x_ac_m"],
        yac=geo["y_ac_m"],
        zac=geo["z_ac_m"],
        eng_x=geo["engine_x_m"],
        eng_y=geo["engine_y_m"],
        eng_z=geo["engine_z_m"],
        n=lift["wing_slope"],
        aL0=math.radians(lift["alpha_zero_lift_deg"]),
        a_sw0=math.radians(lift["alpha_switch_deg"]),
        a3=lift["stall_a3"],
        a2=lift["stall_a2"],
        a1=lift["stall_a1"],
        a0=lift["stall_a0"],
        deps=lift["downwash_slope"],
        tail_slope=lift["tail_slope"],
        tail_rate=lift["tail_rate_factor"],
        cd_min=drag["cd_min"],
        cd_k=drag["cd_k"],
        cd_slope=drag["cd_slope"],
        cd_off=drag["cd_offset"],
        CYb=side["CYb"],
        CYdr=side["CYdr"],
        Cl_beta=mom["Cl_beta"],
        Cm_ac0=mom["Cm_ac0"],
        Cn_b0=mom["Cn_beta0"],
        Cn_b_adeg=mom["Cn_beta_alpha_deg"],
        Cl_p=mom["Cl_p"],
        Cl_r=mom["Cl_r"],
        Cn_p=mom["Cn_p"],
        Cn_r=mom["Cn_r"],
        tail_rate_pitch=mom["tail_rate_pitch"],
        Cl_da=mom["Cl_da"],
        Cl_dr=mom["Cl_dr"],
        Cn_dr=mom["Cn_dr"],
        k_ih=0.0,
    )
    cm_tail = -values["tail_slope"] * values["St"] * values["lt"] / (values["S"] * values["cbar"])
    values["k_ih"] = p.m[4] / cm_tail  # stabilizer tail-angle gain from Cm_ih of rcam.toml
    packed = np.array([values[n] for n in _PARAM_NAMES], dtype=float)
    inertia = np.array(p.inertia, dtype=float)
    return Rcam6dofData(
        params=p,
        packed=packed,
        inertia=inertia,
        inertia_inv=np.linalg.inv(inertia),
        aileron_limits=(math.radians(ctl["aileron_min_deg"]), math.radians(ctl["aileron_max_deg"])),
        rudder_limits=(math.radians(ctl["rudder_min_deg"]), math.radians(ctl["rudder_max_deg"])),
        raw=raw,
    )


@njit(cache=True)
def _cubic(P, a):
    return ((P[_A3] * a + P[_A2]) * a + P[_A1]) * a + P[_A0]


@njit(cache=True)
def aero_coefficients(P, alpha, beta, Va, p, q, r, da, de, dr, i_h, lift_scale, drag_scale, a_sw):
    """(CL, CD, CY, Cl_ac, Cm_ac, Cn_ac): RCAM coefficients, stability axes / body moments about the AC."""
    n, aL0, a_sw0 = P[_N], P[_AL0], P[_A_SW0]
    cbar, lt, S, St = P[_CBAR], P[_LT], P[_S], P[_ST]
    eps = P[_DEPS] * (alpha - aL0)
    if alpha <= a_sw:
        cl_wb = n * (alpha - aL0)
    else:
        cl_wb = n * (a_sw - aL0) + _cubic(P, alpha - a_sw + a_sw0) - _cubic(P, a_sw0)
    tail = de + P[_K_IH] * i_h
    alpha_t = alpha - eps + tail + P[_TAIL_RATE] * q * lt / Va
    cl_t = P[_TAIL_SLOPE] * (St / S) * alpha_t
    CL = lift_scale * (cl_wb + cl_t)
    x = P[_CD_SLOPE] * alpha + P[_CD_OFF]
    CD = drag_scale * (P[_CD_MIN] + P[_CD_K] * x * x)
    CY = P[_CYB] * beta + P[_CYDR] * dr
    k_tail = P[_TAIL_SLOPE] * St * lt / (S * cbar)
    rate = cbar / Va
    Cl = P[_CL_BETA] * beta + rate * (P[_CL_P] * p + P[_CL_R] * r) + P[_CL_DA] * da + P[_CL_DR] * dr
    Cm = (
        P[_CM_AC0]
        - k_tail * (alpha - eps)
        - rate * P[_TAIL_RATE_PITCH] * St * lt * lt / (S * cbar * cbar) * q
        - k_tail * tail
    )
    Cn = (
        (P[_CN_B0] - alpha * 180.0 / (P[_CN_B_ADEG] * math.pi)) * beta
        + rate * (P[_CN_P] * p + P[_CN_R] * r)
        + P[_CN_DR] * dr
    )
    return CL, CD, CY, Cl, Cm, Cn


@njit(cache=True)
def air_data(x, env):
    """(Va, alpha, beta) of the air-relative velocity (body velocity minus the body-axis gust)."""
    ua, va, wa = x[0] - env[5], x[1] - env[6], x[2] - env[7]
    Va = math.sqrt(ua * ua + va * va + wa * wa)
    return Va, math.atan2(wa, ua), math.asin(va / Va)


@njit(cache=True)
def forces_moments(x, u, env, P):
    """Body-axis total force (aero + thrust) [N] and moment about the CG [N m]."""
    Va, alpha, beta = air_data(x, env)
    qbar = 0.5 * env[4] * Va * Va
    S, cbar = P[_S], P[_CBAR]
    CL, CD, CY, Cl, Cm, Cn = aero_coefficients(
        P, alpha, beta, Va, x[3], x[4], x[5], u[0], u[1], u[2], env[0], env[1], env[2], env[3]
    )
    ca, sa = math.cos(alpha), math.sin(alpha)
    # stability -> body axes (C_bs of RCAM_model.m)
    Fx = qbar * S * (-CD * ca + CL * sa)
    Fy = qbar * S * CY
    Fz = qbar * S * (-CD * sa - CL * ca)
    qsc = qbar * S * cbar
    Mx, My, Mz = Cl * qsc, Cm * qsc, Cn * qsc
    # move the aero moment from the AC to the CG: M_cg = M_ac + F x (r_cg - r_ac)
    rx, ry, rz = P[_XCG] - P[_XAC], P[_YCG] - P[_YAC], P[_ZCG] - P[_ZAC]
    Mx += Fy * rz - Fz * ry
    My += Fz * rx - Fx * rz
    Mz += Fx * ry - Fy * rx
    # two engines, thrust along body x, arms as written in RCAM_model.m
    half = 0.5 * u[3]
    for side in (-1.0, 1.0):
        ay, az = side * P[_ENG_Y] - P[_YCG], P[_ZCG] - P[_ENG_Z]
        # mew x [T/2, 0, 0] with mew = [x_cg - x_e, y_e - y_cg, z_cg - z_e]
        My += az * half
        Mz += -ay * half
    Fx += u[3]
    return Fx, Fy, Fz, Mx, My, Mz, Va, alpha, beta


@njit(cache=True)
def derivative(x, u, env, P, Iinv, I):
    Fx, Fy, Fz, Mx, My, Mz, Va, alpha, beta = forces_moments(x, u, env, P)
    m, g = P[_MASS], P[_G]
    uu, vv, ww, p, q, r, phi, th, psi = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8]
    sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    dx = np.empty(12)
    dx[0] = Fx / m - g * sth - (q * ww - r * vv)
    dx[1] = Fy / m + g * cth * sphi - (r * uu - p * ww)
    dx[2] = Fz / m + g * cth * cphi - (p * vv - q * uu)
    # omega x I omega
    Iw0 = I[0, 0] * p + I[0, 1] * q + I[0, 2] * r
    Iw1 = I[1, 0] * p + I[1, 1] * q + I[1, 2] * r
    Iw2 = I[2, 0] * p + I[2, 1] * q + I[2, 2] * r
    t0 = Mx - (q * Iw2 - r * Iw1)
    t1 = My - (r * Iw0 - p * Iw2)
    t2 = Mz - (p * Iw1 - q * Iw0)
    dx[3] = Iinv[0, 0] * t0 + Iinv[0, 1] * t1 + Iinv[0, 2] * t2
    dx[4] = Iinv[1, 0] * t0 + Iinv[1, 1] * t1 + Iinv[1, 2] * t2
    dx[5] = Iinv[2, 0] * t0 + Iinv[2, 1] * t1 + Iinv[2, 2] * t2
    dx[6] = p + sth / cth * (q * sphi + r * cphi)
    dx[7] = q * cphi - r * sphi
    dx[8] = (q * sphi + r * cphi) / cth
    # C_nb [u v w]
    dx[9] = cth * cpsi * uu + (sphi * sth * cpsi - cphi * spsi) * vv + (cphi * sth * cpsi + sphi * spsi) * ww
    dx[10] = cth * spsi * uu + (sphi * sth * spsi + cphi * cpsi) * vv + (cphi * sth * spsi - sphi * cpsi) * ww
    dx[11] = sth * uu - sphi * cth * vv - cphi * cth * ww
    return dx


@njit(cache=True)
def rk4_step(x, u, env, P, Iinv, I, dt):
    """One classical RK4 step with controls and environment held over the step."""
    k1 = derivative(x, u, env, P, Iinv, I)
    k2 = derivative(x + 0.5 * dt * k1, u, env, P, Iinv, I)
    k3 = derivative(x + 0.5 * dt * k2, u, env, P, Iinv, I)
    k4 = derivative(x + dt * k3, u, env, P, Iinv, I)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@njit(cache=True)
def rk4_integrate(x, u, env, P, Iinv, I, dt, n):
    """n RK4 steps at fixed inputs (accuracy checks and the benchmark)."""
    for _ in range(n):
        x = rk4_step(x, u, env, P, Iinv, I, dt)
    return x


def environment(data: Rcam6dofData, condition, rho: float, gust_body=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The environment vector e of the compiled functions for an AircraftCondition."""
    a_sw = data.value("a_sw0") if condition.alpha_max_rad is None else condition.alpha_max_rad
    return np.array(
        [
            condition.i_h_rad,
            condition.lift_scale,
            condition.drag_scale,
            a_sw,
            rho,
            gust_body[0],
            gust_body[1],
            gust_body[2],
        ],
        dtype=float,
    )


@njit(cache=True)
def flight_path_angle(x) -> float:
    """Inertial flight-path angle from the body velocity and attitude."""
    hdot = derivative_h(x)
    speed = math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    return math.asin(max(-1.0, min(1.0, hdot / speed)))


@njit(cache=True)
def derivative_h(x) -> float:
    phi, th = x[6], x[7]
    return math.sin(th) * x[0] - math.sin(phi) * math.cos(th) * x[1] - math.cos(phi) * math.cos(th) * x[2]


@dataclass(frozen=True)
class TruthKernels:
    """The functions of the truth's dynamics a simulator calls, compiled (`COMPILED`) or
    interpreted (`interpreted_kernels`): the same arithmetic either way."""

    aero_coefficients: Callable
    air_data: Callable
    forces_moments: Callable
    derivative: Callable
    derivative_h: Callable
    flight_path_angle: Callable
    rk4_step: Callable


def _kernels_of(namespace: dict) -> TruthKernels:
    return TruthKernels(**{f.name: namespace[f.name] for f in fields(TruthKernels)})


COMPILED = _kernels_of(globals())


@lru_cache(maxsize=1)
def interpreted_kernels() -> TruthKernels:
    """The compiled functions' own Python (numba keeps it as `py_func`), each rebound to a namespace
    in which the kernels it calls are interpreted too: calling them compiles nothing."""
    namespace = dict(globals())
    for name, value in globals().items():
        if hasattr(value, "py_func"):  # a numba dispatcher
            f = value.py_func
            namespace[name] = types.FunctionType(f.__code__, namespace, name, f.__defaults__, f.__closure__)
    return _kernels_of(namespace)


@dataclass(frozen=True)
class TrimPoint:
    state: np.ndarray  # (12,)
    controls: np.ndarray  # [aileron, elevator, rudder, thrust_N]
    alpha: float
    residual: float  # max |accelerations| left by the solver [m/s^2, rad/s^2]


def trim(
    data: Rcam6dofData,
    tas_mps: float,
    gamma_rad: float,
    altitude_m: float,
    rho: float,
    condition,
    phi_rad: float = 0.0,
    kernels: TruthKernels = COMPILED,
) -> TrimPoint:
    """Steady (coordinated-turn if phi != 0) flight at the given TAS and flight-path angle.

    Unknowns alpha, beta, theta, elevator, aileron, rudder, thrust; residuals the six body
    accelerations (with the turn rate psi' = g tan(phi) / V) and the flight-path equation.
    """
    derivative, derivative_h = kernels.derivative, kernels.derivative_h
    P, I, Iinv = data.packed, data.inertia, data.inertia_inv
    env = environment(data, condition, rho)
    V, g = tas_mps, data.params.g
    psidot = g * math.tan(phi_rad) / V

    def state_of(z):
        a, b, th = z[0], z[1], z[2]
        omega = psidot * np.array([-math.sin(th), math.sin(phi_rad) * math.cos(th), math.cos(phi_rad) * math.cos(th)])
        return np.array(
            [
                V * math.cos(a) * math.cos(b),
                V * math.sin(b),
                V * math.sin(a) * math.cos(b),
                *omega,
                phi_rad,
                th,
                0.0,
                0.0,
                0.0,
                altitude_m,
            ]
        )

    def residual(z):
        x = state_of(z)
        u = np.array([z[4], z[3], z[5], z[6] * 1e5])
        d = derivative(x, u, env, P, Iinv, I)
        return np.concatenate(
            [d[:6] * np.array([1, 1, 1, 10, 10, 10]), [10.0 * (derivative_h(x) / V - math.sin(gamma_rad))]]
        )

    z0 = np.array([0.05, 0.0, 0.05 + gamma_rad, -0.2, 0.0, 0.0, 2.0])
    sol = least_squares(residual, z0, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    z = sol.x
    return TrimPoint(
        state=state_of(z),
        controls=np.array([z[4], z[3], z[5], z[6] * 1e5]),
        alpha=float(z[0]),
        residual=float(np.max(np.abs(residual(z)))),
    )


# The trimmed-lift sweep: level and +-3 deg flight over the RCAM's approach to cruise speeds
TRIMMED_LIFT_SPEEDS_MPS = tuple(np.arange(68.0, 101.0, 4.0))
TRIMMED_LIFT_GAMMAS_RAD = tuple(np.radians([-3.0, 0.0, 3.0]))


@dataclass(frozen=True)
class TrimmedLift:
    """The 6-DOF's lift along its own trims, CL = CL0 + CLa alpha + k_T T / (qbar d^2): what the
    identification's trimmed polar (core.identification.trim_lift) estimates."""

    CL0: float
    CLa: float
    k_T: float  # per unit of the thrust term (the thrust moment moves the trim elevator)
    thrust_term: float  # the sweep's mean thrust term in level flight

    @property
    def polar(self) -> np.ndarray:
        """(CL0, CLa) at the sweep's level-flight thrust."""
        return np.array([self.CL0 + self.k_T * self.thrust_term, self.CLa])


@lru_cache(maxsize=64)
def trimmed_lift(altitude_m: float, rho: float, condition, kernels: TruthKernels = COMPILED) -> TrimmedLift:
    """Trims over TRIMMED_LIFT_SPEEDS_MPS x TRIMMED_LIFT_GAMMAS_RAD at the altitude and condition,
    the lift of each from its weight and thrust balance normal to the path (alpha, the elevator and
    the thrust as the trim found them), fitted by least squares (27 trims: 70 ms compiled, 150 ms
    interpreted)."""
    data = load_rcam6dof()
    p = data.params
    rows = []
    for V in TRIMMED_LIFT_SPEEDS_MPS:
        for gamma in TRIMMED_LIFT_GAMMAS_RAD:
            tp = trim(data, V, gamma, altitude_m, rho, condition, kernels=kernels)
            qbar, T = 0.5 * rho * V * V, float(tp.controls[3])
            CL = (p.mass * p.g * math.cos(gamma) - T * math.sin(tp.alpha)) / (qbar * p.S)
            rows.append((1.0, tp.alpha, T / (qbar * p.d_eng**2), CL, gamma == 0.0))
    r = np.array(rows)
    CL0, CLa, k_T = np.linalg.lstsq(r[:, :3], r[:, 3], rcond=None)[0]
    return TrimmedLift(float(CL0), float(CLa), float(k_T), float(r[r[:, 4] == 1.0, 2].mean()))
