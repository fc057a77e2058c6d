"""The Citation II truth simulator: nonlinear 6-DOF of the damaged aircraft of seed 001 + autopilot,
driven by a scenario (aircraft "citation"); the live server's truth, beside the RCAM's
core/rcam/truth/simulator.py, whose public surface it mirrors.

Model. Rigid body, flat non-rotating earth, ISA air (core/atmosphere.py, read from 10 m tables).
State: body velocities (u, v, w), body rates (p, q, r), attitude quaternion, north/east position,
altitude. Mass properties and the eq. 15-17 coefficients are the project's own CitationModel
(core/citation/model.py: CG shift already in the coefficients); the coefficient formulas are
core/citation/aero.py. The forces are taken as eq. 18 and 25 write them: drag qS CD along -V, the
side force qS CY along the wind y axis, lift qS CL normal to V in the plane of symmetry (wind axes),
thrust along body x with the pitching moment -T r_z; moments about body axes, Euler's equations with
the product of inertia J_zx. On the symmetric plane (beta = p = r = phi = 0) the 6-DOF's
(Vdot, alphadot, qdot, thetadot) are core/citation/dynamics.py's `longitudinal_rates`, on p = phi = 0
its (Vdot, betadot, pdot, rdot, phidot) are `lateral_rates` (tests/citation/test_citation_truth.py),
so the truth flies the aircraft the envelopes are computed for. The rates use the state's own V and
density; the Mach-dependent coefficients come from a CitationModel rebuilt when the Mach number has
moved by more than MACH_REBUILD or the altitude by more than ALTITUDE_REBUILD_M since the last build
(and at once at a tail loss). Fixed-step RK4 at `rate_hz`; surfaces and thrust are held over a step
(zero-order hold) after first-order actuators with rate limits.

Start: the wings-level trim of the 6-DOF (alpha, elevator, thrust; flap 0) at the scenario's initial
speed, altitude and flight path; a non-zero initial bank is then flown in by the autopilot. Without
an elevator (a 100 % loss at t = 0) the start is the best (least-squares) pseudo-trim over (alpha,
flap, thrust), which need not be an equilibrium (`trim_residual`).

Events: `tail_loss` switches mass, CG, inertia and coefficients at once (the state is continuous),
`pilot` changes the autopilot's selections, `thrust_limit` the available fraction of thrust_max.
`turbulence` and `sensor` are not modelled by this truth: a ValueError (at construction for a
scheduled one, at `apply_event` for an injected one).

Controlled or not: the aircraft counts as controlled while |phi| < 60 deg, |theta| < 30 deg (Table
2's theta range), |alpha| <= 14 deg (Table 2's alpha range) and |beta| < 20 deg (Table 5's beta
range); the first step that leaves that box sets `loss_of_control_t_s` (latched, with the reason).
`control_report()` adds the peaks of |alpha|, |beta|, |phi|, |theta|, the largest rudder deflection
as a fraction of its limit and the time each surface spent on a bound.

Terrain is flat at the scenario's `terrain_elevation_m`; reaching it is a ground contact, which ends
the flight as in the RCAM simulator (the state stays, the clock runs on).

Sensors (`sensor_row()`, a CitationSensorRow): the RCAM's sensor package (core/sensors.py
SensorSuite) with its white noise per channel, core/data/rcam_6dof.toml [sensors]: airspeed 0.5
m/s, alpha and beta vanes 0.03 deg, accelerometers 0.03 m/s^2, rate gyros (p, q, r) 0.01 deg/s,
attitude (phi, theta, psi) 0.05 deg, GPS flight path 0.1 deg, baro altitude 1 m, 1 sigma per sample.
Surface positions and thrust are known inputs, exact (as the RCAM's elevator, stabilizer and thrust).
The noise comes from np.random.default_rng(seed): the same scenario, seed and sequence of calls give
the same rows; each call draws one sample of noise, so call it once per sample (e.g. after every
step). Optional lateral excitation (`excitation=True`, or a `pilot` event's `excitation`): the
rudder multisine of core/citation/autopilot.py on the yaw damper's command.
"""

from __future__ import annotations

import math
import tomllib
from collections import deque
from dataclasses import dataclass, fields

import numpy as np
from scipy.optimize import brentq, least_squares

from core.aircraft import DATA_DIR
from core.atmosphere import density, speed_of_sound
from core.citation.autopilot import CitationAutopilot, FlightState, PilotCommands, SurfaceLimits
from core.citation.model import ALTITUDE_RANGE_M, MACH_RANGE, CitationModel, citation_model
from core.condition import AircraftCondition
from core.rcam.truth.autopilot import AutopilotModes
from core.scenario import RECENT_EVENTS, ConditionTrack, Scenario
from core.sensors import SAMPLE_FIELDS, SensorSuite

DEG = math.pi / 180.0
MACH_REBUILD = 0.01
ALTITUDE_REBUILD_M = 250.0
SURFACE_TIME_CONSTANT_S = 0.05  # elevator, flap, aileron, rudder actuators
THRUST_TIME_CONSTANT_S = 0.5  # engine response
RATE_LIMITS = {"elevator": 40 * DEG, "flap": 5 * DEG, "aileron": 60 * DEG, "rudder": 40 * DEG}  # per s
# the controlled-flight box (module docstring)
CONTROLLED_PHI = 60 * DEG
CONTROLLED_THETA = 30 * DEG
CONTROLLED_ALPHA = 14 * DEG
CONTROLLED_BETA = 20 * DEG
NOT_MODELLED = ("turbulence", "sensor")
# a surface is "at its limit" while commanded beyond a bound with its position within this fraction
# of its range of that bound
AT_LIMIT_FRACTION = 0.01

# ISA tables (10 m), read by plain-Python interpolation: per-step air data without numpy overhead
_H0, _DH = -500.0, 10.0
_TABLE_H = np.arange(_H0, 12001.0, _DH)
_RHO = [float(v) for v in density(_TABLE_H)]
_SOUND = [float(v) for v in speed_of_sound(_TABLE_H)]


def _table(values: list[float], h: float) -> float:
    x = (h - _H0) / _DH
    i = min(max(int(x), 0), len(values) - 2)
    f = min(max(x - i, 0.0), 1.0)
    return values[i] + (values[i + 1] - values[i]) * f


def air_density(h: float) -> float:
    return _table(_RHO, h)


def sound_speed(h: float) -> float:
    return _table(_SOUND, h)


def pack(model: CitationModel) -> tuple[float, ...]:
    """The model's constants in the order `rates` reads them."""
    g, mp, d = model.params.geometry, model.mass, model.derivatives
    return tuple(float(v) for v in (
        g.S, g.chord, g.span, g.g, mp.mass, mp.J_xx, mp.J_yy, mp.J_zz, mp.J_zx, mp.thrust_arm,
        d.CL0, d.CLa, d.CLq, d.CLdf, d.CLde, d.CD0, d.CDa, d.CDa2, d.Cm0, d.Cma, d.Cmq, d.Cmde,
        d.CYb, d.CYp, d.CYp_a, d.CYdr, d.Clb, d.Clb_a, d.Clp, d.Clr, d.Clr_a, d.Clda, d.Cldr,
        d.Cnb, d.Cnp, d.Cnp_a, d.Cnr, d.Cnda, d.Cnda_a, d.Cndr,
    ))  # fmt: skip  # Python floats: numpy scalars would slow the scalar arithmetic several times


def rates(x: list[float], u: tuple[float, ...], k: tuple[float, ...], rho: float) -> list[float]:
    """State derivative. x = [u, v, w, p, q, r, e0, e1, e2, e3, north, east, h] (body axes x forward,
    z down; quaternion scalar first, body to north-east-down); u = (elevator, flap, aileron, rudder,
    thrust)."""
    ub, vb, wb, p, q, r, e0, e1, e2, e3, _, _, _ = x
    de, df, da, dr, T = u
    (S, c, b, g, m, Jxx, Jyy, Jzz, Jzx, rz,
     CL0, CLa, CLq, CLdf, CLde, CD0, CDa, CDa2, Cm0, Cma, Cmq, Cmde,
     CYb, CYp, CYp_a, CYdr, Clb, Clb_a, Clp, Clr, Clr_a, Clda, Cldr,
     Cnb, Cnp, Cnp_a, Cnr, Cnda, Cnda_a, Cndr) = k  # fmt: skip
    uw2 = ub * ub + wb * wb
    Vxz = max(math.sqrt(uw2), 1e-6)  # guards: a tumbling aircraft may pass through u = w = 0
    V = max(math.sqrt(uw2 + vb * vb), 1e-6)
    ca, sa = ub / Vxz, wb / Vxz  # cos, sin alpha
    cb, sb = Vxz / V, vb / V  # cos, sin beta
    alpha = math.atan2(wb, ub)
    beta = math.asin(sb)
    qS = 0.5 * rho * V * V * S
    q_hat, p_hat, r_hat = q * c / (2.0 * V), p * b / (2.0 * V), r * b / (2.0 * V)
    D = qS * (CD0 + CDa * alpha + CDa2 * alpha * alpha)
    L = qS * (CL0 + CLa * alpha + CLq * q_hat + CLdf * df + CLde * de)
    C = qS * (CYb * beta + (CYp + CYp_a * alpha) * p_hat + CYdr * dr)
    Cl = (Clb + Clb_a * alpha) * beta + Clp * p_hat + (Clr + Clr_a * alpha) * r_hat + Clda * da + Cldr * dr
    Cn = Cnb * beta + (Cnp + Cnp_a * alpha) * p_hat + Cnr * r_hat + (Cnda + Cnda_a * alpha) * da + Cndr * dr
    Cm = Cm0 + Cma * alpha + Cmq * q_hat + Cmde * de
    # gravity direction in body axes: the third row of the body-to-NED matrix
    gx = 2.0 * (e1 * e3 - e0 * e2)
    gy = 2.0 * (e2 * e3 + e0 * e1)
    gz = e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
    # wind-axis forces (-D, C, -L) in body axes, thrust, weight
    mg = m * g
    Fx = T - D * ca * cb - C * ca * sb + L * sa + mg * gx
    Fy = -D * sb + C * cb + mg * gy
    Fz = -D * sa * cb - C * sa * sb - L * ca + mg * gz
    Lm, Mm, Nm = qS * b * Cl, qS * c * Cm - T * rz, qS * b * Cn
    gam = Jxx * Jzz - Jzx * Jzx
    pq, qr = p * q, q * r
    return [
        Fx / m - q * wb + r * vb,
        Fy / m - r * ub + p * wb,
        Fz / m - p * vb + q * ub,
        (Jzx * (Jxx - Jyy + Jzz) * pq - (Jzz * (Jzz - Jyy) + Jzx * Jzx) * qr + Jzz * Lm + Jzx * Nm) / gam,
        ((Jzz - Jxx) * p * r - Jzx * (p * p - r * r) + Mm) / Jyy,
        (((Jxx - Jyy) * Jxx + Jzx * Jzx) * pq - Jzx * (Jxx - Jyy + Jzz) * qr + Jzx * Lm + Jxx * Nm) / gam,
        -0.5 * (e1 * p + e2 * q + e3 * r),
        0.5 * (e0 * p + e2 * r - e3 * q),
        0.5 * (e0 * q + e3 * p - e1 * r),
        0.5 * (e0 * r + e1 * q - e2 * p),
        (e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3) * ub + 2.0 * (e1 * e2 - e0 * e3) * vb + 2.0 * (e1 * e3 + e0 * e2) * wb,
        2.0 * (e1 * e2 + e0 * e3) * ub + (e0 * e0 - e1 * e1 + e2 * e2 - e3 * e3) * vb + 2.0 * (e2 * e3 - e0 * e1) * wb,
        -(gx * ub + gy * vb + gz * wb),
    ]


def rk4(x: list[float], u: tuple[float, ...], k: tuple[float, ...], rho: float, dt: float) -> list[float]:
    k1 = rates(x, u, k, rho)
    h = 0.5 * dt
    k2 = rates([a + h * d for a, d in zip(x, k1, strict=True)], u, k, rho)
    k3 = rates([a + h * d for a, d in zip(x, k2, strict=True)], u, k, rho)
    k4 = rates([a + dt * d for a, d in zip(x, k3, strict=True)], u, k, rho)
    s = dt / 6.0
    y = [a + s * (d1 + 2.0 * (d2 + d3) + d4) for a, d1, d2, d3, d4 in zip(x, k1, k2, k3, k4, strict=True)]
    n = 1.0 / math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    y[6], y[7], y[8], y[9] = y[6] * n, y[7] * n, y[8] * n, y[9] * n
    return y


def state_vector(V, alpha, beta, p, q, r, phi, theta, psi, h=0.0, north=0.0, east=0.0) -> list[float]:
    """x of `rates` from wind-axis speed, angles, rates and 3-2-1 Euler angles."""
    cp, sp = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cs, ss = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return [
        V * math.cos(alpha) * math.cos(beta),
        V * math.sin(beta),
        V * math.sin(alpha) * math.cos(beta),
        p,
        q,
        r,
        cp * ct * cs + sp * st * ss,
        sp * ct * cs - cp * st * ss,
        cp * st * cs + sp * ct * ss,
        cp * ct * ss - sp * st * cs,
        north,
        east,
        h,
    ]


def euler(x: list[float]) -> tuple[float, float, float]:
    """(phi, theta, psi) of the state's quaternion."""
    e0, e1, e2, e3 = x[6:10]
    s = max(-1.0, min(1.0, -2.0 * (e1 * e3 - e0 * e2)))
    return (
        math.atan2(2.0 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3),
        math.asin(s),
        math.atan2(2.0 * (e1 * e2 + e0 * e3), e0 * e0 + e1 * e1 - e2 * e2 - e3 * e3),
    )


def air_data(x: list[float]) -> tuple[float, float, float]:
    """(V, alpha, beta) of the state."""
    ub, vb, wb = x[0], x[1], x[2]
    V = max(math.sqrt(ub * ub + vb * vb + wb * wb), 1e-6)
    return V, math.atan2(wb, ub), math.asin(max(-1.0, min(1.0, vb / V)))


def six_dof_rates(
    model: CitationModel,
    alpha: float,
    beta: float,
    p: float,
    q: float,
    r: float,
    phi: float,
    theta: float,
    controls: tuple[float, float, float, float, float],
    V: float | None = None,
    rho: float | None = None,
) -> dict[str, float]:
    """The 6-DOF's wind-axis and Euler-angle rates at one state (V and rho default to the model's
    flight condition): Vdot, alphadot, betadot, pdot, qdot, rdot, phidot, thetadot, psidot, hdot.
    controls = (elevator, flap, aileron, rudder, thrust). What the consistency tests compare with
    core/citation/dynamics.py."""
    V = model.condition.V if V is None else V
    rho = model.condition.rho if rho is None else rho
    x = state_vector(V, alpha, beta, p, q, r, phi, theta, 0.0)
    d = rates(x, controls, pack(model), rho)
    ub, vb, wb = x[0], x[1], x[2]
    ud, vd, wd = d[0], d[1], d[2]
    Vdot = (ub * ud + vb * vd + wb * wd) / V
    uw2 = ub * ub + wb * wb
    sphi, cphi = math.sin(phi), math.cos(phi)
    return {
        "Vdot": Vdot,
        "alphadot": (ub * wd - wb * ud) / uw2,
        "betadot": (vd * V - vb * Vdot) / (V * math.sqrt(uw2)),
        "pdot": d[3],
        "qdot": d[4],
        "rdot": d[5],
        "phidot": p + (q * sphi + r * cphi) * math.tan(theta),
        "thetadot": q * cphi - r * sphi,
        "psidot": (q * sphi + r * cphi) / math.cos(theta),
        "hdot": d[12],
    }


@dataclass(frozen=True)
class CitationTrim:
    alpha_rad: float
    theta_rad: float
    elevator_rad: float
    flap_rad: float
    thrust_N: float
    residual: float  # largest |Vdot|, |alphadot|, |qdot| of the 6-DOF there (SI)


def trim(model: CitationModel, V: float, gamma: float, rho: float, thrust_max: float | None = None) -> CitationTrim:
    """Wings-level trim of the 6-DOF at speed V, flight path gamma, density rho: (alpha, elevator,
    thrust) with the flap up; without an elevator the least-squares (alpha, flap, thrust) pseudo-trim.
    Raises ValueError where an elevator-equipped aircraft has no trim inside the Table 2 bounds
    (thrust up to `thrust_max`, default Table 2's)."""
    k = pack(model)
    b = model.params.bounds
    t_max = b.thrust_max if thrust_max is None else thrust_max
    S, c, g, m, rz = k[0], k[1], k[3], k[4], k[9]
    CL0, CLa, CLde, CD0, CDa, CDa2, Cm0, Cma, Cmde = k[10], k[11], k[14], k[15], k[16], k[17], k[18], k[19], k[21]
    qS = 0.5 * rho * V * V * S
    W = m * g

    def lon(alpha: float, elevator: float, flap: float, thrust: float) -> list[float]:
        x = state_vector(V, alpha, 0.0, 0.0, 0.0, 0.0, 0.0, alpha + gamma, 0.0)
        d = rates(x, (elevator, flap, 0.0, 0.0, thrust), k, rho)
        ud, wd = d[0], d[2]
        return [x[0] * ud / V + x[2] * wd / V, (x[0] * wd - x[2] * ud) / (V * V), d[4]]

    if model.has_elevator:

        def controls(alpha: float) -> tuple[float, float]:
            thrust = (qS * (CD0 + CDa * alpha + CDa2 * alpha * alpha) + W * math.sin(gamma)) / math.cos(alpha)
            elevator = (thrust * rz / (qS * c) - Cm0 - Cma * alpha) / Cmde
            return thrust, elevator

        def lift_residual(alpha: float) -> float:
            thrust, elevator = controls(alpha)
            return -thrust * math.sin(alpha) - qS * (CL0 + CLa * alpha + CLde * elevator) + W * math.cos(gamma)

        lo, hi = b.alpha_min, b.alpha_max
        if lift_residual(lo) * lift_residual(hi) > 0.0:
            raise ValueError(f"no trim at V = {V:.1f} m/s, gamma = {math.degrees(gamma):.1f} deg: alpha beyond Table 2")
        alpha = float(brentq(lift_residual, lo, hi, xtol=1e-15, rtol=1e-15))
        thrust, elevator = controls(alpha)
        if not (b.thrust_min <= thrust <= t_max and b.elevator_min <= elevator <= b.elevator_max):
            raise ValueError(
                f"no trim at V = {V:.1f} m/s, gamma = {math.degrees(gamma):.1f} deg: thrust {thrust:.0f} N "
                f"or elevator {math.degrees(elevator):.1f} deg beyond its bounds"
            )
        res = lon(alpha, elevator, 0.0, thrust)
        return CitationTrim(alpha, alpha + gamma, float(elevator), 0.0, float(thrust), float(max(abs(v) for v in res)))
    # no elevator: thrust and flap are what is left; scale the residuals to comparable sizes
    scale = np.array([1.0, V / 10.0, 10.0])
    sol = least_squares(
        lambda z: np.array(lon(z[0], 0.0, z[1], z[2] * 1e4)) * scale,
        x0=[0.03, 0.0, 0.5],
        bounds=(
            [b.alpha_min, b.flap_min, b.thrust_min * 1e-4],
            [b.alpha_max, b.flap_max, max(t_max, b.thrust_min) * 1e-4],
        ),
        xtol=1e-14,
        ftol=1e-14,
    )
    alpha, flap, thrust = float(sol.x[0]), float(sol.x[1]), float(sol.x[2] * 1e4)
    res = lon(alpha, 0.0, flap, thrust)
    return CitationTrim(alpha, alpha + gamma, 0.0, flap, thrust, float(max(abs(v) for v in res)))


@dataclass(frozen=True)
class CitationTruthState:
    t_s: float
    tas_mps: float
    mach: float
    alpha_rad: float
    beta_rad: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    gamma_rad: float
    altitude_m: float
    p_radps: float
    q_radps: float
    r_radps: float
    vs_mps: float
    elevator_rad: float
    flap_rad: float
    aileron_rad: float
    rudder_rad: float
    thrust_N: float
    tail_loss_percent: float
    ground_contact: bool
    controlled: bool
    modes: AutopilotModes  # what the flight-mode annunciator shows (as the RCAM truth's)


SURFACES = ("elevator", "flap", "aileron", "rudder", "thrust")


@dataclass(frozen=True, slots=True)
class CitationSensorRow:
    """One sample of the sensors (SI, noisy: module docstring) and the known inputs (exact)."""

    t_s: float
    tas_mps: float
    alpha_rad: float
    beta_rad: float
    ax_mps2: float  # specific force, body x (forward)
    ay_mps2: float  # body y (right)
    az_mps2: float  # body z (down); about -g in level flight
    p_radps: float  # rate gyros
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    gamma_rad: float  # GPS flight path
    altitude_m: float  # baro
    thrust_N: float  # known inputs from here on: exact
    elevator_rad: float
    flap_rad: float
    aileron_rad: float
    rudder_rad: float


SENSOR_ROW_FIELDS = tuple(f.name for f in fields(CitationSensorRow))
# the RCAM SensorSuite's sample fields that the Citation has: all but the stabilizer
_MEASURED = tuple(f for f in SAMPLE_FIELDS if f != "i_h_rad")


def sensor_config() -> dict:
    """The [sensors] table of core/data/rcam_6dof.toml: the RCAM's noise levels, used for the Citation."""
    return tomllib.loads((DATA_DIR / "rcam_6dof.toml").read_text())["sensors"]


class CitationSimulator:
    def __init__(self, scenario: Scenario, seed: int = 0, rate_hz: float = 100.0, excitation: bool = False):
        """seed: the sensor noise's generator (the dynamics have no random parts); excitation: the
        rudder multisine on from the start (a `pilot` event's `excitation` switches it later)."""
        if scenario.aircraft != "citation":
            raise ValueError(
                f"scenario {scenario.name!r}: the Citation truth simulator flies 'citation', not {scenario.aircraft!r}"
            )
        if not 100.0 <= rate_hz <= 2000.0:
            raise ValueError(f"rate_hz = {rate_hz:g} is outside the allowed range [100, 2000] Hz")
        for i, ev in enumerate(scenario.events):
            if ev.kind in NOT_MODELLED:
                raise ValueError(
                    f"scenario {scenario.name!r}: events[{i}] {ev.kind!r} is not modelled by the Citation truth"
                )
        self.scenario = scenario
        self.seed = seed
        self.dt = 1.0 / rate_hz
        self.t_s = 0.0
        self.terrain_m = scenario.terrain_elevation_m
        self.ground_contact_t_s: float | None = None
        self.loss_of_control_t_s: float | None = None
        self.loss_of_control_reason: str | None = None
        self.events_applied: deque = deque(maxlen=RECENT_EVENTS)
        self.events_count = 0
        self.model_builds = 0
        self._track = ConditionTrack()
        self._pending = scenario.sorted_events()
        ini = scenario.initial
        self.pilot = PilotCommands(
            tas_mps=ini.tas_mps,
            gamma_rad=math.radians(ini.gamma_deg),
            phi_rad=math.radians(ini.phi_deg),
            altitude_m=ini.altitude_m if ini.gamma_deg == 0.0 else None,
            excitation=excitation,
        )
        self.sensor_suite = SensorSuite(sensor_config(), np.random.default_rng(seed))
        h0 = ini.altitude_m
        self._loss = 0.0
        self._build(ini.tas_mps / sound_speed(h0), h0)
        self.autopilot = CitationAutopilot(self._model)
        self._apply_due_events()  # events at t = 0 act on the trimmed start
        rho0 = air_density(h0)
        self.trim = trim(self._model, ini.tas_mps, self.pilot.gamma_rad, rho0, self._lim.thrust[1])
        tr = self.trim
        self.x = state_vector(ini.tas_mps, tr.alpha_rad, 0.0, 0.0, 0.0, 0.0, 0.0, tr.theta_rad, 0.0, h0)
        self.u = [tr.elevator_rad, tr.flap_rad, 0.0, 0.0, tr.thrust_N]  # actuator positions
        self.autopilot.initialise(self._flight_state(), tr.elevator_rad, tr.flap_rad, tr.thrust_N)
        self._peaks = {"alpha": 0.0, "beta": 0.0, "phi": 0.0, "theta": 0.0, "rudder_fraction": 0.0}
        self._at_limit = dict.fromkeys(SURFACES, 0.0)

    # -- model ----------------------------------------------------------------------------------
    def _build(self, mach: float, h: float) -> None:
        mach = min(max(mach, MACH_RANGE[0]), MACH_RANGE[1])
        h = min(max(h, ALTITUDE_RANGE_M[0]), ALTITUDE_RANGE_M[1])
        self._model = citation_model(self._loss, mach, h)
        self._k = pack(self._model)
        self._model_at = (mach, h)
        self.model_builds += 1
        if hasattr(self, "autopilot"):
            self.autopilot.set_model(self._model)
        self._limits()

    def _limits(self) -> None:
        b = self._model.params.bounds
        frac = self.condition().thrust_max_fraction
        self._lim = SurfaceLimits.of(
            elevator=(b.elevator_min, b.elevator_max) if self._model.has_elevator else (0.0, 0.0),
            flap=(b.flap_min, b.flap_max),
            aileron=(b.aileron_min, b.aileron_max),
            rudder=(b.rudder_min, b.rudder_max) if self._model.derivatives.Cndr != 0.0 else (0.0, 0.0),
            thrust=(min(b.thrust_min, b.thrust_max * frac), b.thrust_max * frac),
        )

    def model(self) -> CitationModel:
        """The CitationModel flown now (coefficients at the Mach and altitude of its last build)."""
        return self._model

    def condition(self) -> AircraftCondition:
        return self._track.at(self.t_s)

    # -- events ---------------------------------------------------------------------------------
    def _apply_due_events(self) -> None:
        while self._pending and self._pending[0].at_s <= self.t_s + 1e-9:
            self._apply(self._pending.pop(0))

    def _apply(self, ev) -> None:
        if ev.kind in NOT_MODELLED:
            raise ValueError(f"{ev.kind!r} events are not modelled by the Citation truth")
        if ev.kind not in ("tail_loss", "pilot", "thrust_limit"):
            raise ValueError(
                f"{ev.kind!r} events do not apply to the Citation (allowed: pilot, tail_loss, thrust_limit)"
            )
        self._track.apply(ev, ev.at_s)
        if ev.kind == "pilot":
            self.pilot.apply_event(ev)
        elif ev.kind == "tail_loss":
            self._loss = ev.percent
            self._build(*self._model_at)
        else:
            self._limits()
        self.events_applied.append(ev)
        self.events_count += 1

    def apply_event(self, event) -> None:
        """Apply a validated event now (its at_s is replaced by the current time)."""
        self._apply(event.model_copy(update={"at_s": self.t_s}))

    # -- stepping -------------------------------------------------------------------------------
    def _flight_state(self) -> FlightState:
        x = self.x
        V, alpha, beta = air_data(x)
        phi, theta, _ = euler(x)
        return FlightState(
            tas_mps=V,
            alpha_rad=alpha,
            beta_rad=beta,
            phi_rad=phi,
            theta_rad=theta,
            gamma_rad=math.asin(max(-1.0, min(1.0, self._hdot(x) / V))),
            p_radps=x[3],
            q_radps=x[4],
            r_radps=x[5],
            rho=air_density(x[12]),
            altitude_m=x[12],
        )

    @staticmethod
    def _hdot(x: list[float]) -> float:
        e0, e1, e2, e3 = x[6:10]
        gx, gy, gz = 2.0 * (e1 * e3 - e0 * e2), 2.0 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
        return -(gx * x[0] + gy * x[1] + gz * x[2])

    def _actuate(self, cmd: tuple[float, ...]) -> None:
        dt, lim, saturated = self.dt, self._lim, self.autopilot.saturated
        a_s = 1.0 - math.exp(-dt / SURFACE_TIME_CONSTANT_S)
        a_t = 1.0 - math.exp(-dt / THRUST_TIME_CONSTANT_S)
        bounds = (lim.elevator, lim.flap, lim.aileron, lim.rudder, lim.thrust)
        for i, name in enumerate(SURFACES):
            lo, hi = bounds[i]
            target = min(max(cmd[i], lo), hi)
            step = (target - self.u[i]) * (a_t if i == 4 else a_s)
            if i < 4:
                rl = RATE_LIMITS[name] * dt
                step = min(max(step, -rl), rl)
            self.u[i] = min(max(self.u[i] + step, lo), hi)
            if saturated[i] and abs(self.u[i] - target) <= AT_LIMIT_FRACTION * (hi - lo):  # pushed onto a bound
                self._at_limit[name] += dt

    def step(self, n: int = 1) -> None:
        """Advance n fixed RK4 steps; events whose at_s has passed are applied first."""
        for _ in range(int(n)):
            if self.ground_contact_t_s is not None:
                self.t_s += self.dt
                continue
            self._apply_due_events()
            s = self._flight_state()
            mach = min(max(s.tas_mps / sound_speed(s.altitude_m), MACH_RANGE[0]), MACH_RANGE[1])
            h = min(max(s.altitude_m, ALTITUDE_RANGE_M[0]), ALTITUDE_RANGE_M[1])
            m0, h0 = self._model_at
            if abs(mach - m0) > MACH_REBUILD or abs(h - h0) > ALTITUDE_REBUILD_M:
                self._build(mach, h)
            self._actuate(self.autopilot.control(self.dt, s, self.pilot, self._lim, self.t_s))
            self.x = rk4(self.x, tuple(self.u), self._k, s.rho, self.dt)
            self.t_s += self.dt
            self._monitor()
            if self.x[12] <= self.terrain_m:
                self.ground_contact_t_s = self.t_s

    def run_until(self, t_end_s: float) -> None:
        self.step(max(0, int(round((t_end_s - self.t_s) / self.dt))))

    @property
    def ground_contact(self) -> bool:
        return self.ground_contact_t_s is not None

    # -- controlled or not ----------------------------------------------------------------------
    def _monitor(self) -> None:
        _, alpha, beta = air_data(self.x)
        phi, theta, _ = euler(self.x)
        pk = self._peaks
        pk["alpha"] = max(pk["alpha"], abs(alpha))
        pk["beta"] = max(pk["beta"], abs(beta))
        pk["phi"] = max(pk["phi"], abs(phi))
        pk["theta"] = max(pk["theta"], abs(theta))
        rmax = self._model.params.bounds.rudder_max
        pk["rudder_fraction"] = max(pk["rudder_fraction"], abs(self.u[3]) / rmax)
        if self.loss_of_control_t_s is None:
            for name, value, bound in (
                ("phi", phi, CONTROLLED_PHI),
                ("theta", theta, CONTROLLED_THETA),
                ("alpha", alpha, CONTROLLED_ALPHA),
                ("beta", beta, CONTROLLED_BETA),
            ):
                if abs(value) >= bound + (1e-12 if name == "alpha" else 0.0):
                    self.loss_of_control_t_s = self.t_s
                    self.loss_of_control_reason = (
                        f"{name} = {math.degrees(value):.1f} deg: |{name}| reached {math.degrees(bound):g} deg"
                    )
                    break

    @property
    def controlled(self) -> bool:
        return self.loss_of_control_t_s is None

    def control_report(self) -> dict:
        """Whether the flight has stayed controlled, when and why not, and how hard it was flown."""
        pk = self._peaks
        return {
            "controlled": self.controlled,
            "loss_of_control_t_s": self.loss_of_control_t_s,
            "reason": self.loss_of_control_reason,
            "criterion_deg": {
                name: round(math.degrees(bound), 9)
                for name, bound in (
                    ("phi", CONTROLLED_PHI),
                    ("theta", CONTROLLED_THETA),
                    ("alpha", CONTROLLED_ALPHA),
                    ("beta", CONTROLLED_BETA),
                )
            },
            "t_s": self.t_s,
            "ground_contact_t_s": self.ground_contact_t_s,
            "tail_loss_percent": self._loss,
            "max_abs_alpha_deg": math.degrees(pk["alpha"]),
            "max_abs_beta_deg": math.degrees(pk["beta"]),
            "max_abs_phi_deg": math.degrees(pk["phi"]),
            "max_abs_theta_deg": math.degrees(pk["theta"]),
            "max_rudder_fraction": pk["rudder_fraction"],
            "time_at_limit_s": dict(self._at_limit),
        }

    # -- outputs --------------------------------------------------------------------------------
    def truth(self) -> CitationTruthState:
        x = self.x
        V, alpha, beta = air_data(x)
        phi, theta, psi = euler(x)
        hdot = self._hdot(x)
        de, df, da, dr, T = self.u
        return CitationTruthState(
            t_s=self.t_s,
            tas_mps=V,
            mach=V / sound_speed(x[12]),
            alpha_rad=alpha,
            beta_rad=beta,
            phi_rad=phi,
            theta_rad=theta,
            psi_rad=psi,
            gamma_rad=math.asin(max(-1.0, min(1.0, hdot / V))),
            altitude_m=x[12],
            p_radps=x[3],
            q_radps=x[4],
            r_radps=x[5],
            vs_mps=hdot,
            elevator_rad=de,
            flap_rad=df,
            aileron_rad=da,
            rudder_rad=dr,
            thrust_N=T,
            tail_loss_percent=self._loss,
            ground_contact=self.ground_contact,
            controlled=self.controlled,
            # thrust holds the selected speed, the elevator the altitude or flight path, the aileron the bank
            modes=AutopilotModes("SPD", self.pilot.vertical_mode, "ROLL", self.pilot.altitude_m),
        )

    def sensor_row(self) -> CitationSensorRow:
        """The sensors now (module docstring: noise levels, determinism); each call draws new noise."""
        x, u = self.x, self.u
        V, alpha, beta = air_data(x)
        phi, theta, psi = euler(x)
        hdot = self._hdot(x)
        d = rates(
            x,
            tuple(u),
            self._k,
            air_density(x[12]),
        )
        e0, e1, e2, e3 = x[6:10]
        g = self._k[3]
        gx, gy, gz = 2.0 * (e1 * e3 - e0 * e2), 2.0 * (e2 * e3 + e0 * e1), e0 * e0 - e1 * e1 - e2 * e2 + e3 * e3
        ub, vb, wb, p, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
        # specific force: the body acceleration less gravity (F / m without the weight)
        ax = d[0] + q * wb - r * vb - g * gx
        ay = d[1] + r * ub - p * wb - g * gy
        az = d[2] + p * vb - q * ub - g * gz
        gamma = math.asin(max(-1.0, min(1.0, hdot / V)))
        true = dict(
            t_s=self.t_s, tas_mps=V, alpha_rad=alpha, beta_rad=beta, ax_mps2=ax, ay_mps2=ay, az_mps2=az,
            p_radps=p, q_radps=q, r_radps=r, phi_rad=phi, theta_rad=theta, psi_rad=psi, gamma_rad=gamma,
            altitude_m=x[12], thrust_N=u[4], elevator_rad=u[0], i_h_rad=0.0,
        )  # fmt: skip
        measured = self.sensor_suite.measure(np.array([true[f] for f in SAMPLE_FIELDS]))
        values = dict(zip(SAMPLE_FIELDS, measured.tolist(), strict=True))
        return CitationSensorRow(**{f: values[f] for f in _MEASURED}, flap_rad=u[1], aileron_rad=u[2], rudder_rad=u[3])
